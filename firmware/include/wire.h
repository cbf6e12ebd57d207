/*
 * wire.h - the wire protocol v1 in C (firmware/protocol/SPEC.md; Python twin sitl/wire/codec.py).
 *
 * Frame: A5 5A | version | type | length | payload | crc16 (CRC-16/CCITT-FALSE over
 * version..payload, little-endian), all integers little-endian. Types: REPORT (0x01,
 * 27-byte payload) sent by the flying gateway, RELAYED_REPORT (0x02, 30 bytes) sent by
 * the ground gateway. The node's LoRa beacon is 8 bytes: node id, seq, MAC, CRC-8.
 * Both implementations must pass firmware/protocol/golden_vectors.json.
 */
#ifndef WIRE_H
#define WIRE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define WIRE_SYNC0 0xA5u
#define WIRE_SYNC1 0x5Au
#define WIRE_VERSION 1u
#define WIRE_TYPE_REPORT 0x01u
#define WIRE_TYPE_RELAYED_REPORT 0x02u
#define WIRE_FLAG_MISSED_BEACON 0x01u
#define WIRE_FLAG_GPS_FIX_VALID 0x02u
#define WIRE_FLAGS_KNOWN (WIRE_FLAG_MISSED_BEACON | WIRE_FLAG_GPS_FIX_VALID)
#define WIRE_HEADER_LEN 5u
#define WIRE_CRC_LEN 2u
#define WIRE_REPORT_LEN 27u
#define WIRE_RELAYED_LEN 30u
#define WIRE_REPORT_FRAME_LEN (WIRE_HEADER_LEN + WIRE_REPORT_LEN + WIRE_CRC_LEN)   /* 34 */
#define WIRE_RELAYED_FRAME_LEN (WIRE_HEADER_LEN + WIRE_RELAYED_LEN + WIRE_CRC_LEN) /* 37 */
#define WIRE_MAX_FRAME WIRE_RELAYED_FRAME_LEN
#define WIRE_MAC_LEN 4u
#define WIRE_BEACON_LEN 8u
#define WIRE_LAT_E7_MAX 900000000l
#define WIRE_LON_E7_MAX 1800000000l
#define WIRE_GPS_TIME_MS_LIMIT 86401000ul /* a day plus a leap second */

typedef enum {
    WIRE_OK = 0,
    WIRE_ERR_NO_SYNC = 1,
    WIRE_ERR_TRUNCATED = 2,
    WIRE_ERR_UNKNOWN_VERSION = 3,
    WIRE_ERR_UNKNOWN_TYPE = 4,
    WIRE_ERR_BAD_LENGTH = 5,
    WIRE_ERR_BAD_CRC = 6,
    WIRE_ERR_BAD_FIELD = 7,
    WIRE_ERR_TRAILING_BYTES = 8,
    WIRE_ERR_BAD_CHECK = 9,
    WIRE_ERR_BUFFER = 10, /* output buffer too small */
} wire_status_t;

typedef struct {
    uint8_t node_id;
    uint16_t seq;
    bool missed_beacon;
    bool gps_fix_valid;
    int16_t rssi_dbm;     /* whole dBm (SPEC rounding); 0 when missed */
    int8_t snr_q;         /* SNR in 0.25 dB (raw signed PktSnrValue); 0 when missed */
    int32_t lat_e7;       /* 1e-7 deg; 0 without a fix */
    int32_t lon_e7;
    int32_t alt_mm;       /* MSL, mm; 0 without a fix */
    uint32_t gps_time_ms; /* UTC ms since midnight */
    uint8_t mac[WIRE_MAC_LEN];
} wire_report_t;

typedef struct {
    uint8_t type;         /* WIRE_TYPE_* */
    wire_report_t report;
    int16_t gl_rssi_dbm;  /* RELAYED_REPORT only */
    int8_t gl_snr_q;
} wire_frame_t;

typedef struct {
    uint8_t node_id;
    uint16_t seq;
    uint8_t mac[WIRE_MAC_LEN];
} wire_beacon_t;

uint16_t wire_crc16(const uint8_t *data, size_t len);
uint8_t wire_crc8(const uint8_t *data, size_t len);

/* Packet RSSI in whole dBm from the SX1278 registers, 433 MHz port (SPEC rounding:
 * -164 + PktRssi, plus floor((snr_q + 2) / 4) when snr_q < 0); calls lora_rssi_dbm(). */
int16_t wire_rssi_dbm(uint8_t pkt_rssi_value, uint8_t pkt_snr_value);

/* Encoders write the whole frame and set *out_len; WIRE_ERR_BAD_FIELD for a report the
 * spec forbids. */
wire_status_t wire_encode_report(const wire_report_t *r, uint8_t *out, size_t cap, size_t *out_len);
wire_status_t wire_encode_relayed(const wire_report_t *r, int16_t gl_rssi_dbm, int8_t gl_snr_q, uint8_t *out,
                                  size_t cap, size_t *out_len);
/* Exactly one frame in data[0..len). */
wire_status_t wire_decode_frame(const uint8_t *data, size_t len, wire_frame_t *out);

wire_status_t wire_encode_beacon(const wire_beacon_t *b, uint8_t out[WIRE_BEACON_LEN]);
wire_status_t wire_decode_beacon(const uint8_t *data, size_t len, wire_beacon_t *out);

/* Streaming decoder with the same resync rules and counters as the Python FrameDecoder. */
typedef void (*wire_frame_cb)(void *ctx, const wire_frame_t *frame);
typedef struct {
    uint8_t buf[WIRE_MAX_FRAME];
    uint8_t len;
    bool lost;
    uint32_t frames_ok;
    uint32_t crc_errors;
    uint32_t length_errors;
    uint32_t unknown;
    uint32_t field_errors;
    uint32_t bytes_skipped;
    uint32_t resyncs;
} wire_stream_t;

void wire_stream_init(wire_stream_t *s);
void wire_stream_feed(wire_stream_t *s, const uint8_t *data, size_t len, wire_frame_cb cb, void *ctx);

#endif /* WIRE_H */

/* wire.c - wire protocol v1 codec; see wire.h and firmware/protocol/SPEC.md. */
#include "wire.h"

#include <string.h>

#include "lora_math.h"

#define CRC16_POLY 0x1021u
#define CRC16_INIT 0xFFFFu
#define CRC8_POLY 0x07u
#define CRC8_INIT 0xFFu

/* Payload offsets of the REPORT (little-endian, packed). */
#define OFF_NODE_ID 0u
#define OFF_SEQ 1u
#define OFF_FLAGS 3u
#define OFF_RSSI 4u
#define OFF_SNR 6u
#define OFF_LAT 7u
#define OFF_LON 11u
#define OFF_ALT 15u
#define OFF_TIME 19u
#define OFF_MAC 23u
#define OFF_GL_RSSI 27u
#define OFF_GL_SNR 29u
#define BEACON_OFF_SEQ 1u
#define BEACON_OFF_MAC 3u
#define BEACON_OFF_CHECK 7u

uint16_t wire_crc16(const uint8_t *data, size_t len)
{
    uint16_t crc = CRC16_INIT;
    for (size_t i = 0; i < len; i++) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (uint8_t b = 0; b < 8u; b++) {
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ CRC16_POLY) : (uint16_t)(crc << 1);
        }
    }
    return crc;
}

uint8_t wire_crc8(const uint8_t *data, size_t len)
{
    uint8_t crc = CRC8_INIT;
    for (size_t i = 0; i < len; i++) {
        crc ^= data[i];
        for (uint8_t b = 0; b < 8u; b++) {
            crc = (crc & 0x80u) ? (uint8_t)((crc << 1) ^ CRC8_POLY) : (uint8_t)(crc << 1);
        }
    }
    return crc;
}

int16_t wire_rssi_dbm(uint8_t pkt_rssi_value, uint8_t pkt_snr_value)
{
    return lora_rssi_dbm(pkt_rssi_value, pkt_snr_value); /* one implementation of SPEC §3 */
}

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

static uint16_t get_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | ((uint16_t)p[1] << 8));
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* SPEC "Field rules". */
static wire_status_t check_report(const wire_report_t *r)
{
    if (r->missed_beacon && (r->rssi_dbm != 0 || r->snr_q != 0)) {
        return WIRE_ERR_BAD_FIELD;
    }
    if (!r->gps_fix_valid && (r->lat_e7 != 0 || r->lon_e7 != 0 || r->alt_mm != 0)) {
        return WIRE_ERR_BAD_FIELD;
    }
    if (r->lat_e7 < -WIRE_LAT_E7_MAX || r->lat_e7 > WIRE_LAT_E7_MAX || r->lon_e7 < -WIRE_LON_E7_MAX ||
        r->lon_e7 > WIRE_LON_E7_MAX || r->gps_time_ms >= WIRE_GPS_TIME_MS_LIMIT) {
        return WIRE_ERR_BAD_FIELD;
    }
    return WIRE_OK;
}

static void put_report(uint8_t *p, const wire_report_t *r)
{
    p[OFF_NODE_ID] = r->node_id;
    put_u16(p + OFF_SEQ, r->seq);
    p[OFF_FLAGS] = (uint8_t)((r->missed_beacon ? WIRE_FLAG_MISSED_BEACON : 0u) |
                             (r->gps_fix_valid ? WIRE_FLAG_GPS_FIX_VALID : 0u));
    put_u16(p + OFF_RSSI, (uint16_t)r->rssi_dbm);
    p[OFF_SNR] = (uint8_t)r->snr_q;
    put_u32(p + OFF_LAT, (uint32_t)r->lat_e7);
    put_u32(p + OFF_LON, (uint32_t)r->lon_e7);
    put_u32(p + OFF_ALT, (uint32_t)r->alt_mm);
    put_u32(p + OFF_TIME, r->gps_time_ms);
    memcpy(p + OFF_MAC, r->mac, WIRE_MAC_LEN);
}

static size_t finish_frame(uint8_t *out, uint8_t type, uint8_t payload_len)
{
    out[0] = WIRE_SYNC0;
    out[1] = WIRE_SYNC1;
    out[2] = WIRE_VERSION;
    out[3] = type;
    out[4] = payload_len;
    size_t body_end = WIRE_HEADER_LEN + payload_len;
    put_u16(out + body_end, wire_crc16(out + 2, body_end - 2u));
    return body_end + WIRE_CRC_LEN;
}

wire_status_t wire_encode_report(const wire_report_t *r, uint8_t *out, size_t cap, size_t *out_len)
{
    wire_status_t st = check_report(r);
    if (st != WIRE_OK) {
        return st;
    }
    if (cap < WIRE_REPORT_FRAME_LEN) {
        return WIRE_ERR_BUFFER;
    }
    put_report(out + WIRE_HEADER_LEN, r);
    *out_len = finish_frame(out, WIRE_TYPE_REPORT, WIRE_REPORT_LEN);
    return WIRE_OK;
}

wire_status_t wire_encode_relayed(const wire_report_t *r, int16_t gl_rssi_dbm, int8_t gl_snr_q, uint8_t *out,
                                  size_t cap, size_t *out_len)
{
    wire_status_t st = check_report(r);
    if (st != WIRE_OK) {
        return st;
    }
    if (cap < WIRE_RELAYED_FRAME_LEN) {
        return WIRE_ERR_BUFFER;
    }
    uint8_t *p = out + WIRE_HEADER_LEN;
    put_report(p, r);
    put_u16(p + OFF_GL_RSSI, (uint16_t)gl_rssi_dbm);
    p[OFF_GL_SNR] = (uint8_t)gl_snr_q;
    *out_len = finish_frame(out, WIRE_TYPE_RELAYED_REPORT, WIRE_RELAYED_LEN);
    return WIRE_OK;
}

static uint8_t payload_len_for(uint8_t type)
{
    if (type == WIRE_TYPE_REPORT) {
        return WIRE_REPORT_LEN;
    }
    if (type == WIRE_TYPE_RELAYED_REPORT) {
        return WIRE_RELAYED_LEN;
    }
    return 0u;
}

/* Header rules in SPEC order: version, type, length. */
static wire_status_t check_header(const uint8_t *h)
{
    if (h[2] != WIRE_VERSION) {
        return WIRE_ERR_UNKNOWN_VERSION;
    }
    uint8_t expected = payload_len_for(h[3]);
    if (expected == 0u) {
        return WIRE_ERR_UNKNOWN_TYPE;
    }
    return (h[4] == expected) ? WIRE_OK : WIRE_ERR_BAD_LENGTH;
}

static wire_status_t parse_payload(uint8_t type, const uint8_t *p, wire_frame_t *out)
{
    wire_report_t *r = &out->report;
    uint8_t flags = p[OFF_FLAGS];
    if ((flags & (uint8_t)~WIRE_FLAGS_KNOWN) != 0u) {
        return WIRE_ERR_BAD_FIELD;
    }
    r->node_id = p[OFF_NODE_ID];
    r->seq = get_u16(p + OFF_SEQ);
    r->missed_beacon = (flags & WIRE_FLAG_MISSED_BEACON) != 0u;
    r->gps_fix_valid = (flags & WIRE_FLAG_GPS_FIX_VALID) != 0u;
    r->rssi_dbm = (int16_t)get_u16(p + OFF_RSSI);
    r->snr_q = (int8_t)p[OFF_SNR];
    r->lat_e7 = (int32_t)get_u32(p + OFF_LAT);
    r->lon_e7 = (int32_t)get_u32(p + OFF_LON);
    r->alt_mm = (int32_t)get_u32(p + OFF_ALT);
    r->gps_time_ms = get_u32(p + OFF_TIME);
    memcpy(r->mac, p + OFF_MAC, WIRE_MAC_LEN);
    wire_status_t st = check_report(r);
    if (st != WIRE_OK) {
        return st;
    }
    out->type = type;
    out->gl_rssi_dbm = 0;
    out->gl_snr_q = 0;
    if (type == WIRE_TYPE_RELAYED_REPORT) {
        out->gl_rssi_dbm = (int16_t)get_u16(p + OFF_GL_RSSI);
        out->gl_snr_q = (int8_t)p[OFF_GL_SNR];
    }
    return WIRE_OK;
}

static bool crc_ok(const uint8_t *frame, size_t total)
{
    return get_u16(frame + total - WIRE_CRC_LEN) == wire_crc16(frame + 2, total - 2u - WIRE_CRC_LEN);
}

wire_status_t wire_decode_frame(const uint8_t *data, size_t len, wire_frame_t *out)
{
    if (len < 2u || data[0] != WIRE_SYNC0 || data[1] != WIRE_SYNC1) {
        return WIRE_ERR_NO_SYNC;
    }
    if (len < WIRE_HEADER_LEN) {
        return WIRE_ERR_TRUNCATED;
    }
    wire_status_t st = check_header(data);
    if (st != WIRE_OK) {
        return st;
    }
    size_t total = WIRE_HEADER_LEN + (size_t)data[4] + WIRE_CRC_LEN;
    if (len < total) {
        return WIRE_ERR_TRUNCATED;
    }
    if (len > total) {
        return WIRE_ERR_TRAILING_BYTES;
    }
    if (!crc_ok(data, total)) {
        return WIRE_ERR_BAD_CRC;
    }
    return parse_payload(data[3], data + WIRE_HEADER_LEN, out);
}

wire_status_t wire_encode_beacon(const wire_beacon_t *b, uint8_t out[WIRE_BEACON_LEN])
{
    out[0] = b->node_id;
    put_u16(out + BEACON_OFF_SEQ, b->seq);
    memcpy(out + BEACON_OFF_MAC, b->mac, WIRE_MAC_LEN);
    out[BEACON_OFF_CHECK] = wire_crc8(out, BEACON_OFF_CHECK);
    return WIRE_OK;
}

wire_status_t wire_decode_beacon(const uint8_t *data, size_t len, wire_beacon_t *out)
{
    if (len != WIRE_BEACON_LEN) {
        return WIRE_ERR_BAD_LENGTH;
    }
    if (data[BEACON_OFF_CHECK] != wire_crc8(data, BEACON_OFF_CHECK)) {
        return WIRE_ERR_BAD_CHECK;
    }
    out->node_id = data[0];
    out->seq = get_u16(data + BEACON_OFF_SEQ);
    memcpy(out->mac, data + BEACON_OFF_MAC, WIRE_MAC_LEN);
    return WIRE_OK;
}

void wire_stream_init(wire_stream_t *s)
{
    memset(s, 0, sizeof(*s));
}

static void stream_drop(wire_stream_t *s, uint8_t n, bool count)
{
    if (count) {
        s->bytes_skipped += n;
        s->lost = true;
    }
    memmove(s->buf, s->buf + n, (size_t)(s->len - n));
    s->len = (uint8_t)(s->len - n);
}

static void stream_reject(wire_stream_t *s, wire_status_t why)
{
    if (why == WIRE_ERR_BAD_CRC) {
        s->crc_errors++;
    } else if (why == WIRE_ERR_BAD_LENGTH) {
        s->length_errors++;
    } else if (why == WIRE_ERR_BAD_FIELD) {
        s->field_errors++;
    } else {
        s->unknown++;
    }
    stream_drop(s, 1u, true);
}

/* Decide as much of the buffer as can be decided; leaves a prefix of a possible frame. */
static void stream_scan(wire_stream_t *s, wire_frame_cb cb, void *ctx)
{
    for (;;) {
        uint8_t start = 0;
        while (start + 1u < s->len && !(s->buf[start] == WIRE_SYNC0 && s->buf[start + 1u] == WIRE_SYNC1)) {
            start++;
        }
        if (start + 1u >= s->len) {
            /* no marker: keep a trailing A5, it may be half of one */
            uint8_t keep = (s->len > 0u && s->buf[s->len - 1u] == WIRE_SYNC0) ? 1u : 0u;
            if (s->len > keep) {
                stream_drop(s, (uint8_t)(s->len - keep), true);
            }
            return;
        }
        if (start > 0u) {
            stream_drop(s, start, true);
        }
        if (s->len < WIRE_HEADER_LEN) {
            return;
        }
        if (s->lost) {
            s->resyncs++;
            s->lost = false;
        }
        wire_status_t st = check_header(s->buf);
        if (st != WIRE_OK) {
            stream_reject(s, st);
            continue;
        }
        uint8_t total = (uint8_t)(WIRE_HEADER_LEN + s->buf[4] + WIRE_CRC_LEN);
        if (s->len < total) {
            return;
        }
        if (!crc_ok(s->buf, total)) {
            stream_reject(s, WIRE_ERR_BAD_CRC);
            continue;
        }
        wire_frame_t frame;
        st = parse_payload(s->buf[3], s->buf + WIRE_HEADER_LEN, &frame);
        if (st != WIRE_OK) {
            stream_reject(s, WIRE_ERR_BAD_FIELD);
            continue;
        }
        s->frames_ok++;
        stream_drop(s, total, false);
        if (cb != NULL) {
            cb(ctx, &frame);
        }
    }
}

void wire_stream_feed(wire_stream_t *s, const uint8_t *data, size_t len, wire_frame_cb cb, void *ctx)
{
    for (size_t i = 0; i < len; i++) {
        s->buf[s->len++] = data[i];
        stream_scan(s, cb, ctx);
    }
}

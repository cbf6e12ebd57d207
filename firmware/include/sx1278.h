/*
 * sx1278.h - small SX1278 LoRa driver over hal.h.
 *
 * All bus traffic goes through sx1278_read_reg / sx1278_write_reg and the two FIFO
 * burst helpers, so the exact SPI bytes are easy to assert on the host. Every call
 * returns an sx_status_t that the caller propagates. TX and RX are non-blocking:
 * start, then poll from the main loop (DIO0 edges come from hal_dio0_take()).
 */
#ifndef SX1278_H
#define SX1278_H

#include <stdbool.h>
#include <stdint.h>

typedef enum {
    SX_OK = 0,          /* done */
    SX_BUSY = 1,        /* nothing yet: TX in flight / no packet received */
    SX_ERR_VERSION = 2, /* RegVersion is not 0x12: no chip, wrong chip or broken SPI */
    SX_ERR_MODE = 3,    /* RegOpMode did not read back what was written */
    SX_ERR_PARAM = 4,   /* a configuration value is out of range */
    SX_ERR_CRC = 5,     /* packet dropped: PayloadCrcError */
    SX_ERR_NO_CRC = 6,  /* packet dropped: header announced no payload CRC */
    SX_ERR_LENGTH = 7,  /* packet dropped: empty or longer than SX_MAX_PACKET */
    SX_ERR_TIMEOUT = 8, /* TxDone never came; the chip was put back to standby */
    SX_ERR_STATE = 9,   /* call not valid in the current driver state */
} sx_status_t;

#define SX_MAX_PACKET 64u /* largest frame this project sends; limits RAM */

typedef struct {
    uint32_t freq_hz;      /* carrier, e.g. 433000000 */
    uint8_t sf;            /* spreading factor 7..12 */
    uint8_t bw;            /* SX_BW_* code from sx1278_regs.h */
    uint8_t cr;            /* coding rate 4/(4+cr), cr = 1..4 */
    uint16_t preamble_len; /* symbols, >= 6 */
    uint8_t sync_word;     /* 0x12 private networks, 0x34 LoRaWAN */
    bool crc_on;           /* payload CRC on TX and required on RX */
    int8_t tx_power_dbm;   /* PA_BOOST output, 2..17 dBm */
} sx_config_t;

typedef struct {
    uint8_t len;                   /* payload bytes in data */
    uint8_t data[SX_MAX_PACKET];   /* payload */
    uint8_t pkt_rssi_value;        /* raw RegPktRssiValue */
    uint8_t pkt_snr_value;         /* raw RegPktSnrValue (two's complement, 0.25 dB) */
} sx_packet_t;

/* The project's radio settings: 433 MHz, SF9, 125 kHz, CR 4/5, preamble 8, sync 0x12, CRC on. */
void sx1278_default_config(sx_config_t *cfg);

sx_status_t sx1278_read_reg(uint8_t addr, uint8_t *value);
sx_status_t sx1278_write_reg(uint8_t addr, uint8_t value);

/* Verify RegVersion, enter LoRa mode, apply cfg, leave the chip in standby. */
sx_status_t sx1278_init(const sx_config_t *cfg);
sx_status_t sx1278_set_frequency(uint32_t freq_hz);
/* Put the chip in SX_MODE_* (keeps LoRa and LF bits). */
sx_status_t sx1278_set_mode(uint8_t mode);

/* Load the FIFO and start TX with DIO0 = TxDone. */
sx_status_t sx1278_tx_start(const uint8_t *data, uint8_t len);
/* SX_BUSY while transmitting, SX_OK once TxDone (chip back in standby), or SX_ERR_TIMEOUT. */
sx_status_t sx1278_tx_poll(void);

/* Continuous RX with DIO0 = RxDone. */
sx_status_t sx1278_rx_start(void);
/* SX_BUSY: no packet; SX_OK: pkt filled; SX_ERR_CRC/NO_CRC/LENGTH: a packet was dropped.
 * The chip stays in continuous RX in every case. */
sx_status_t sx1278_rx_poll(sx_packet_t *pkt);
/* Health check while listening, one register read: SX_OK when the driver is in RX and
 * RegOpMode reads back exactly what sx1278_rx_start wrote (LoRa, LF, RX continuous);
 * SX_ERR_MODE when the chip lost that mode (a reset or brown-out leaves it in FSK standby,
 * 0x09; no chip or a broken bus reads 0x00/0xFF); SX_ERR_STATE when the driver is not in RX.
 * The caller re-initialises on anything but SX_OK. */
sx_status_t sx1278_rx_check(void);

/* Time on air of a payload with the current configuration, microseconds. */
uint32_t sx1278_time_on_air_us(uint8_t payload_len);

#endif /* SX1278_H */

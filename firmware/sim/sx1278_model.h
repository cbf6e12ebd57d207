/*
 * sx1278_model.h - behavioural model of an SX1278 in LoRa mode, seen from its SPI port.
 *
 * Pure C, no simulator types: the host unit tests (host/hal_host.c) and the simavr
 * harness (sim/harness.c) both drive it. It keeps a register file and the 256-byte
 * FIFO with RegFifoAddrPtr auto-increment, IRQ flags that clear on writing 1, DIO0
 * mapped from RegDioMapping1, TX that completes after the computed time on air, and
 * RX of injected packets with given RegPktRssiValue / RegPktSnrValue.
 */
#ifndef SX1278_MODEL_H
#define SX1278_MODEL_H

#include <stdbool.h>
#include <stdint.h>

#define SXM_MAX_PACKET 255u

typedef struct sxm sxm_t;

/* Called when a TX completes: the packet left the antenna between start_us and end_us. */
typedef void (*sxm_tx_cb)(void *ctx, const uint8_t *data, uint8_t len, uint64_t start_us, uint64_t end_us);
/* Called whenever the DIO0 level changes. */
typedef void (*sxm_dio0_cb)(void *ctx, bool level);

struct sxm {
    uint8_t regs[0x80];
    uint8_t fifo[256];
    uint8_t rx_write_addr;
    /* SPI transaction state */
    bool selected;
    bool have_addr;
    bool write;
    uint8_t addr;
    /* TX in flight */
    bool tx_active;
    uint64_t tx_start_us;
    uint64_t tx_end_us;
    bool dio0;
    /* counters */
    uint32_t n_tx;
    uint32_t n_rx;
    uint32_t n_rx_missed; /* injected while not in RX */
    sxm_tx_cb on_tx;
    sxm_dio0_cb on_dio0;
    void *ctx;
};

void sxm_init(sxm_t *m, sxm_tx_cb on_tx, sxm_dio0_cb on_dio0, void *ctx);
void sxm_spi_select(sxm_t *m, uint64_t now_us);
void sxm_spi_deselect(sxm_t *m);
/* One SPI byte: returns the MISO byte shifted out while mosi was shifted in. */
uint8_t sxm_spi_byte(sxm_t *m, uint8_t mosi, uint64_t now_us);
/* Advance chip time: completes a TX whose end time has passed. */
void sxm_advance(sxm_t *m, uint64_t now_us);
/* Earliest future time the model needs sxm_advance (UINT64_MAX when none). */
uint64_t sxm_next_event_us(const sxm_t *m);
/* A packet finishes arriving now. Returns false (and counts it missed) unless the chip is
 * in continuous or single RX in LoRa mode and the length fits RegMaxPayloadLength. */
bool sxm_inject_rx(sxm_t *m, const uint8_t *data, uint8_t len, uint8_t pkt_rssi_value, uint8_t pkt_snr_value,
                   bool crc_ok);
uint8_t sxm_mode(const sxm_t *m);
/* Time on air of len bytes with the chip's current modem registers. */
uint64_t sxm_time_on_air_us(const sxm_t *m, uint8_t len);

#endif /* SX1278_MODEL_H */

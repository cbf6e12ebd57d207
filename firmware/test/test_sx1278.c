/* test_sx1278.c - the driver's exact SPI byte sequences against the logging fake board. */
#include <string.h>

#include "hal_host.h"
#include "minitest.h"
#include "sx1278.h"
#include "sx1278_regs.h"

/* Expected-bus builder. */
static uint16_t g_want[HOST_BUS_LOG_MAX];
static size_t g_want_len;

static void want_clear(void)
{
    g_want_len = 0;
}

static void W(uint8_t addr, uint8_t value)
{
    g_want[g_want_len++] = HOST_BUS_SELECT;
    g_want[g_want_len++] = (uint16_t)(SX_SPI_WRITE | addr);
    g_want[g_want_len++] = value;
    g_want[g_want_len++] = HOST_BUS_DESELECT;
}

static void R(uint8_t addr)
{
    g_want[g_want_len++] = HOST_BUS_SELECT;
    g_want[g_want_len++] = addr;
    g_want[g_want_len++] = 0x00u;
    g_want[g_want_len++] = HOST_BUS_DESELECT;
}

static void BURST(uint8_t first, const uint8_t *data, size_t len)
{
    g_want[g_want_len++] = HOST_BUS_SELECT;
    g_want[g_want_len++] = first;
    for (size_t i = 0; i < len; i++) {
        g_want[g_want_len++] = data ? data[i] : 0x00u;
    }
    g_want[g_want_len++] = HOST_BUS_DESELECT;
}

static void check_bus(const char *what)
{
    CHECK(g_host.bus_len == g_want_len, "%s: %zu bus entries, want %zu", what, g_host.bus_len, g_want_len);
    size_t n = g_host.bus_len < g_want_len ? g_host.bus_len : g_want_len;
    for (size_t i = 0; i < n; i++) {
        if (g_host.bus_log[i] != g_want[i]) {
            CHECK(g_host.bus_log[i] == g_want[i], "%s: bus[%zu] = 0x%03x, want 0x%03x", what, i,
                  g_host.bus_log[i], g_want[i]);
            break;
        }
    }
}

static void want_init_default(void)
{
    R(SX_REG_VERSION);
    W(SX_REG_OP_MODE, 0x08);
    W(SX_REG_OP_MODE, 0x88);
    R(SX_REG_OP_MODE);
    W(SX_REG_FRF_MSB, 0x6C);
    W(SX_REG_FRF_MID, 0x40);
    W(SX_REG_FRF_LSB, 0x00);
    W(SX_REG_FIFO_TX_BASE_ADDR, 0x00);
    W(SX_REG_FIFO_RX_BASE_ADDR, 0x00);
    W(SX_REG_MAX_PAYLOAD_LENGTH, SX_MAX_PACKET);
    W(SX_REG_MODEM_CONFIG1, 0x72); /* 125 kHz, CR 4/5, explicit header */
    W(SX_REG_MODEM_CONFIG2, 0x94); /* SF9, RX payload CRC on */
    W(SX_REG_MODEM_CONFIG3, 0x04); /* AGC on, no LDRO */
    W(SX_REG_PREAMBLE_MSB, 0x00);
    W(SX_REG_PREAMBLE_LSB, 0x08);
    W(SX_REG_SYNC_WORD, 0x12);
    W(SX_REG_DETECT_OPTIMIZE, 0xC3);
    W(SX_REG_DETECTION_THRESHOLD, 0x0A);
    W(SX_REG_PA_CONFIG, 0xFF); /* PA_BOOST, 17 dBm */
    W(SX_REG_OCP, 0x2B);
    W(SX_REG_IRQ_FLAGS_MASK, 0x00);
    W(SX_REG_OP_MODE, 0x89);
    R(SX_REG_OP_MODE);
}

static void test_init(void)
{
    sx_config_t cfg;
    host_reset();
    sx1278_default_config(&cfg);
    CHECK_EQ_INT(sx1278_init(&cfg), SX_OK, "init");
    want_clear();
    want_init_default();
    check_bus("init");
    CHECK_EQ_INT(g_host.chip.regs[SX_REG_OP_MODE], 0x89, "chip left in LoRa standby");

    /* Wrong silicon: stop after reading RegVersion. */
    host_reset();
    g_host.chip.regs[SX_REG_VERSION] = 0x11;
    CHECK_EQ_INT(sx1278_init(&cfg), SX_ERR_VERSION, "init on a wrong RegVersion");
    want_clear();
    R(SX_REG_VERSION);
    check_bus("init wrong version");

    /* No chip: MISO floats high, so RegVersion reads 0xFF. */
    host_reset();
    g_host.chip.regs[SX_REG_VERSION] = 0xFF;
    CHECK_EQ_INT(sx1278_init(&cfg), SX_ERR_VERSION, "init with no chip");

    /* Invalid parameters never touch the bus. */
    host_reset();
    cfg.sf = 13;
    CHECK_EQ_INT(sx1278_init(&cfg), SX_ERR_PARAM, "SF13 rejected");
    sx1278_default_config(&cfg);
    cfg.tx_power_dbm = 20;
    CHECK_EQ_INT(sx1278_init(&cfg), SX_ERR_PARAM, "20 dBm rejected without PaDac");
    CHECK_EQ_INT(g_host.bus_len, 0, "no SPI traffic on bad params");

    /* SF12 / 125 kHz turns on LowDataRateOptimize. */
    host_reset();
    sx1278_default_config(&cfg);
    cfg.sf = 12;
    CHECK_EQ_INT(sx1278_init(&cfg), SX_OK, "init SF12");
    CHECK_EQ_INT(g_host.chip.regs[SX_REG_MODEM_CONFIG3], SX_MC3_AGC_AUTO_ON | SX_MC3_LOW_DATA_RATE_OPT, "LDRO set");
    CHECK_EQ_INT(g_host.chip.regs[SX_REG_MODEM_CONFIG2], 0xC4, "SF12 + CRC");
    CHECK_EQ_INT(sx1278_set_frequency(100000000ul), SX_ERR_PARAM, "100 MHz out of band");
}

static void test_tx(void)
{
    sx_config_t cfg;
    const uint8_t payload[3] = {0x11, 0x22, 0x33};
    host_reset();
    sx1278_default_config(&cfg);
    (void)sx1278_init(&cfg);
    host_bus_clear();
    CHECK_EQ_INT(sx1278_tx_start(payload, 3), SX_OK, "tx_start");
    want_clear();
    W(SX_REG_OP_MODE, 0x89);
    W(SX_REG_FIFO_ADDR_PTR, 0x00);
    BURST(SX_SPI_WRITE | SX_REG_FIFO, payload, 3);
    W(SX_REG_PAYLOAD_LENGTH, 3);
    W(SX_REG_DIO_MAPPING1, SX_DIO0_TX_DONE);
    W(SX_REG_IRQ_FLAGS, 0xFF);
    W(SX_REG_OP_MODE, 0x8B);
    check_bus("tx_start");
    CHECK_EQ_INT(sx1278_tx_start(payload, 3), SX_ERR_STATE, "second tx_start while busy");

    uint32_t toa_us = sx1278_time_on_air_us(3);
    host_advance_us(toa_us - 1u);
    CHECK_EQ_INT(sx1278_tx_poll(), SX_BUSY, "poll before TxDone");
    CHECK_EQ_INT(g_host.n_tx, 0, "nothing on air yet");
    host_advance_us(1u);
    host_bus_clear();
    CHECK_EQ_INT(sx1278_tx_poll(), SX_OK, "poll after TxDone");
    want_clear();
    R(SX_REG_IRQ_FLAGS);
    W(SX_REG_IRQ_FLAGS, SX_IRQ_TX_DONE);
    check_bus("tx_poll");
    CHECK_EQ_INT(g_host.n_tx, 1, "one packet on air");
    CHECK(g_host.tx[0].len == 3 && memcmp(g_host.tx[0].data, payload, 3) == 0, "payload on air");
    CHECK_EQ_INT(g_host.tx[0].end_us - g_host.tx[0].start_us, toa_us, "time on air");
    CHECK_EQ_INT(g_host.chip.regs[SX_REG_IRQ_FLAGS], 0, "flags cleared");
    CHECK_EQ_INT(sx1278_tx_start(payload, 0), SX_ERR_LENGTH, "empty payload");
    CHECK_EQ_INT(sx1278_tx_start(payload, SX_MAX_PACKET + 1u), SX_ERR_LENGTH, "oversized payload");

    /* A chip that never raises TxDone: the driver gives up and returns to standby. */
    CHECK_EQ_INT(sx1278_tx_start(payload, 3), SX_OK, "tx_start 2");
    g_host.chip.tx_active = false;
    host_advance_us(2u * toa_us + 99000u);
    CHECK_EQ_INT(sx1278_tx_poll(), SX_BUSY, "still inside the timeout");
    host_advance_us(200000u);
    CHECK_EQ_INT(sx1278_tx_poll(), SX_ERR_TIMEOUT, "TX timeout");
    CHECK_EQ_INT(g_host.chip.regs[SX_REG_OP_MODE], 0x89, "standby after timeout");
}

static void test_rx(void)
{
    sx_config_t cfg;
    sx_packet_t pkt;
    const uint8_t payload[4] = {0xDE, 0xAD, 0xBE, 0xEF};
    host_reset();
    sx1278_default_config(&cfg);
    (void)sx1278_init(&cfg);
    CHECK_EQ_INT(sx1278_rx_poll(&pkt), SX_ERR_STATE, "rx_poll before rx_start");
    host_bus_clear();
    CHECK_EQ_INT(sx1278_rx_start(), SX_OK, "rx_start");
    want_clear();
    W(SX_REG_OP_MODE, 0x89);
    W(SX_REG_DIO_MAPPING1, SX_DIO0_RX_DONE);
    W(SX_REG_FIFO_ADDR_PTR, 0x00);
    W(SX_REG_IRQ_FLAGS, 0xFF);
    W(SX_REG_OP_MODE, 0x8D);
    check_bus("rx_start");
    CHECK_EQ_INT(sx1278_rx_poll(&pkt), SX_BUSY, "no packet yet");

    /* Two packets: the second lands after the first in the FIFO. */
    for (int k = 0; k < 2; k++) {
        CHECK(sxm_inject_rx(&g_host.chip, payload, 4, 67, 0xF6, true), "inject %d", k);
        host_bus_clear();
        memset(&pkt, 0, sizeof(pkt));
        CHECK_EQ_INT(sx1278_rx_poll(&pkt), SX_OK, "rx_poll");
        want_clear();
        R(SX_REG_IRQ_FLAGS);
        R(SX_REG_HOP_CHANNEL);
        R(SX_REG_RX_NB_BYTES);
        R(SX_REG_FIFO_RX_CURRENT_ADDR);
        W(SX_REG_FIFO_ADDR_PTR, (uint8_t)(4 * k));
        BURST(SX_REG_FIFO, NULL, 4);
        R(SX_REG_PKT_SNR_VALUE);
        R(SX_REG_PKT_RSSI_VALUE);
        W(SX_REG_IRQ_FLAGS, 0xFF);
        check_bus("rx_poll");
        CHECK(pkt.len == 4 && memcmp(pkt.data, payload, 4) == 0, "payload read back");
        CHECK_EQ_INT(pkt.pkt_rssi_value, 67, "raw rssi");
        CHECK_EQ_INT(pkt.pkt_snr_value, 0xF6, "raw snr");
    }

    /* A CRC error drops the packet, clears the flags and stays in RX. */
    CHECK(sxm_inject_rx(&g_host.chip, payload, 4, 67, 0, false), "inject bad crc");
    host_bus_clear();
    CHECK_EQ_INT(sx1278_rx_poll(&pkt), SX_ERR_CRC, "crc error");
    want_clear();
    R(SX_REG_IRQ_FLAGS);
    W(SX_REG_IRQ_FLAGS, 0xFF);
    check_bus("rx crc error");
    CHECK_EQ_INT(sxm_mode(&g_host.chip), SX_MODE_RX_CONTINUOUS, "still in RX");
    CHECK_EQ_INT(g_host.chip.regs[SX_REG_IRQ_FLAGS], 0, "flags cleared after crc error");

    /* Header without a payload CRC while we require one. */
    CHECK(sxm_inject_rx(&g_host.chip, payload, 4, 67, 0, true), "inject no-crc");
    g_host.chip.regs[SX_REG_HOP_CHANNEL] = 0;
    CHECK_EQ_INT(sx1278_rx_poll(&pkt), SX_ERR_NO_CRC, "no payload crc");

    /* Oversized for the driver's buffer (the chip's limit is set to SX_MAX_PACKET). */
    uint8_t big[SX_MAX_PACKET + 1u];
    memset(big, 0x55, sizeof(big));
    CHECK(!sxm_inject_rx(&g_host.chip, big, sizeof(big), 67, 0, true), "chip drops > MaxPayloadLength");
    CHECK_EQ_INT(sx1278_rx_poll(&pkt), SX_BUSY, "nothing delivered");
}

/* RX health check: one RegOpMode read; anything but LoRa + LF + RX continuous is an error. */
static void test_rx_check(void)
{
    sx_config_t cfg;
    const uint8_t payload[4] = {0xDE, 0xAD, 0xBE, 0xEF};
    host_reset();
    sx1278_default_config(&cfg);
    (void)sx1278_init(&cfg);
    CHECK_EQ_INT(sx1278_rx_check(), SX_ERR_STATE, "rx_check in standby");
    CHECK_EQ_INT(sx1278_rx_start(), SX_OK, "rx_start");
    host_bus_clear();
    CHECK_EQ_INT(sx1278_rx_check(), SX_OK, "rx_check while listening");
    want_clear();
    R(SX_REG_OP_MODE);
    check_bus("rx_check");
    /* a received packet leaves the chip in RX continuous */
    CHECK(sxm_inject_rx(&g_host.chip, payload, 4, 67, 0, true), "inject");
    CHECK_EQ_INT(sx1278_rx_check(), SX_OK, "rx_check with a packet pending");
    /* chip reset (brown-out, ESD): FSK standby, 0x09 */
    sxm_init(&g_host.chip, g_host.chip.on_tx, g_host.chip.on_dio0, NULL);
    CHECK_EQ_INT(g_host.chip.regs[SX_REG_OP_MODE], 0x09, "reset value");
    CHECK_EQ_INT(sx1278_rx_check(), SX_ERR_MODE, "rx_check after a chip reset");
    /* LoRa, but left RX (e.g. a stray write put it in standby) */
    g_host.chip.regs[SX_REG_OP_MODE] = 0x89u;
    CHECK_EQ_INT(sx1278_rx_check(), SX_ERR_MODE, "rx_check in LoRa standby");
    /* no chip / broken bus */
    g_host.chip.regs[SX_REG_OP_MODE] = 0x00u;
    CHECK_EQ_INT(sx1278_rx_check(), SX_ERR_MODE, "rx_check reading 0x00");
    /* while transmitting the check does not apply */
    (void)sx1278_init(&cfg);
    CHECK_EQ_INT(sx1278_tx_start(payload, 4), SX_OK, "tx_start");
    CHECK_EQ_INT(sx1278_rx_check(), SX_ERR_STATE, "rx_check during TX");
}

void suite_sx1278(void)
{
    test_init();
    test_tx();
    test_rx();
    test_rx_check();
}

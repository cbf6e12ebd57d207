/* sx1278.c - SX1278 LoRa driver; see sx1278.h. */
#include "sx1278.h"

#include "hal.h"
#include "lora_math.h"
#include "sx1278_regs.h"

#define SX_OPMODE_LORA_BASE (SX_OPMODE_LONG_RANGE | SX_OPMODE_LOW_FREQ_ON)
#define SX_TX_TIMEOUT_MARGIN_MS 100ul
#define SX_MIN_PREAMBLE 6u

typedef enum { DRV_IDLE = 0, DRV_TX, DRV_RX } drv_state_t;

static struct {
    sx_config_t cfg;
    drv_state_t state;
    uint32_t tx_start_ms;
    uint32_t tx_timeout_ms;
} g_sx;

void sx1278_default_config(sx_config_t *cfg)
{
    cfg->freq_hz = 433000000ul;
    cfg->sf = 9u;
    cfg->bw = SX_BW_125K;
    cfg->cr = 1u;
    cfg->preamble_len = 8u;
    cfg->sync_word = 0x12u;
    cfg->crc_on = true;
    cfg->tx_power_dbm = 17;
}

sx_status_t sx1278_read_reg(uint8_t addr, uint8_t *value)
{
    hal_spi_select();
    (void)hal_spi_transfer((uint8_t)(addr & SX_SPI_ADDR_MASK));
    *value = hal_spi_transfer(0x00u);
    hal_spi_deselect();
    return SX_OK;
}

sx_status_t sx1278_write_reg(uint8_t addr, uint8_t value)
{
    hal_spi_select();
    (void)hal_spi_transfer((uint8_t)(SX_SPI_WRITE | (addr & SX_SPI_ADDR_MASK)));
    (void)hal_spi_transfer(value);
    hal_spi_deselect();
    return SX_OK;
}

static void fifo_write(const uint8_t *data, uint8_t len)
{
    hal_spi_select();
    (void)hal_spi_transfer((uint8_t)(SX_SPI_WRITE | SX_REG_FIFO));
    for (uint8_t i = 0; i < len; i++) {
        (void)hal_spi_transfer(data[i]);
    }
    hal_spi_deselect();
}

static void fifo_read(uint8_t *data, uint8_t len)
{
    hal_spi_select();
    (void)hal_spi_transfer(SX_REG_FIFO);
    for (uint8_t i = 0; i < len; i++) {
        data[i] = hal_spi_transfer(0x00u);
    }
    hal_spi_deselect();
}

/* Write then read back; a mismatch means the register did not take the value. */
static sx_status_t write_verify(uint8_t addr, uint8_t value, sx_status_t on_mismatch)
{
    uint8_t got = 0;
    sx_status_t st = sx1278_write_reg(addr, value);
    if (st != SX_OK) {
        return st;
    }
    st = sx1278_read_reg(addr, &got);
    if (st != SX_OK) {
        return st;
    }
    return (got == value) ? SX_OK : on_mismatch;
}

sx_status_t sx1278_set_mode(uint8_t mode)
{
    return sx1278_write_reg(SX_REG_OP_MODE, (uint8_t)(SX_OPMODE_LORA_BASE | (mode & SX_OPMODE_MODE_MASK)));
}

sx_status_t sx1278_set_frequency(uint32_t freq_hz)
{
    /* The SX1278 synthesiser covers 137..525 MHz. */
    if (freq_hz < 137000000ul || freq_hz > 525000000ul) {
        return SX_ERR_PARAM;
    }
    uint32_t frf = lora_frf_from_hz(freq_hz);
    sx_status_t st = sx1278_write_reg(SX_REG_FRF_MSB, (uint8_t)(frf >> 16));
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_FRF_MID, (uint8_t)(frf >> 8));
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_FRF_LSB, (uint8_t)frf);
    }
    return st;
}

static sx_status_t check_config(const sx_config_t *cfg)
{
    if (cfg->sf < 7u || cfg->sf > 12u || lora_bw_hz(cfg->bw) == 0ul || cfg->cr < 1u || cfg->cr > 4u ||
        cfg->preamble_len < SX_MIN_PREAMBLE || cfg->tx_power_dbm < SX_PA_BOOST_MIN_DBM ||
        cfg->tx_power_dbm > SX_PA_BOOST_MAX_DBM) {
        return SX_ERR_PARAM;
    }
    return SX_OK;
}

sx_status_t sx1278_init(const sx_config_t *cfg)
{
    uint8_t version = 0;
    sx_status_t st = check_config(cfg);
    if (st != SX_OK) {
        return st;
    }
    g_sx.cfg = *cfg;
    g_sx.state = DRV_IDLE;
    st = sx1278_read_reg(SX_REG_VERSION, &version);
    if (st != SX_OK) {
        return st;
    }
    if (version != SX_VERSION_SX1278) {
        return SX_ERR_VERSION;
    }
    /* LongRangeMode can only change in SLEEP: sleep in FSK first, then switch. */
    st = sx1278_write_reg(SX_REG_OP_MODE, (uint8_t)(SX_OPMODE_LOW_FREQ_ON | SX_MODE_SLEEP));
    if (st == SX_OK) {
        st = write_verify(SX_REG_OP_MODE, (uint8_t)(SX_OPMODE_LORA_BASE | SX_MODE_SLEEP), SX_ERR_MODE);
    }
    if (st == SX_OK) {
        st = sx1278_set_frequency(cfg->freq_hz);
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_FIFO_TX_BASE_ADDR, 0x00u);
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_FIFO_RX_BASE_ADDR, 0x00u);
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_MAX_PAYLOAD_LENGTH, SX_MAX_PACKET);
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_MODEM_CONFIG1,
                              (uint8_t)((cfg->bw << SX_MC1_BW_SHIFT) | (cfg->cr << SX_MC1_CR_SHIFT)));
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_MODEM_CONFIG2, (uint8_t)((cfg->sf << SX_MC2_SF_SHIFT) |
                                                              (cfg->crc_on ? SX_MC2_RX_PAYLOAD_CRC_ON : 0u)));
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_MODEM_CONFIG3,
                              (uint8_t)(SX_MC3_AGC_AUTO_ON |
                                        (lora_ldro_needed(cfg->sf, cfg->bw) ? SX_MC3_LOW_DATA_RATE_OPT : 0u)));
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_PREAMBLE_MSB, (uint8_t)(cfg->preamble_len >> 8));
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_PREAMBLE_LSB, (uint8_t)cfg->preamble_len);
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_SYNC_WORD, cfg->sync_word);
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_DETECT_OPTIMIZE, SX_DETECT_OPTIMIZE_SF7_12);
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_DETECTION_THRESHOLD, SX_DETECTION_THRESH_SF7_12);
    }
    if (st == SX_OK) {
        /* PA_BOOST: Pout = 17 - (15 - OutputPower) dBm. */
        st = sx1278_write_reg(SX_REG_PA_CONFIG,
                              (uint8_t)(SX_PA_SELECT_BOOST | SX_PA_MAX_POWER_MASK |
                                        ((uint8_t)(cfg->tx_power_dbm - 2) & SX_PA_OUTPUT_POWER_MASK)));
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_OCP, (uint8_t)(SX_OCP_ON | SX_OCP_TRIM_100MA));
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_IRQ_FLAGS_MASK, 0x00u);
    }
    if (st == SX_OK) {
        st = write_verify(SX_REG_OP_MODE, (uint8_t)(SX_OPMODE_LORA_BASE | SX_MODE_STDBY), SX_ERR_MODE);
    }
    return st;
}

uint32_t sx1278_time_on_air_us(uint8_t payload_len)
{
    return lora_time_on_air_us(g_sx.cfg.sf, g_sx.cfg.bw, g_sx.cfg.cr, g_sx.cfg.preamble_len, g_sx.cfg.crc_on,
                               payload_len);
}

sx_status_t sx1278_tx_start(const uint8_t *data, uint8_t len)
{
    if (len == 0u || len > SX_MAX_PACKET) {
        return SX_ERR_LENGTH;
    }
    if (g_sx.state == DRV_TX) {
        return SX_ERR_STATE;
    }
    sx_status_t st = sx1278_set_mode(SX_MODE_STDBY);
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_FIFO_ADDR_PTR, 0x00u);
    }
    if (st == SX_OK) {
        fifo_write(data, len);
        st = sx1278_write_reg(SX_REG_PAYLOAD_LENGTH, len);
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_DIO_MAPPING1, SX_DIO0_TX_DONE);
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_IRQ_FLAGS, SX_IRQ_ALL);
    }
    (void)hal_dio0_take(); /* forget an edge left from RX */
    if (st == SX_OK) {
        st = sx1278_set_mode(SX_MODE_TX);
    }
    if (st == SX_OK) {
        g_sx.state = DRV_TX;
        g_sx.tx_start_ms = hal_millis();
        g_sx.tx_timeout_ms = 2ul * (sx1278_time_on_air_us(len) / 1000ul) + SX_TX_TIMEOUT_MARGIN_MS;
    }
    return st;
}

sx_status_t sx1278_tx_poll(void)
{
    if (g_sx.state != DRV_TX) {
        return SX_ERR_STATE;
    }
    if (!hal_dio0_take()) {
        if ((uint32_t)(hal_millis() - g_sx.tx_start_ms) <= g_sx.tx_timeout_ms) {
            return SX_BUSY;
        }
        g_sx.state = DRV_IDLE;
        (void)sx1278_set_mode(SX_MODE_STDBY);
        return SX_ERR_TIMEOUT;
    }
    uint8_t flags = 0;
    sx_status_t st = sx1278_read_reg(SX_REG_IRQ_FLAGS, &flags);
    if (st != SX_OK) {
        return st;
    }
    if ((flags & SX_IRQ_TX_DONE) == 0u) {
        return SX_BUSY;
    }
    g_sx.state = DRV_IDLE;
    return sx1278_write_reg(SX_REG_IRQ_FLAGS, SX_IRQ_TX_DONE);
}

sx_status_t sx1278_rx_start(void)
{
    if (g_sx.state == DRV_TX) {
        return SX_ERR_STATE;
    }
    sx_status_t st = sx1278_set_mode(SX_MODE_STDBY);
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_DIO_MAPPING1, SX_DIO0_RX_DONE);
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_FIFO_ADDR_PTR, 0x00u);
    }
    if (st == SX_OK) {
        st = sx1278_write_reg(SX_REG_IRQ_FLAGS, SX_IRQ_ALL);
    }
    (void)hal_dio0_take();
    if (st == SX_OK) {
        st = sx1278_set_mode(SX_MODE_RX_CONTINUOUS);
    }
    if (st == SX_OK) {
        g_sx.state = DRV_RX;
    }
    return st;
}

sx_status_t sx1278_rx_check(void)
{
    uint8_t op = 0;
    if (g_sx.state != DRV_RX) {
        return SX_ERR_STATE;
    }
    sx_status_t st = sx1278_read_reg(SX_REG_OP_MODE, &op);
    if (st != SX_OK) {
        return st;
    }
    return (op == (uint8_t)(SX_OPMODE_LORA_BASE | SX_MODE_RX_CONTINUOUS)) ? SX_OK : SX_ERR_MODE;
}

static sx_status_t read_packet(sx_packet_t *pkt)
{
    uint8_t len = 0;
    uint8_t addr = 0;
    sx_status_t st = sx1278_read_reg(SX_REG_RX_NB_BYTES, &len);
    if (st == SX_OK) {
        st = sx1278_read_reg(SX_REG_FIFO_RX_CURRENT_ADDR, &addr);
    }
    if (st != SX_OK) {
        return st;
    }
    if (len == 0u || len > SX_MAX_PACKET) {
        return SX_ERR_LENGTH;
    }
    st = sx1278_write_reg(SX_REG_FIFO_ADDR_PTR, addr);
    if (st != SX_OK) {
        return st;
    }
    fifo_read(pkt->data, len);
    pkt->len = len;
    st = sx1278_read_reg(SX_REG_PKT_SNR_VALUE, &pkt->pkt_snr_value);
    if (st == SX_OK) {
        st = sx1278_read_reg(SX_REG_PKT_RSSI_VALUE, &pkt->pkt_rssi_value);
    }
    return st;
}

sx_status_t sx1278_rx_poll(sx_packet_t *pkt)
{
    if (g_sx.state != DRV_RX) {
        return SX_ERR_STATE;
    }
    if (!hal_dio0_take()) {
        return SX_BUSY;
    }
    uint8_t flags = 0;
    uint8_t hop = 0;
    sx_status_t st = sx1278_read_reg(SX_REG_IRQ_FLAGS, &flags);
    if (st != SX_OK) {
        return st;
    }
    if ((flags & SX_IRQ_RX_DONE) == 0u) {
        return SX_BUSY;
    }
    if ((flags & SX_IRQ_PAYLOAD_CRC_ERROR) != 0u) {
        st = SX_ERR_CRC;
    } else {
        st = sx1278_read_reg(SX_REG_HOP_CHANNEL, &hop);
        if (st == SX_OK && g_sx.cfg.crc_on && (hop & SX_HOP_CRC_ON_PAYLOAD) == 0u) {
            st = SX_ERR_NO_CRC;
        }
        if (st == SX_OK) {
            st = read_packet(pkt);
        }
    }
    sx_status_t clr = sx1278_write_reg(SX_REG_IRQ_FLAGS, SX_IRQ_ALL);
    return (st != SX_OK) ? st : clr;
}

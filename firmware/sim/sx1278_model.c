/* sx1278_model.c - SX1278 LoRa-mode chip model; see sx1278_model.h. */
#include "sx1278_model.h"

#include <string.h>

#include "lora_math.h"
#include "sx1278_regs.h"

static void update_dio0(sxm_t *m)
{
    uint8_t map = (uint8_t)(m->regs[SX_REG_DIO_MAPPING1] & SX_DIO0_MASK);
    uint8_t flags = m->regs[SX_REG_IRQ_FLAGS];
    bool level = false;
    if (map == SX_DIO0_RX_DONE) {
        level = (flags & SX_IRQ_RX_DONE) != 0u;
    } else if (map == SX_DIO0_TX_DONE) {
        level = (flags & SX_IRQ_TX_DONE) != 0u;
    } else if (map == SX_DIO0_CAD_DONE) {
        level = (flags & SX_IRQ_CAD_DONE) != 0u;
    }
    if (level != m->dio0) {
        m->dio0 = level;
        if (m->on_dio0 != NULL) {
            m->on_dio0(m->ctx, level);
        }
    }
}

void sxm_init(sxm_t *m, sxm_tx_cb on_tx, sxm_dio0_cb on_dio0, void *ctx)
{
    memset(m, 0, sizeof(*m));
    m->on_tx = on_tx;
    m->on_dio0 = on_dio0;
    m->ctx = ctx;
    /* Reset values (datasheet table 41) for the registers the model gives meaning to. */
    m->regs[SX_REG_OP_MODE] = (uint8_t)(SX_OPMODE_LOW_FREQ_ON | SX_MODE_STDBY);
    m->regs[SX_REG_FRF_MSB] = (uint8_t)(SX_FRF_DEFAULT >> 16);
    m->regs[SX_REG_FRF_MID] = (uint8_t)(SX_FRF_DEFAULT >> 8);
    m->regs[SX_REG_FRF_LSB] = (uint8_t)SX_FRF_DEFAULT;
    m->regs[SX_REG_PA_CONFIG] = 0x4Fu;
    m->regs[SX_REG_OCP] = (uint8_t)(SX_OCP_ON | SX_OCP_TRIM_100MA);
    m->regs[SX_REG_LNA] = SX_LNA_GAIN_G1;
    m->regs[SX_REG_FIFO_TX_BASE_ADDR] = 0x80u;
    m->regs[SX_REG_MODEM_CONFIG1] = 0x72u; /* 125 kHz, CR 4/5, explicit header */
    m->regs[SX_REG_MODEM_CONFIG2] = 0x70u; /* SF7, no CRC */
    m->regs[SX_REG_SYMB_TIMEOUT_LSB] = 0x64u;
    m->regs[SX_REG_PREAMBLE_LSB] = 0x08u;
    m->regs[SX_REG_PAYLOAD_LENGTH] = 0x01u;
    m->regs[SX_REG_MAX_PAYLOAD_LENGTH] = 0xFFu;
    m->regs[SX_REG_DETECT_OPTIMIZE] = SX_DETECT_OPTIMIZE_SF7_12;
    m->regs[SX_REG_DETECTION_THRESHOLD] = SX_DETECTION_THRESH_SF7_12;
    m->regs[SX_REG_SYNC_WORD] = 0x12u;
    m->regs[SX_REG_VERSION] = SX_VERSION_SX1278;
    m->regs[SX_REG_PA_DAC] = SX_PA_DAC_DEFAULT;
}

uint8_t sxm_mode(const sxm_t *m)
{
    return (uint8_t)(m->regs[SX_REG_OP_MODE] & SX_OPMODE_MODE_MASK);
}

uint64_t sxm_time_on_air_us(const sxm_t *m, uint8_t len)
{
    uint8_t mc1 = m->regs[SX_REG_MODEM_CONFIG1];
    uint8_t mc2 = m->regs[SX_REG_MODEM_CONFIG2];
    uint16_t pre = (uint16_t)((m->regs[SX_REG_PREAMBLE_MSB] << 8) | m->regs[SX_REG_PREAMBLE_LSB]);
    return lora_time_on_air_us((uint8_t)(mc2 >> SX_MC2_SF_SHIFT), (uint8_t)(mc1 >> SX_MC1_BW_SHIFT),
                               (uint8_t)((mc1 & SX_MC1_CR_MASK) >> SX_MC1_CR_SHIFT), pre,
                               (mc2 & SX_MC2_RX_PAYLOAD_CRC_ON) != 0u, len);
}

static bool is_lora(const sxm_t *m)
{
    return (m->regs[SX_REG_OP_MODE] & SX_OPMODE_LONG_RANGE) != 0u;
}

static void write_op_mode(sxm_t *m, uint8_t value, uint64_t now_us)
{
    uint8_t old = m->regs[SX_REG_OP_MODE];
    uint8_t mode = (uint8_t)(value & SX_OPMODE_MODE_MASK);
    /* LongRangeMode only changes while the chip sleeps. */
    if ((old & SX_OPMODE_MODE_MASK) != SX_MODE_SLEEP) {
        value = (uint8_t)((value & (uint8_t)~SX_OPMODE_LONG_RANGE) | (old & SX_OPMODE_LONG_RANGE));
    }
    m->regs[SX_REG_OP_MODE] = value;
    if (mode == SX_MODE_SLEEP && is_lora(m)) {
        memset(m->fifo, 0, sizeof(m->fifo)); /* the FIFO is cleared in SLEEP */
    }
    if (mode == SX_MODE_TX && (old & SX_OPMODE_MODE_MASK) != SX_MODE_TX && is_lora(m)) {
        m->tx_active = true;
        m->tx_start_us = now_us;
        m->tx_end_us = now_us + sxm_time_on_air_us(m, m->regs[SX_REG_PAYLOAD_LENGTH]);
    } else if (mode != SX_MODE_TX) {
        m->tx_active = false;
    }
    if ((mode == SX_MODE_RX_CONTINUOUS || mode == SX_MODE_RX_SINGLE) &&
        (old & SX_OPMODE_MODE_MASK) != mode) {
        m->rx_write_addr = m->regs[SX_REG_FIFO_RX_BASE_ADDR];
    }
}

static void write_reg(sxm_t *m, uint8_t addr, uint8_t value, uint64_t now_us)
{
    switch (addr) {
    case SX_REG_FIFO:
        m->fifo[m->regs[SX_REG_FIFO_ADDR_PTR]] = value;
        m->regs[SX_REG_FIFO_ADDR_PTR]++;
        break;
    case SX_REG_OP_MODE:
        write_op_mode(m, value, now_us);
        break;
    case SX_REG_IRQ_FLAGS:
        m->regs[SX_REG_IRQ_FLAGS] &= (uint8_t)~value;
        break;
    case SX_REG_FIFO_RX_CURRENT_ADDR:
    case SX_REG_RX_NB_BYTES:
    case SX_REG_PKT_SNR_VALUE:
    case SX_REG_PKT_RSSI_VALUE:
    case SX_REG_RSSI_VALUE:
    case SX_REG_HOP_CHANNEL:
    case SX_REG_VERSION:
        break; /* read-only */
    default:
        m->regs[addr] = value;
        break;
    }
    update_dio0(m);
}

static uint8_t read_reg(sxm_t *m, uint8_t addr)
{
    if (addr == SX_REG_FIFO) {
        uint8_t v = m->fifo[m->regs[SX_REG_FIFO_ADDR_PTR]];
        m->regs[SX_REG_FIFO_ADDR_PTR]++;
        return v;
    }
    return m->regs[addr];
}

void sxm_spi_select(sxm_t *m, uint64_t now_us)
{
    sxm_advance(m, now_us);
    m->selected = true;
    m->have_addr = false;
}

void sxm_spi_deselect(sxm_t *m)
{
    m->selected = false;
    m->have_addr = false;
}

uint8_t sxm_spi_byte(sxm_t *m, uint8_t mosi, uint64_t now_us)
{
    if (!m->selected) {
        return 0xFFu; /* MISO is high impedance; the line floats high */
    }
    if (!m->have_addr) {
        m->have_addr = true;
        m->write = (mosi & SX_SPI_WRITE) != 0u;
        m->addr = (uint8_t)(mosi & SX_SPI_ADDR_MASK);
        return 0x00u;
    }
    uint8_t addr = m->addr;
    /* Burst access: the address increments, except on the FIFO. */
    if (addr != SX_REG_FIFO) {
        m->addr = (uint8_t)((m->addr + 1u) & SX_SPI_ADDR_MASK);
    }
    if (m->write) {
        write_reg(m, addr, mosi, now_us);
        return 0x00u;
    }
    return read_reg(m, addr);
}

void sxm_advance(sxm_t *m, uint64_t now_us)
{
    if (!m->tx_active || now_us < m->tx_end_us) {
        return;
    }
    uint8_t len = m->regs[SX_REG_PAYLOAD_LENGTH];
    uint8_t base = m->regs[SX_REG_FIFO_TX_BASE_ADDR];
    uint8_t buf[SXM_MAX_PACKET];
    for (uint16_t i = 0; i < len; i++) {
        buf[i] = m->fifo[(uint8_t)(base + i)];
    }
    m->tx_active = false;
    m->n_tx++;
    m->regs[SX_REG_OP_MODE] = (uint8_t)((m->regs[SX_REG_OP_MODE] & (uint8_t)~SX_OPMODE_MODE_MASK) | SX_MODE_STDBY);
    m->regs[SX_REG_IRQ_FLAGS] |= SX_IRQ_TX_DONE;
    if (m->on_tx != NULL) {
        m->on_tx(m->ctx, buf, len, m->tx_start_us, m->tx_end_us);
    }
    update_dio0(m);
}

uint64_t sxm_next_event_us(const sxm_t *m)
{
    return m->tx_active ? m->tx_end_us : UINT64_MAX;
}

bool sxm_inject_rx(sxm_t *m, const uint8_t *data, uint8_t len, uint8_t pkt_rssi_value, uint8_t pkt_snr_value,
                   bool crc_ok)
{
    uint8_t mode = sxm_mode(m);
    if (!is_lora(m) || (mode != SX_MODE_RX_CONTINUOUS && mode != SX_MODE_RX_SINGLE) || len == 0u ||
        len > m->regs[SX_REG_MAX_PAYLOAD_LENGTH]) {
        m->n_rx_missed++;
        return false;
    }
    uint8_t start = m->rx_write_addr;
    for (uint16_t i = 0; i < len; i++) {
        m->fifo[(uint8_t)(start + i)] = data[i];
    }
    m->rx_write_addr = (uint8_t)(start + len);
    m->regs[SX_REG_FIFO_RX_CURRENT_ADDR] = start;
    m->regs[SX_REG_RX_NB_BYTES] = len;
    m->regs[SX_REG_PKT_RSSI_VALUE] = pkt_rssi_value;
    m->regs[SX_REG_PKT_SNR_VALUE] = pkt_snr_value;
    m->regs[SX_REG_HOP_CHANNEL] = SX_HOP_CRC_ON_PAYLOAD;
    m->regs[SX_REG_IRQ_FLAGS] |= (uint8_t)(SX_IRQ_RX_DONE | SX_IRQ_VALID_HEADER);
    if (!crc_ok) {
        m->regs[SX_REG_IRQ_FLAGS] |= SX_IRQ_PAYLOAD_CRC_ERROR;
    }
    if (mode == SX_MODE_RX_SINGLE) {
        m->regs[SX_REG_OP_MODE] =
            (uint8_t)((m->regs[SX_REG_OP_MODE] & (uint8_t)~SX_OPMODE_MODE_MASK) | SX_MODE_STDBY);
    }
    m->n_rx++;
    update_dio0(m);
    return true;
}

/* lora_math.c - see lora_math.h. */
#include "lora_math.h"

#include "sx1278_regs.h"

/* Frf = f * 2^19 / 32e6 = f * 256 / 15625; split f to keep every product < 2^32. */
#define FRF_NUM 256ul
#define FRF_DEN 15625ul

uint32_t lora_frf_from_hz(uint32_t freq_hz)
{
    uint32_t q = freq_hz / FRF_DEN;
    uint32_t r = freq_hz % FRF_DEN;
    return q * FRF_NUM + (r * FRF_NUM) / FRF_DEN;
}

uint32_t lora_hz_from_frf(uint32_t frf)
{
    uint32_t q = frf / FRF_NUM;
    uint32_t r = frf % FRF_NUM;
    return q * FRF_DEN + (r * FRF_DEN) / FRF_NUM;
}

uint32_t lora_bw_hz(uint8_t bw_code)
{
    switch (bw_code) {
    case SX_BW_7K8: return 7800ul;
    case SX_BW_10K4: return 10400ul;
    case SX_BW_15K6: return 15600ul;
    case SX_BW_20K8: return 20800ul;
    case SX_BW_31K25: return 31250ul;
    case SX_BW_41K7: return 41700ul;
    case SX_BW_62K5: return 62500ul;
    case SX_BW_125K: return 125000ul;
    case SX_BW_250K: return 250000ul;
    case SX_BW_500K: return 500000ul;
    default: return 0ul;
    }
}

uint32_t lora_symbol_us(uint8_t sf, uint8_t bw_code)
{
    uint32_t bw_hz = lora_bw_hz(bw_code);
    if (bw_hz == 0ul || sf < 6u || sf > 12u) {
        return 0ul;
    }
    /* 2^12 * 1e6 = 4.096e9 still fits in 32 bits. */
    return ((1ul << sf) * 1000000ul) / bw_hz;
}

#define LDRO_SYMBOL_LIMIT_US 16000ul

bool lora_ldro_needed(uint8_t sf, uint8_t bw_code)
{
    return lora_symbol_us(sf, bw_code) > LDRO_SYMBOL_LIMIT_US;
}

uint32_t lora_time_on_air_us(uint8_t sf, uint8_t bw_code, uint8_t cr, uint16_t preamble_len,
                             bool crc_on, uint8_t payload_len)
{
    uint32_t tsym_us = lora_symbol_us(sf, bw_code);
    if (tsym_us == 0ul || cr < 1u || cr > 4u) {
        return 0ul;
    }
    int32_t de = lora_ldro_needed(sf, bw_code) ? 1 : 0;
    int32_t num = 8 * (int32_t)payload_len - 4 * (int32_t)sf + 28 + (crc_on ? 16 : 0);
    int32_t den = 4 * ((int32_t)sf - 2 * de);
    int32_t blocks = 0;
    if (num > 0) {
        blocks = (num + den - 1) / den;
    }
    uint32_t payload_sym = 8ul + (uint32_t)blocks * ((uint32_t)cr + 4ul);
    /* Preamble lasts Npre + 4.25 symbols: count quarter symbols. */
    uint32_t quarters = 4ul * (uint32_t)preamble_len + 17ul + 4ul * payload_sym;
    return (quarters / 4ul) * tsym_us + ((quarters % 4ul) * tsym_us) / 4ul;
}

int16_t lora_snr_q4(uint8_t pkt_snr_value)
{
    return (int16_t)(int8_t)pkt_snr_value;
}

int16_t lora_rssi_q4(uint8_t pkt_rssi_value, uint8_t pkt_snr_value)
{
    int16_t rssi_q4 = (int16_t)(4 * (SX_RSSI_OFFSET_LF_DBM + (int16_t)pkt_rssi_value));
    int16_t snr_q4 = lora_snr_q4(pkt_snr_value);
    if (snr_q4 < 0) {
        rssi_q4 = (int16_t)(rssi_q4 + snr_q4);
    }
    return rssi_q4;
}

int16_t lora_rssi_dbm(uint8_t pkt_rssi_value, uint8_t pkt_snr_value)
{
    /* SPEC §3: -164 + PktRssi, plus floor((q + 2) / 4) when q < 0. With q4 = 4 * (-164 + PktRssi)
     * + (q < 0 ? q : 0) that is floor((q4 + 2) / 4) in every case (for q >= 0, q4 + 2 = 4k + 2):
     * the quarter-dB RSSI rounded to whole dB, halves towards +inf. Floor division without a
     * signed shift; q4 + 2 lies in -782 .. 366. */
    int16_t t = (int16_t)(lora_rssi_q4(pkt_rssi_value, pkt_snr_value) + 2);
    return (int16_t)((t >= 0) ? (t / 4) : -((-t + 3) / 4));
}

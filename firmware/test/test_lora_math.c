/* test_lora_math.c - Frf, time on air and the RSSI/SNR conversion. */
#include "lora_math.h"
#include "minitest.h"
#include "sx1278_regs.h"
#include "wire.h"
#include "golden_vectors.h"

void suite_lora_math(void)
{
    /* Frf = f * 2^19 / 32 MHz: 433 MHz -> 0x6C4000, 434 MHz (reset) -> 0x6C8000. */
    CHECK_EQ_INT(lora_frf_from_hz(433000000ul), 0x6C4000ul, "frf 433 MHz");
    CHECK_EQ_INT(lora_frf_from_hz(434000000ul), SX_FRF_DEFAULT, "frf 434 MHz");
    CHECK_EQ_INT(lora_frf_from_hz(433175000ul), 7097139ul, "frf 433.175 MHz (floor of 7097139.2)");
    CHECK_EQ_INT(lora_hz_from_frf(0x6C4000ul), 433000000ul, "inverse 433 MHz");
    for (uint32_t f = 137000000ul; f <= 525000000ul; f += 7654321ul) {
        uint32_t frf = lora_frf_from_hz(f);
        unsigned long long exact = ((unsigned long long)f << 19) / 32000000ull;
        CHECK(frf == exact, "frf(%lu) = %lu, 64-bit reference %llu", (unsigned long)f, (unsigned long)frf, exact);
    }

    /* SF9 / 125 kHz / CR 4/5 / preamble 8 / CRC / 8 bytes: 30.25 symbols of 4.096 ms. */
    CHECK_EQ_INT(lora_time_on_air_us(9, SX_BW_125K, 1, 8, true, 8), 123904ul, "toa beacon SF9");
    CHECK_EQ_INT(lora_time_on_air_us(9, SX_BW_125K, 1, 8, true, 34), 246784ul, "toa report SF9");
    CHECK_EQ_INT(lora_time_on_air_us(7, SX_BW_125K, 1, 8, true, 8), 36096ul, "toa SF7");
    /* SF12/125 kHz needs LDRO (Tsym 32.768 ms): 8 bytes -> 33.25 symbols. */
    CHECK(lora_ldro_needed(12, SX_BW_125K), "SF12/125k must use LDRO");
    CHECK(lora_ldro_needed(11, SX_BW_125K), "SF11/125k must use LDRO");
    CHECK(!lora_ldro_needed(10, SX_BW_125K), "SF10/125k must not use LDRO");
    CHECK_EQ_INT(lora_time_on_air_us(12, SX_BW_125K, 1, 8, true, 8), 991232ul, "toa SF12 LDRO");
    CHECK_EQ_INT(lora_time_on_air_us(9, 0xF, 1, 8, true, 8), 0ul, "invalid bandwidth gives 0");

    /* Exact quarter-dB RSSI and the wire rounding, against the golden vectors. */
    CHECK_EQ_INT(lora_rssi_q4(67, 0xFE), 4 * (-97) - 2, "rssi_q4 -164+67-0.5");
    CHECK_EQ_INT(lora_snr_q4(0xCF), -49, "snr register is two's complement");
    for (size_t i = 0; i < GV_COUNT(GV_RSSI); i++) {
        const gv_rssi_t *v = &GV_RSSI[i];
        CHECK(wire_rssi_dbm(v->pkt_rssi, v->pkt_snr_reg) == v->rssi_dbm, "rssi(%u,%u) = %d, want %d", v->pkt_rssi,
              v->pkt_snr_reg, wire_rssi_dbm(v->pkt_rssi, v->pkt_snr_reg), v->rssi_dbm);
        CHECK(lora_rssi_dbm(v->pkt_rssi, v->pkt_snr_reg) == v->rssi_dbm, "lora_rssi_dbm(%u,%u) = %d, want %d",
              v->pkt_rssi, v->pkt_snr_reg, lora_rssi_dbm(v->pkt_rssi, v->pkt_snr_reg), v->rssi_dbm);
        CHECK(lora_snr_q4(v->pkt_snr_reg) == v->snr_q, "snr(%u) = %d, want %d", v->pkt_snr_reg,
              lora_snr_q4(v->pkt_snr_reg), v->snr_q);
    }
    CHECK(GV_COUNT(GV_RSSI) >= 10u, "golden RSSI cases present (%zu)", GV_COUNT(GV_RSSI));

    /* SPEC §3's examples: the SNR correction rounds halves towards +inf (PktRssi 100 = -64 dBm). */
    CHECK_EQ_INT(lora_rssi_dbm(100, (uint8_t)-2), -64, "q = -2 adds +0");
    CHECK_EQ_INT(lora_rssi_dbm(100, (uint8_t)-3), -65, "q = -3 adds -1");
    CHECK_EQ_INT(lora_rssi_dbm(100, (uint8_t)-6), -65, "q = -6 adds -1");
    CHECK_EQ_INT(lora_rssi_dbm(100, (uint8_t)-7), -66, "q = -7 adds -2");
    CHECK_EQ_INT(lora_rssi_dbm(100, 40), -64, "q >= 0 adds nothing");

    /* Every register pair: lora_rssi_dbm and wire_rssi_dbm both equal SPEC §3 written as the
     * SPEC writes it in C, -164 + PktRssi + ((int16_t)(q + 2) >> 2) for q < 0 (gcc shifts
     * arithmetically), and cover exactly -196 .. +91. */
    unsigned lora_bad = 0;
    unsigned wire_bad = 0;
    int lo = 1000;
    int hi = -1000;
    for (unsigned r = 0; r < 256u; r++) {
        for (unsigned reg = 0; reg < 256u; reg++) {
            int16_t q = (int16_t)(int8_t)reg;
            int16_t want = (int16_t)(-164 + (int16_t)r + ((q < 0) ? ((int16_t)(q + 2) >> 2) : 0));
            int16_t got = lora_rssi_dbm((uint8_t)r, (uint8_t)reg);
            if (got != want) {
                if (lora_bad++ == 0u) {
                    CHECK(0, "first lora_rssi_dbm mismatch: (%u, q %d) = %d, want %d", r, q, got, want);
                }
            }
            if (wire_rssi_dbm((uint8_t)r, (uint8_t)reg) != want) {
                wire_bad++;
            }
            lo = (want < lo) ? want : lo;
            hi = (want > hi) ? want : hi;
        }
    }
    CHECK_EQ_INT(lora_bad, 0, "lora_rssi_dbm mismatches over 65536 register pairs");
    CHECK_EQ_INT(wire_bad, 0, "wire_rssi_dbm mismatches over 65536 register pairs");
    CHECK(lo == -196 && hi == 91, "RSSI range %d .. %d, SPEC -196 .. +91", lo, hi);
}

/*
 * lora_math.h - pure LoRa arithmetic shared by the driver, the host tests and the
 * simavr chip model: Frf register value, time on air, low-data-rate rule, and the
 * SX1278 packet RSSI/SNR conversion for the 433 MHz (LF) port. Integer math only.
 */
#ifndef LORA_MATH_H
#define LORA_MATH_H

#include <stdbool.h>
#include <stdint.h>

/* Frf = f * 2^19 / 32 MHz, exact in 32-bit arithmetic (no 64-bit division on AVR). */
uint32_t lora_frf_from_hz(uint32_t freq_hz);
/* Inverse, rounded down to 1 Hz. */
uint32_t lora_hz_from_frf(uint32_t frf);

/* Bandwidth in Hz for an SX_BW_* code; 0 for an invalid code. */
uint32_t lora_bw_hz(uint8_t bw_code);

/* Symbol time in microseconds (rounded down). */
uint32_t lora_symbol_us(uint8_t sf, uint8_t bw_code);

/* Low data rate optimisation is mandatory when the symbol time exceeds 16 ms. */
bool lora_ldro_needed(uint8_t sf, uint8_t bw_code);

/* Time on air in microseconds of an explicit-header packet (datasheet 4.1.1.7).
 * cr is 1..4 for 4/5..4/8. */
uint32_t lora_time_on_air_us(uint8_t sf, uint8_t bw_code, uint8_t cr, uint16_t preamble_len,
                             bool crc_on, uint8_t payload_len);

/* SNR in quarter dB: RegPktSnrValue is two's complement in 0.25 dB steps. */
int16_t lora_snr_q4(uint8_t pkt_snr_value);

/* Packet RSSI in quarter dB at 433 MHz: 4 * (-164 + PktRssiValue), plus the SNR
 * (in quarter dB) when the SNR is negative. */
int16_t lora_rssi_q4(uint8_t pkt_rssi_value, uint8_t pkt_snr_value);

/* Whole-dB packet RSSI, SPEC §3: -164 + PktRssiValue, plus floor((snr_q + 2) / 4) (the SNR
 * rounded to whole dB, halves towards +inf) when snr_q < 0. wire_rssi_dbm() is this function. */
int16_t lora_rssi_dbm(uint8_t pkt_rssi_value, uint8_t pkt_snr_value);

#endif /* LORA_MATH_H */

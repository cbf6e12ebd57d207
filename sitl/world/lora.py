"""LoRa and SX1278 facts the rest of the world model builds on.

Time on air follows Semtech's SX1276/77/78 datasheet (section 4.1.1.7): symbol time
2^SF/BW, preamble (Npre + 4.25) symbols, payload symbols
8 + max(ceil((8PL - 4SF + 28 + 16CRC - 20IH) / (4(SF - 2DE))) (CR + 4), 0).
Demodulation floors (SNR limits) are the datasheet's table: SF7 -7.5 dB ... SF12 -20 dB.
Packet RSSI for the low-frequency port (433 MHz) is -164 + PktRssiValue, plus the SNR
(rounded to whole dB, as our firmware reports an integer) when the SNR is negative; SNR is the signed PktSnrValue register over 4 (0.25 dB steps).
"""

from __future__ import annotations

import math

import numpy as np

SF_MIN, SF_MAX = 6, 12
#: demodulation SNR floor per spreading factor, dB (datasheet table "Range of spreading factors")
DEMOD_FLOOR_DB = {6: -5.0, 7: -7.5, 8: -10.0, 9: -12.5, 10: -15.0, 11: -17.5, 12: -20.0}
#: RSSI offset of the SX1278 low-frequency port (RFI_LF, 433 MHz band), dB
RSSI_OFFSET_LF_DB = -164.0
BOLTZMANN_DBM_HZ = -174.0
#: the LoRa settings the node, FL and GL firmware are built for (firmware/src/sx1278.c,
#: ``sx1278_default_config``; SPEC.md §1: SF9, 125 kHz, CR 4/5, 8-symbol preamble, 8-byte beacon),
#: keyed like ``RadioParams``; the link's timing (``sitl.link.LoraLink``) is this configuration's
FIRMWARE_RADIO = {"sf": 9, "bw_hz": 125e3, "cr": 1, "preamble_symbols": 8, "payload_bytes": 8}


def demod_floor_db(sf: int) -> float:
    """SNR below which a packet at this spreading factor cannot be demodulated."""
    if sf not in DEMOD_FLOOR_DB:
        raise ValueError(f"spreading factor must be {SF_MIN}..{SF_MAX}, got {sf}")
    return DEMOD_FLOOR_DB[sf]


def noise_floor_dbm(bw_hz: float, noise_figure_db: float = 6.0) -> float:
    """Thermal noise in the receiver bandwidth: -174 + 10 log10(BW) + NF."""
    return BOLTZMANN_DBM_HZ + 10.0 * math.log10(bw_hz) + noise_figure_db


def sensitivity_dbm(sf: int, bw_hz: float, noise_figure_db: float = 6.0) -> float:
    return noise_floor_dbm(bw_hz, noise_figure_db) + demod_floor_db(sf)


def symbol_time_s(sf: int, bw_hz: float) -> float:
    return (2**sf) / bw_hz


def low_data_rate_optimize(sf: int, bw_hz: float) -> bool:
    """The datasheet requires LDRO when the symbol time exceeds 16 ms."""
    return symbol_time_s(sf, bw_hz) > 0.016


def time_on_air_s(
    payload_bytes: int,
    sf: int = 9,
    bw_hz: float = 125e3,
    cr: int = 1,
    preamble_symbols: int = 8,
    crc: bool = True,
    explicit_header: bool = True,
    ldro: bool | None = None,
) -> float:
    """LoRa packet time on air. ``cr`` is 1..4 for coding rates 4/5..4/8."""
    if not 1 <= cr <= 4:
        raise ValueError(f"coding rate index must be 1..4 (4/5..4/8), got {cr}")
    demod_floor_db(sf)
    de = low_data_rate_optimize(sf, bw_hz) if ldro is None else ldro
    t_sym = symbol_time_s(sf, bw_hz)
    t_pre = (preamble_symbols + 4.25) * t_sym
    ih = 0 if explicit_header else 1
    num = 8 * payload_bytes - 4 * sf + 28 + 16 * int(crc) - 20 * ih
    n_pay = 8 + max(math.ceil(num / (4 * (sf - 2 * int(de)))) * (cr + 4), 0)
    return t_pre + n_pay * t_sym


def total_power_dbm(signal_dbm, noise_dbm):
    """Signal plus noise power, what the chip's RSSI measures in-band."""
    return 10.0 * np.log10(10.0 ** (np.asarray(signal_dbm) / 10.0) + 10.0 ** (np.asarray(noise_dbm) / 10.0))


def sx1278_pkt_registers(total_power_dbm_, snr_db):
    """The chip's PktRssiValue (0..255) and PktSnrValue (int8) for a packet.

    ``total_power_dbm_`` is the in-band signal+noise power the RSSI block measures and
    ``snr_db`` the SNR estimate; both are rounded and clipped to the register ranges.
    """
    pkt_rssi = np.clip(np.rint(np.asarray(total_power_dbm_, dtype=float) - RSSI_OFFSET_LF_DB), 0, 255)
    pkt_snr = np.clip(np.rint(np.asarray(snr_db, dtype=float) * 4.0), -128, 127)
    return pkt_rssi.astype(np.int16), pkt_snr.astype(np.int16)


def sx1278_rssi_snr(pkt_rssi, pkt_snr):
    """RSSI (dBm) and SNR (dB) as the firmware reports them from the two registers."""
    q = np.asarray(pkt_snr, dtype=np.int64)
    snr_db = q / 4.0
    # the firmware adds the SNR rounded to whole dB (halves up) so the RSSI stays an integer
    # (firmware/protocol/SPEC.md): floor((q + 2) / 4) when q < 0
    snr_whole_db = np.where(q < 0, np.floor_divide(q + 2, 4), 0)
    rssi_dbm = RSSI_OFFSET_LF_DB + np.asarray(pkt_rssi, dtype=float) + snr_whole_db
    return rssi_dbm, snr_db


def prx_from_report(rssi_dbm, snr_db):
    """The companion's received power: P_rx = RSSI - 10 log10(1 + 10^(-SNR/10)).

    If RSSI is the in-band signal+noise power and SNR = S/N, this returns S exactly.
    (For SNR < 0 the SX1278 already folds the SNR into its RSSI, so the formula then
    under-reads S; policies that care can use ``rssi_dbm`` and ``snr_db`` directly.)
    """
    rssi = np.asarray(rssi_dbm, dtype=float)
    snr = np.asarray(snr_db, dtype=float)
    return rssi - 10.0 * np.log10(1.0 + 10.0 ** (-snr / 10.0))

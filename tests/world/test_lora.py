import math

import numpy as np
import pytest

from sitl.world import lora


def test_time_on_air_worked_example():
    # SF9, 125 kHz, CR 4/5, 8-symbol preamble, CRC on, explicit header, 8-byte payload
    assert lora.time_on_air_s(8, sf=9, bw_hz=125e3, cr=1, preamble_symbols=8) == pytest.approx(0.123904, abs=1e-6)


def test_time_on_air_grows_with_sf_and_uses_ldro_at_sf12():
    toas = [lora.time_on_air_s(8, sf=sf) for sf in range(7, 13)]
    assert all(b > a for a, b in zip(toas, toas[1:], strict=False))
    assert lora.low_data_rate_optimize(12, 125e3) and not lora.low_data_rate_optimize(10, 125e3)
    # SF12/125 kHz, 8 bytes with LDRO: 8.25+... symbols; check against the formula by hand
    t_sym = 4096 / 125e3
    n_pay = 8 + math.ceil((64 - 48 + 28 + 16) / (4 * (12 - 2))) * 5
    assert lora.time_on_air_s(8, sf=12) == pytest.approx((12.25 + n_pay) * t_sym)


def test_demod_floors_and_noise():
    assert lora.demod_floor_db(7) == -7.5 and lora.demod_floor_db(12) == -20.0
    assert lora.noise_floor_dbm(125e3, 6.0) == pytest.approx(-117.03, abs=0.01)
    assert lora.sensitivity_dbm(12, 125e3) == pytest.approx(-137.0, abs=0.1)
    with pytest.raises(ValueError):
        lora.demod_floor_db(13)


def test_sx1278_quantisation_and_rssi_formula():
    # positive SNR: RSSI = -164 + PktRssi, 1 dB steps; SNR in 0.25 dB steps
    reg_rssi, reg_snr = lora.sx1278_pkt_registers(-100.4, 7.13)
    assert (int(reg_rssi), int(reg_snr)) == (64, 29)
    rssi, snr = lora.sx1278_rssi_snr(reg_rssi, reg_snr)
    assert rssi == -100.0 and snr == 7.25
    # negative SNR is folded into the RSSI
    rssi, snr = lora.sx1278_rssi_snr(47, -30)
    assert snr == -7.5 and rssi == -164 + 47 - 7  # -7.5 rounded halves up, 1 dB steps
    # register ranges clip
    r, s = lora.sx1278_pkt_registers(np.array([-200.0, 200.0]), np.array([-99.0, 99.0]))
    assert list(r) == [0, 255] and list(s) == [-128, 127]


def test_prx_recovers_signal_power_from_total_power_and_snr():
    signal = np.array([-90.0, -105.0, -112.0])
    noise = -117.0
    total = lora.total_power_dbm(signal, noise)
    snr = signal - noise
    assert np.allclose(lora.prx_from_report(total, snr), signal, atol=1e-9)
    # through the chip's quantisation it is within the 1 dB RSSI step
    reg_r, reg_s = lora.sx1278_pkt_registers(total, snr)
    rssi, snr_q = lora.sx1278_rssi_snr(reg_r, reg_s)
    assert np.all(np.abs(lora.prx_from_report(rssi, snr_q) - signal) < 0.8)

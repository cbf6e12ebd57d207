"""bayes scores a report below 0 dB SNR at the signal power it measured: there the SX1278's
packet RSSI already holds the SNR (firmware/protocol/SPEC.md §3), so the paper's P_rx
under-reads the signal by about |SNR|; above 0 dB the report is scored at its P_rx."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from policies.api import SlotObservation
from policies.bayes import BayesPolicy
from policies.tasks import make_task
from sitl.world import lora


def _report(signal_dbm: float, noise_dbm: float) -> SlotObservation:
    """A heard beacon as the firmware reports it and the companion reads it (no estimate noise)."""
    snr = signal_dbm - noise_dbm
    regs = lora.sx1278_pkt_registers(lora.total_power_dbm(signal_dbm, noise_dbm), snr)
    rssi, snr_db = (float(np.asarray(x)) for x in lora.sx1278_rssi_snr(*regs))
    prx = float(lora.prx_from_report(rssi, snr_db))
    return SlotObservation(slot=0, t_s=0.0, pos_enu_m=(0.0, 0.0, 300.0), received=True, rssi_dbm=rssi,
                           snr_db=snr_db, prx_dbm=prx, last_move=4)


def _scored(o: SlotObservation, **opts) -> float:
    pol = BayesPolicy(seed=0, **opts)
    pol.reset(make_task("canyon").context(simulation=True))
    pol._record([o])
    return pol.hist_prx[-1]


@pytest.mark.parametrize("signal_dbm", [-121.0, -125.0, -129.0])
def test_a_report_below_0_db_snr_is_scored_at_its_signal_power(signal_dbm):
    noise = lora.noise_floor_dbm(125e3)
    o = _report(signal_dbm, noise)
    assert o.snr_db < 0
    assert o.prx_dbm < signal_dbm - 3.0  # the paper's P_rx under-reads it by about |SNR|
    assert _scored(o) == pytest.approx(signal_dbm, abs=0.75)  # (the registers' whole-dB rounding)
    assert _scored(o, low_snr_signal=False) == o.prx_dbm  # the rounds before


@pytest.mark.parametrize("signal_dbm", [-110.0, -90.0, -60.0])
def test_a_report_at_or_above_0_db_snr_is_scored_at_its_p_rx(signal_dbm):
    o = _report(signal_dbm, lora.noise_floor_dbm(125e3))
    assert o.snr_db >= 0
    assert _scored(o) == o.prx_dbm


def test_a_lost_beacon_carries_no_power_either_way():
    o = dataclasses.replace(_report(-125.0, lora.noise_floor_dbm(125e3)), received=False)
    assert _scored(o) == 0.0

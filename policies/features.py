"""The observation row the environments build per slot, and the reward, vectorised.

Kept apart from the environment classes so the single and the batched environment (and a
learned policy running in the companion from real reports) encode a slot identically.
"""

from __future__ import annotations

import numpy as np

#: column layout of one observation row (the last-action columns follow)
COL_PRX, COL_LOST, COL_SNR, COL_EAST, COL_NORTH, COL_VALID = range(6)
N_COMMON = 6
#: affine normalisation of the physical values: value_norm = (value - offset) / scale
PRX_OFFSET_DBM, PRX_SCALE_DB = -110.0, 20.0
SNR_SCALE_DB = 10.0
POS_SCALE_M = 1000.0
#: clip bounds of the normalised columns (also the observation space bounds)
PRX_CLIP = 4.0
SNR_CLIP = 4.0
POS_CLIP_KM = 50.0


def n_features(discrete: bool) -> int:
    return N_COMMON + (5 if discrete else 2)


def obs_bounds(discrete: bool) -> tuple[np.ndarray, np.ndarray]:
    f = n_features(discrete)
    low = np.zeros(f, dtype=np.float32)
    high = np.ones(f, dtype=np.float32)
    low[COL_PRX], high[COL_PRX] = -PRX_CLIP, PRX_CLIP
    low[COL_SNR], high[COL_SNR] = -SNR_CLIP, SNR_CLIP
    low[COL_EAST:COL_NORTH + 1], high[COL_EAST:COL_NORTH + 1] = -POS_CLIP_KM, POS_CLIP_KM
    if not discrete:
        low[N_COMMON:], high[N_COMMON:] = -1.0, 1.0
    return low, high


def encode_rows(prx_dbm: np.ndarray, snr_db: np.ndarray, received: np.ndarray, rel_en_m: np.ndarray,
                last_action: np.ndarray, discrete: bool) -> np.ndarray:
    """Rows (N, F) float32 for N drones.

    ``last_action`` is (N,) move indices for the discrete variant, or (N, 2) east/north
    velocity as a fraction of the search speed for the continuous one.
    """
    received = np.asarray(received, dtype=bool)
    n = received.shape[0]
    rows = np.zeros((n, n_features(discrete)), dtype=np.float32)
    prx_n = np.clip((np.nan_to_num(prx_dbm, nan=PRX_OFFSET_DBM) - PRX_OFFSET_DBM) / PRX_SCALE_DB,
                    -PRX_CLIP, PRX_CLIP)
    snr_n = np.clip(np.nan_to_num(snr_db, nan=0.0) / SNR_SCALE_DB, -SNR_CLIP, SNR_CLIP)
    rows[:, COL_PRX] = np.where(received, prx_n, 0.0)
    rows[:, COL_LOST] = ~received
    rows[:, COL_SNR] = np.where(received, snr_n, 0.0)
    rows[:, COL_EAST:COL_NORTH + 1] = np.clip(np.asarray(rel_en_m) / POS_SCALE_M, -POS_CLIP_KM, POS_CLIP_KM)
    rows[:, COL_VALID] = 1.0
    if discrete:
        rows[np.arange(n), N_COMMON + np.asarray(last_action, dtype=int)] = 1.0
    else:
        rows[:, N_COMMON:] = np.clip(np.asarray(last_action, dtype=float).reshape(n, 2), -1.0, 1.0)
    return rows


def power_reward(prx_dbm: np.ndarray, received: np.ndarray, floor_dbm: np.ndarray,
                 peak_dbm: np.ndarray) -> np.ndarray:
    """The paper's reward, normalised: 0 at the demodulation floor (and for a lost beacon),
    1 at the mean power straight above the person, clipped to [0, 1.5]."""
    span = np.maximum(np.asarray(peak_dbm) - np.asarray(floor_dbm), 1.0)
    r = (np.nan_to_num(prx_dbm, nan=-1e9) - floor_dbm) / span
    return np.where(received, np.clip(r, 0.0, 1.5), 0.0)


def shaped_reward(power_r: np.ndarray, dist_before_m: np.ndarray, dist_after_m: np.ndarray,
                  step_m: np.ndarray, found: np.ndarray) -> np.ndarray:
    """Shaped option: a potential-based progress term (metres closed per slot step), a small
    share of the power reward, a slot cost, and a bonus on finding."""
    progress = (np.asarray(dist_before_m) - np.asarray(dist_after_m)) / np.asarray(step_m)
    return 0.1 * power_r + progress - 0.05 + 10.0 * np.asarray(found, dtype=float)

"""The learned policies' network (the paper's deep RL DNN) and its weights file format.

Layout, after the paper's Fig. "deep RL framework": an LSTM over the slot observations,
a fully connected + sigmoid hidden layer, and a softmax over the five moves. The LSTM
carries its state across the whole search (it sees every slot, not only the last H), so
a slot costs one LSTM cell step; the value head (a learned REINFORCE baseline) reads the
LSTM output.

For the meta policy the parameters are split as in the paper's Algorithm 2:
``psi`` (LSTM, hidden layer, value head) is meta-trained only; ``phi`` (the output
layer, ``out_w``/``out_b``) is the fast part adapted on the new environment's own data.
:meth:`PolicyNet.logits` accepts a per-drone ``phi`` so a batch of drones can fly with
different adapted heads.

Inputs: the last ``window`` rows of :mod:`policies.features` (the env's encoding). The
newest row, re-scaled, plus a few parameter-free summaries of the window
(:func:`window_features`: a ridge least-squares fit of the received power against
position, i.e. the local power gradient, the spread of the positions it was measured
over, the share of received beacons and the window's mean power) feed the LSTM. The
summaries are functions of the same history the paper's LSTM reads; they give REINFORCE a
usable direction signal within a CPU-minutes budget.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from policies import features as F
from policies.registry import PolicyUnavailable

#: the weights file format tag; bump when the network layout changes
WEIGHTS_FORMAT = "lorasar-learned/1"
N_ACTIONS = 5
#: positions (already in km) are divided by this before entering the LSTM
POS_INPUT_SCALE_KM = 5.0
#: ridge term of the power-gradient fit, km^2
GRAD_RIDGE_KM2 = 0.02
#: the fitted gradient (normalised power per km) is multiplied by this before tanh
GRAD_INPUT_GAIN = 2.0
N_DERIVED = 9
#: the vector to the strongest slot of the window (km) is multiplied by this
PEAK_INPUT_GAIN = 2.5


class WeightsError(PolicyUnavailable):
    """A weights file is missing, unreadable or does not match the network asked for."""


@dataclass(frozen=True)
class NetConfig:
    """Shape of the policy network (stored in every weights file)."""

    n_obs: int = F.n_features(True)
    """columns of one observation row (LoRaSAR-v0: 11)"""
    window: int = 64
    """slots of history the derived features summarise"""
    action_repeat: int = 4
    """T: a chosen move (E, W, N, S) is held for T slots, open loop (the paper's next-T-actions
    output, restricted to legs of one move); a hover lasts one slot"""
    lstm_hidden: int = 64
    """LSTM state size"""
    fc_hidden: int = 64
    """fully connected + sigmoid layer width"""
    n_actions: int = N_ACTIONS
    """softmax outputs: E, W, N, S, H"""


def window_features(window: np.ndarray) -> np.ndarray:
    """Summaries of windows of rows (B, W, n_obs), oldest first -> (B, 9) float32:
    tanh(gain * d power / d east, d power / d north) from a ridge fit over received rows,
    the east/north standard deviation of their positions (km), the received share, the
    mean normalised power, the (squashed) vector from the newest position to the window's
    strongest slot, and how much stronger that slot was. Plain numpy: the same code
    serves training and flight."""
    w = np.asarray(window, dtype=np.float64)
    m = ((w[..., F.COL_VALID] > 0.5) & (w[..., F.COL_LOST] < 0.5)).astype(np.float64)
    n = np.maximum(m.sum(1), 1.0)
    pos = w[..., F.COL_EAST:F.COL_NORTH + 1]
    y = w[..., F.COL_PRX]
    mu_p = (pos * m[..., None]).sum(1) / n[:, None]
    mu_y = (y * m).sum(1) / n
    xc = (pos - mu_p[:, None]) * m[..., None]
    yc = (y - mu_y[:, None]) * m
    xtx = np.einsum("bki,bkj->bij", xc, xc) + GRAD_RIDGE_KM2 * np.eye(2)
    xty = np.einsum("bki,bk->bi", xc, yc)
    grad = np.linalg.solve(xtx, xty[..., None])[..., 0]
    spread = np.sqrt(np.diagonal(xtx, axis1=1, axis2=2) / n[:, None])
    valid = np.maximum((w[..., F.COL_VALID] > 0.5).sum(1), 1.0)
    share = m.sum(1) / valid
    # where in the window the power was highest, relative to the newest position, and by how much
    masked = np.where(m > 0, y, -np.inf)
    best = np.argmax(masked, axis=1)
    has = m.sum(1) > 0
    ar = np.arange(w.shape[0])
    to_peak = np.where(has[:, None], pos[ar, best] - pos[:, -1], 0.0)
    gain = np.where(has & (m[:, -1] > 0), y[ar, best] - y[:, -1], np.where(has, y[ar, best] - mu_y, 0.0))
    out = np.concatenate([np.tanh(GRAD_INPUT_GAIN * grad), spread, share[:, None], mu_y[:, None],
                          np.tanh(PEAK_INPUT_GAIN * to_peak), gain[:, None]], axis=1)
    return out.astype(np.float32)


def encode_input(window: np.ndarray) -> np.ndarray:
    """The LSTM input for one slot from the window of rows ending at it (B, W, n_obs) -> (B, n_in)."""
    last = np.array(window[:, -1], dtype=np.float32)
    last[:, F.COL_EAST:F.COL_NORTH + 1] /= POS_INPUT_SCALE_KM
    return np.concatenate([last, window_features(window)], axis=1)


class PolicyNet(nn.Module):
    """LSTM -> FC + sigmoid -> softmax over moves, with a value baseline head."""

    def __init__(self, cfg: NetConfig = NetConfig()):
        super().__init__()
        self.cfg = cfg
        self.cell = nn.LSTMCell(cfg.n_obs + N_DERIVED, cfg.lstm_hidden)
        self.fc = nn.Linear(cfg.lstm_hidden, cfg.fc_hidden)
        self.value_head = nn.Linear(cfg.lstm_hidden, 1)
        self.out_w = nn.Parameter(torch.zeros(cfg.n_actions, cfg.fc_hidden))
        self.out_b = nn.Parameter(torch.zeros(cfg.n_actions))
        nn.init.orthogonal_(self.out_w, gain=0.01)
        nn.init.orthogonal_(self.value_head.weight, gain=1.0)
        nn.init.zeros_(self.value_head.bias)

    # -- state -----------------------------------------------------------------------------------
    def initial_state(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        z = torch.zeros(batch, self.cfg.lstm_hidden)
        return z, z.clone()

    def phi(self) -> dict[str, torch.Tensor]:
        """The fast (adapted) parameters, unbatched."""
        return {"out_w": self.out_w, "out_b": self.out_b}

    def psi_parameters(self) -> list[nn.Parameter]:
        return [p for n, p in self.named_parameters() if n not in ("out_w", "out_b")]

    # -- forward ---------------------------------------------------------------------------------
    def step(self, inp: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor]):
        """One slot for a batch: inputs (B, n_in) from :func:`encode_input` -> LSTM output (B, hidden), state."""
        h, c = self.cell(inp, state)
        return h, (h, c)

    def unroll(self, inputs: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor],
               starts: torch.Tensor) -> torch.Tensor:
        """inputs (L, B, n_in), ``starts`` (L, B) true where an episode begins (state zeroed
        before that row) -> LSTM outputs (L, B, hidden)."""
        h, c = state
        outs = []
        x = inputs
        for t in range(inputs.shape[0]):
            keep = (~starts[t]).float().unsqueeze(1)
            h, c = self.cell(x[t], (h * keep, c * keep))
            outs.append(h)
        return torch.stack(outs)

    def hidden(self, feat: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.fc(feat))

    def logits(self, feat: torch.Tensor, phi: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
        """Action logits from LSTM outputs (..., hidden). ``phi`` unbatched (out_w (A, F)),
        or batched with the same leading shape as ``feat`` minus its last axis."""
        z = self.hidden(feat)
        if phi is None:
            phi = self.phi()
        w, b = phi["out_w"], phi["out_b"]
        if w.dim() == 2:
            return z @ w.T + b
        return torch.einsum("...f,...af->...a", z, w) + b

    def value(self, feat: torch.Tensor) -> torch.Tensor:
        return self.value_head(feat).squeeze(-1)

    def numpy_params(self) -> dict[str, np.ndarray]:
        """float64 copies of the weights for :class:`NumpyStepper` (fast one-drone inference)."""
        return {k: v.detach().double().numpy().copy() for k, v in self.state_dict().items()}


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


class NumpyStepper:
    """One drone's forward pass in numpy (an LSTM cell step plus the heads): the same
    numbers as :class:`PolicyNet` (float64), without torch's per-call overhead."""

    def __init__(self, net: PolicyNet):
        p = net.numpy_params()
        self.w_ih, self.w_hh = p["cell.weight_ih"], p["cell.weight_hh"]
        self.b = p["cell.bias_ih"] + p["cell.bias_hh"]
        self.fc_w, self.fc_b = p["fc.weight"], p["fc.bias"]
        self.hid = net.cfg.lstm_hidden

    def step(self, inp: np.ndarray, h: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = self.w_ih @ inp + self.w_hh @ h + self.b
        n = self.hid
        i, f, gg, o = _sigmoid(g[:n]), _sigmoid(g[n:2 * n]), np.tanh(g[2 * n:3 * n]), _sigmoid(g[3 * n:])
        c = f * c + i * gg
        return o * np.tanh(c), c

    def hidden(self, h: np.ndarray) -> np.ndarray:
        """FC + sigmoid layer for LSTM outputs (..., hidden)."""
        return _sigmoid(h @ self.fc_w.T + self.fc_b)

    def logits(self, h: np.ndarray, out_w: np.ndarray, out_b: np.ndarray) -> np.ndarray:
        return out_w @ self.hidden(h) + out_b

    def adapt(self, out_w: np.ndarray, out_b: np.ndarray, feats: np.ndarray, actions: np.ndarray,
              adv: np.ndarray, weight: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
        """One step of :func:`policies.learned.learners.adapt_phi` for one support set, in closed
        form: the REINFORCE surrogate's gradient with respect to the output layer."""
        z = self.hidden(feats)
        logits = z @ out_w.T + out_b
        p = np.exp(logits - logits.max(axis=1, keepdims=True))
        p /= p.sum(axis=1, keepdims=True)
        onehot = np.eye(out_w.shape[0])[actions]
        coef = -(weight * adv) / max(float(weight.sum()), 1.0)
        dlog = coef[:, None] * (onehot - p)
        return out_w - alpha * (dlog.T @ z), out_b - alpha * dlog.sum(axis=0)


# -- weights files -------------------------------------------------------------------------------
def save_weights(path: str | Path, net: PolicyNet, kind: str, meta: dict[str, Any] | None = None,
                 extra: dict[str, Any] | None = None) -> None:
    """Write a weights file: format tag, kind (rl/meta), net config, state dict, metadata."""
    blob = {"format": WEIGHTS_FORMAT, "kind": kind, "net_config": dataclasses.asdict(net.cfg),
            "state_dict": net.state_dict(), "meta": dict(meta or {})}
    if extra:
        blob.update(extra)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)


def read_blob(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if path.exists() and not path.is_file():
        raise WeightsError(f"weights file {path} is not a file (a folder?)")
    if not path.is_file():
        raise WeightsError(f"weights file {path} does not exist (train it with `python -m policies train`)")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises many types for a corrupt file
        raise WeightsError(f"weights file {path} is not a readable torch file: {exc}") from exc
    if not isinstance(blob, dict) or blob.get("format") != WEIGHTS_FORMAT:
        got = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        raise WeightsError(f"weights file {path}: format {got!r}, expected {WEIGHTS_FORMAT!r}")
    return blob


def load_weights(path: str | Path, kind: str | None = None) -> tuple[PolicyNet, dict[str, Any]]:
    """Read a weights file into a new network; checks the kind and every tensor's shape."""
    blob = read_blob(path)
    if kind is not None and blob.get("kind") != kind:
        raise WeightsError(f"weights file {path}: holds a {blob.get('kind')!r} policy, expected {kind!r}")
    try:
        cfg = NetConfig(**blob["net_config"])
    except (KeyError, TypeError) as exc:
        raise WeightsError(f"weights file {path}: bad net_config {blob.get('net_config')!r}: {exc}") from exc
    if cfg.n_obs != F.n_features(True) or cfg.n_actions != N_ACTIONS:
        raise WeightsError(f"weights file {path}: network takes {cfg.n_obs} inputs / {cfg.n_actions} actions, "
                           f"the environment has {F.n_features(True)} / {N_ACTIONS}")
    net = PolicyNet(cfg)
    want = net.state_dict()
    got = blob.get("state_dict", {})
    missing = sorted(set(want) - set(got))
    unexpected = sorted(set(got) - set(want))
    if missing or unexpected:
        raise WeightsError(f"weights file {path}: missing tensors {missing}, unexpected tensors {unexpected}")
    for name, tensor in want.items():
        if tuple(got[name].shape) != tuple(tensor.shape):
            raise WeightsError(f"weights file {path}: tensor {name!r} has shape {tuple(got[name].shape)}, "
                               f"the network needs {tuple(tensor.shape)}")
    net.load_state_dict(got)
    net.eval()
    return net, blob

"""The learned policies: deep RL (``rl``, the paper's Algorithm 1) and deep meta-RL
(``meta``, Algorithm 2) — network, learners, experience collection and Policy objects.

``POLICIES`` is what ``policies.make`` looks up: name -> factory ``(**kwargs) -> Policy``;
``weights=PATH`` overrides the shipped ``policies/weights/<name>.pt``. A missing or
mismatched weights file raises :class:`~policies.learned.net.WeightsError` (a
``PolicyUnavailable``) naming the file.
"""

from policies.learned.agent import DEFAULT_WEIGHTS, LearnedPolicy, make_meta, make_rl
from policies.learned.net import WeightsError

POLICIES = {"rl": make_rl, "meta": make_meta}

__all__ = ["DEFAULT_WEIGHTS", "POLICIES", "LearnedPolicy", "WeightsError", "make_meta", "make_rl"]

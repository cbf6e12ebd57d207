"""The policy registry (``policies.make`` / ``policies.available``) and the gymnasium ids.

Policies are built by name through small factory functions that import their module on
first use, so ``import policies`` stays light. The learned policies (``rl``, ``meta``) are
provided by ``policies.learned``: that package exposes ``POLICIES``, a dict from name to a
factory ``(**kwargs) -> Policy``; a factory whose weights are missing raises
:class:`PolicyUnavailable` naming the file.
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import Callable
from typing import Any

log = logging.getLogger(__name__)

ENV_IDS = ("LoRaSAR-v0", "LoRaSARContinuous-v0")
LEARNED = ("rl", "meta")


class PolicyUnavailable(LookupError):
    """A policy name is unknown, or known but not usable yet (missing module or weights)."""


_BUILTIN: dict[str, tuple[str, str]] = {"oracle": ("policies.oracle", "OraclePolicy"),
                                        "greedy": ("policies.greedy", "GreedyPolicy"),
                                        "bayes": ("policies.bayes", "BayesPolicy")}
"""the built-in policies: module and class, imported on first use"""


def builtin_class(name: str) -> type | None:
    """The class of the built-in policy ``name`` (its module imported now), or None for any
    other name: what a caller reads off a policy before building it (``needs_truth``). A
    learned policy's class is known only once its factory has built it."""
    if name not in _BUILTIN:
        return None
    module, cls_name = _BUILTIN[name]
    return getattr(importlib.import_module(module), cls_name)


def _learned() -> dict[str, Callable[..., Any]]:
    try:
        mod = importlib.import_module("policies.learned")
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith("policies.learned"):
            return {}
        raise
    return dict(getattr(mod, "POLICIES", {}))


def available() -> list[str]:
    """Names ``make`` knows (a learned one may still fail if its weights are missing)."""
    return sorted(set(_BUILTIN) | set(_learned()))


def make(name: str, **kwargs: Any):
    """Build the policy ``name`` (oracle, greedy, bayes, rl, meta) with its keyword options."""
    if name in _BUILTIN:
        return builtin_class(name)(**kwargs)
    learned = _learned()
    if name in learned:
        return learned[name](**kwargs)
    if name in LEARNED:
        raise PolicyUnavailable(
            f"policy {name!r} is not available: policies.learned does not provide it yet "
            f"(expected policies.learned.POLICIES[{name!r}] and its weights under policies/weights/)"
        )
    raise PolicyUnavailable(f"unknown policy {name!r}; available: {', '.join(available())}")


def register_envs() -> None:
    """Register the gymnasium ids (lazily: the env module is imported by gymnasium.make)."""
    from gymnasium.envs.registration import register, registry

    for env_id, cls in zip(ENV_IDS, ("LoRaSAREnv", "LoRaSARContinuousEnv"), strict=True):
        if env_id not in registry:
            register(id=env_id, entry_point=f"policies.env:{cls}", max_episode_steps=None)

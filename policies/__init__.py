"""Policies of the LoRa search: the gymnasium environment, oracle/greedy/bayes, rl/meta, evaluation.

``import policies`` registers the gymnasium ids ``LoRaSAR-v0`` and
``LoRaSARContinuous-v0`` (lazily; no environment is built) and exposes the registry.
"""

from policies.registry import ENV_IDS, PolicyUnavailable, available, make, register_envs

register_envs()

__all__ = ["ENV_IDS", "PolicyUnavailable", "available", "make", "register_envs"]

"""The companion: the autonomous search process (``python -m companion``).

Modules: ``config`` (the one frozen config dataclass), ``safety`` (the pure safety state machine),
``ingest`` (pyserial + wire decoder), ``vehicle`` (the thin MAVSDK layer), ``mission`` and
``startup`` (the slot loop on the vehicle clock), ``record`` (flight record), ``replay``,
``policy_loader``, ``bench``. See ``companion/README.md``.
"""

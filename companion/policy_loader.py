"""Build the policy the companion flies: a registry name, ``module:Class`` or ``path/file.py:Class``."""

from __future__ import annotations

import importlib
import importlib.util
import logging
from pathlib import Path
from typing import Any

from policies.api import SearchContext

log = logging.getLogger(__name__)

class PolicyLoadError(LookupError):
    """The policy (or its weights) cannot be built; the message names it. ``key``: the setting at
    fault ("policy", "weights" or "policy_options"), for the caller to name with its origin."""

    def __init__(self, message: str, key: str = "policy") -> None:
        super().__init__(message)
        self.key = key


def parse_policy_options(text: str | None) -> dict[str, Any]:
    """``"low_ground_prior=0; temper=0.4"`` -> ``{"low_ground_prior": 0, "temper": 0.4}`` (values
    read as JSON where they parse, a list as a tuple, else kept as the string); ValueError on an
    item that is not KEY=VALUE."""
    import json

    out: dict[str, Any] = {}
    for item in (text or "").split(";"):
        if not item.strip():
            continue
        key, sep, raw = item.partition("=")
        if not sep or not key.strip() or not key.strip().isidentifier():
            raise ValueError(f"{item.strip()!r}: KEY=VALUE expected (items separated by ';')")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw.strip()
        out[key.strip()] = tuple(value) if isinstance(value, list) else value
    return out


_FILE_MODULES: dict[Path, Any] = {}
"""policy files already imported, by resolved path: config validation reads the class and the
mission builds it from the same module, so the file runs once"""


def _policy_class(name: str) -> Any:
    """The class ``name`` (``module:Class`` or ``path/file.py:Class``) names; PolicyLoadError
    naming what is missing."""
    target, _, cls_name = name.rpartition(":")
    if target.endswith(".py"):
        path = Path(target)
        if not path.exists():
            raise PolicyLoadError(f"policy file {path} does not exist")
        key = path.resolve()
        module = _FILE_MODULES.get(key)
        if module is None:
            spec = importlib.util.spec_from_file_location(f"companion_user_policy_{path.stem}", path)
            if spec is None or spec.loader is None:
                raise PolicyLoadError(f"policy file {path} cannot be imported")
            module = importlib.util.module_from_spec(spec)
            try:
                spec.loader.exec_module(module)
            except Exception as exc:  # noqa: BLE001 - a SyntaxError or whatever the file raises at import
                raise PolicyLoadError(f"policy file {path} cannot be imported: {exc!r}") from exc
            _FILE_MODULES[key] = module
    else:
        try:
            module = importlib.import_module(target)
        except Exception as exc:  # noqa: BLE001 - ImportError, or whatever the module raises at import
            raise PolicyLoadError(f"policy module {target!r} cannot be imported: {exc!r}") from exc
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise PolicyLoadError(f"policy class {cls_name!r} not found in {target}")
    if not isinstance(cls, type):
        raise PolicyLoadError(f"policy {name!r}: {cls_name!r} in {target} is not a class "
                              f"(a {type(cls).__name__})")
    return cls


def _takes_weights(cls: Any) -> bool:
    """Whether ``cls(weights=...)`` is accepted (its __init__ has a ``weights`` or ``**`` parameter)."""
    import inspect

    try:
        params = inspect.signature(cls).parameters.values()
    except (TypeError, ValueError):
        return True  # cannot tell: let the build say
    return any(p.name == "weights" or p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


def policy_needs_truth(name: str) -> bool:
    """Whether the policy ``name`` flies on the ground truth (its class says ``needs_truth``, as
    the oracle does): such a policy may only fly in simulation. False when its class cannot be
    found without building it (a learned policy) or cannot be imported (loading it reports why)."""
    try:
        if ":" in name:
            cls = _policy_class(name)
        else:
            from policies.registry import builtin_class

            cls = builtin_class(name)  # (None for a learned policy: the mission checks the built one)
    except Exception:  # noqa: BLE001 - a policy that cannot be imported is reported when it is loaded
        return False
    return bool(getattr(cls, "needs_truth", False))


def load_policy(name: str, seed: int = 0, weights: str | None = None, options: dict[str, Any] | None = None) -> Any:
    """The policy object for ``name`` (``options``: keyword options for a registry policy, the
    ``policy_options`` setting); errors name the policy, module, weights file or option."""
    if ":" in name:
        cls = _policy_class(name)
        if options:
            raise PolicyLoadError(f"policy {name!r}: policy_options are for a registry policy",
                                  key="policy_options")
        if weights is not None:
            raise PolicyLoadError(f"a weights file ({weights}) is only for a registry policy that takes "
                                  f"weights, not {name!r}", key="weights")
        try:
            return cls()
        except Exception as exc:  # noqa: BLE001 - the user's class failing to build is a load error
            raise PolicyLoadError(f"policy {name!r} cannot be built: {exc!r}") from exc
    import policies
    from policies.registry import builtin_class

    if weights is not None:
        cls = builtin_class(name)
        if cls is not None and not _takes_weights(cls):
            raise PolicyLoadError(f"policy {name!r} takes no weights file (got {weights})", key="weights")
    kwargs: dict[str, Any] = dict(options or {})
    if weights is not None:
        kwargs["weights"] = weights
    try:
        return policies.make(name, **kwargs)
    except policies.PolicyUnavailable as exc:
        raise PolicyLoadError(str(exc)) from exc
    except (FileNotFoundError, OSError) as exc:
        raise PolicyLoadError(f"policy {name!r}: weights cannot be loaded: {exc}", key="weights") from exc
    except (TypeError, ValueError) as exc:  # an option the policy does not take, or a bad value
        if options:
            raise PolicyLoadError(f"policy {name!r}: policy_options {sorted(options or {})}: {exc}",
                                  key="policy_options") from exc
        if weights is not None:
            raise PolicyLoadError(f"policy {name!r}: weights {weights}: {exc}", key="weights") from exc
        raise PolicyLoadError(f"policy {name!r} cannot be built: {exc!r}") from exc


def make_context(cfg: Any, start_en_m: tuple[float, float], vehicle: dict[str, float] | None = None,
                 home_latlon: tuple[float, float] | None = None) -> SearchContext:
    """The SearchContext a policy is reset with (the same for the mission and for replay);
    ``vehicle``: the vehicle's response (``SearchContext.vehicle``), as the mission found it;
    ``home_latlon``: the vehicle's home, where SRTM tiles (``terrain``) are placed."""
    fence = cfg.fence()
    truth = tuple(cfg.truth_en_m) if (cfg.simulation and cfg.truth_en_m is not None) else None
    from companion import terrain as terrain_setting

    terrain = terrain_setting.for_context(getattr(cfg, "terrain", None), getattr(cfg, "terrain_seed", None),
                                          home_latlon, fence.center_en_m, fence.radius_m)
    return SearchContext(
        slot_s=float(cfg.slot_s), speed_m_s=float(cfg.speed_m_s), altitude_m=float(cfg.altitude_m),
        start_enu_m=(float(start_en_m[0]), float(start_en_m[1])),
        fence_center_en_m=fence.center_en_m, fence_radius_m=fence.radius_m,
        found_radius_m=float(cfg.found_radius_m), max_slots=int(cfg.max_mission_s / cfg.slot_s),
        simulation=bool(cfg.simulation), truth_en_m=truth, terrain=terrain,
        look_feedback=getattr(cfg, "look_confirm", "none") != "none", vehicle=dict(vehicle or {}),
    )


def context_record(ctx: SearchContext) -> dict[str, Any]:
    """The context as it goes into a flight record: every field but the height map (which the
    record names through the ``terrain`` setting instead)."""
    import dataclasses

    return {f.name: getattr(ctx, f.name) for f in dataclasses.fields(ctx) if f.name != "terrain"}


def reset_policy(policy: Any, ctx: SearchContext, seed: int) -> None:
    try:
        policy.reset(ctx, seed=seed)
    except TypeError:
        policy.reset(ctx)


def en_to_latlon(east_m: float, north_m: float, home_lat_deg: float, home_lon_deg: float) -> tuple[float, float]:
    """Local tangent-plane (east, north) metres to latitude/longitude around home (shared geodesy)."""
    from sitl.world.geodesy import enu_to_geodetic

    lat, lon, _ = enu_to_geodetic((east_m, north_m, 0.0), home_lat_deg, home_lon_deg)
    return float(lat), float(lon)

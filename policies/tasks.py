"""Search tasks for the environment: a scenario, its channel, and the slot-level physics.

A :class:`Task` is everything that stays fixed during one search: the terrain and its
channel map, the person's and the start position, the radio, the slot timing and the
beacon-loss probability. Building a channel map is the expensive part, so channels are
cached per (scenario name, scenario seed, person position, radio, altitude); meta-training
over many tasks pays for each map once.

The slot physics is the *ideal* move of the paper: in one slot the drone travels
``speed_m_s * slot_s`` metres (40 m by default) along the commanded direction, with no
acceleration transient. The SITL flies the vectorised kinematics in
``sitl/world/kinematics.py`` instead, where a start from rest costs about 30 m and a
reversal at 20 m/s four slots; ``policies.rollout.run_episode(dynamics="multicopter")``
(``python -m policies eval --dynamics multicopter``) flies those offline. For ``bayes`` the
difference is within noise in the canyon (200 searches: mean -1.4 +- 3.9 slots) and about
24 slots on the plain, most of it in the stops to look, which ``bayes``'s ``plan_stops``
wins back to +4.5 +- 5.2 (docs/RESULTS.md, eighteenth round).
The environment keeps the ideal move, the paper's. Positions are clipped to the geofence
circle.
"""

from __future__ import annotations

import copy
import logging
import math
import numbers
import operator
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from policies.api import SearchContext

log = logging.getLogger(__name__)

#: a command whose speed is at most this fraction of the search speed counts as hovering
HOVER_SPEED_FRACTION = 0.1

_CHANNEL_CACHE: OrderedDict[tuple, Any] = OrderedDict()
_CHANNEL_CACHE_SIZE = 64
#: (id of the source channel, shadow seed) -> (the source channel, its copy with that shadowing)
_SHADOW_CACHE: OrderedDict[tuple, tuple[Any, Any]] = OrderedDict()
_SHADOW_CACHE_SIZE = 8


class TaskError(ValueError):
    """A task option is missing or malformed (the message names the option)."""


@dataclass(frozen=True)
class Task:
    """One search: world, geometry, timing and loss. Immutable; share it freely."""

    scenario: Any
    """the ``sitl.world.Scenario`` the task came from"""
    channel: Any
    """the ``sitl.world.Channel`` (cached, shared between tasks with the same map)"""
    person_en_m: tuple[float, float]
    """the person's true position (east, north), metres from home"""
    start_en_m: tuple[float, float]
    """where the search begins (east, north), metres from home"""
    altitude_m: float
    speed_m_s: float
    slot_s: float
    found_radius_m: float
    max_slots: int
    loss_probability: float
    """extra probability that a beacon report is lost, on top of the channel's own losses"""
    fence_center_en_m: tuple[float, float]
    fence_radius_m: float
    floor_dbm: float
    """received power at the demodulation floor (reward zero point)"""
    peak_dbm: float
    """mean received power straight above the person (reward one point)"""

    @property
    def step_m(self) -> float:
        return self.speed_m_s * self.slot_s

    @property
    def start_distance_m(self) -> float:
        return float(math.dist(self.start_en_m, self.person_en_m))

    @property
    def oracle_slots(self) -> int:
        """Slots the straight flight needs to stand over the person, counting the hover slot."""
        d = self.start_distance_m
        if d <= self.found_radius_m:
            return 1
        return int(math.ceil((d - self.found_radius_m) / self.step_m)) + 1

    def context(self, simulation: bool = True, with_truth: bool = False) -> SearchContext:
        """What a policy may know before the first slot (the truth only for the oracle)."""
        radio = self.scenario.radio
        radio_facts: dict[str, float] = {}
        for key in ("tx_power_dbm", "sf", "bw_hz", "freq_mhz", "frequency_mhz", "noise_figure_db"):
            if hasattr(radio, key):
                radio_facts[key] = float(getattr(radio, key))
        radio_facts["floor_dbm"] = self.floor_dbm
        return SearchContext(
            slot_s=self.slot_s,
            speed_m_s=self.speed_m_s,
            altitude_m=self.altitude_m,
            start_enu_m=self.start_en_m,
            fence_center_en_m=self.fence_center_en_m,
            fence_radius_m=self.fence_radius_m,
            found_radius_m=self.found_radius_m,
            max_slots=self.max_slots,
            simulation=simulation,
            truth_en_m=self.person_en_m if with_truth else None,
            radio=radio_facts,
            terrain=self.channel.terrain,
            look_feedback=True,  # the environment's found rule judges every look
        )

    def with_shadow_seed(self, shadow_seed: int | None) -> Task:
        """The same task with a fresh shadowing field drawn from ``shadow_seed`` (None: unchanged).

        The mean-power and LoS maps are shared with this task; only the correlated
        shadowing realisation changes, which is what makes episodes of one scenario
        statistically independent without rebuilding a map (tens of ms instead of seconds).
        """
        if shadow_seed is None:
            return self
        src = self.channel
        # The entry keeps the channel it was built from and a hit must be that very object: an
        # id alone could be a freed map's, reused by another channel (another map's copy).
        key = (id(src), int(shadow_seed))
        entry = _SHADOW_CACHE.get(key)
        if entry is not None and entry[0] is src:
            _SHADOW_CACHE.move_to_end(key)
            return replace(self, channel=entry[1])
        from sitl.world.shadowing import exponential_field

        ch = copy.copy(src)
        rng = np.random.default_rng(np.random.SeedSequence([int(shadow_seed), 4]))
        ch.shadow = exponential_field(src.terrain.extent_m, src.radio.decorrelation_m, rng)
        _SHADOW_CACHE[key] = (src, ch)
        _SHADOW_CACHE.move_to_end(key)
        while len(_SHADOW_CACHE) > _SHADOW_CACHE_SIZE:
            _SHADOW_CACHE.popitem(last=False)
        return replace(self, channel=ch)

    # -- slot physics, vectorised over drones sharing this task ---------------------------------

    def clip_to_fence(self, pos_en_m: np.ndarray) -> np.ndarray:
        c = np.asarray(self.fence_center_en_m)
        rel = pos_en_m - c
        r = np.hypot(rel[..., 0], rel[..., 1])
        scale = np.where(r > self.fence_radius_m, self.fence_radius_m / np.maximum(r, 1e-9), 1.0)
        return c + rel * scale[..., None]

    def move(self, pos_en_m: np.ndarray, vel_en_m_s: np.ndarray) -> np.ndarray:
        """Ideal slot move: the velocity (capped at the search speed) for one slot."""
        v = np.asarray(vel_en_m_s, dtype=float)
        speed = np.hypot(v[..., 0], v[..., 1])
        cap = np.where(speed > self.speed_m_s, self.speed_m_s / np.maximum(speed, 1e-9), 1.0)
        return self.clip_to_fence(pos_en_m + v * cap[..., None] * self.slot_s)

    def observe(self, pos_en_m: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """One beacon per drone at ``pos_en_m`` (N, 2): the reports as the companion sees them."""
        from sitl.world import lora

        pos_en_m = np.atleast_2d(np.asarray(pos_en_m, dtype=float))
        n = pos_en_m.shape[0]
        enu = np.concatenate([pos_en_m, np.full((n, 1), self.altitude_m)], axis=1)
        pkt = self.channel.sample(enu, rng, extra_loss_probability=self.loss_probability)
        received = np.asarray(pkt.received, dtype=bool)
        rssi = np.where(received, pkt.rssi_dbm, np.nan)
        snr = np.where(received, pkt.snr_db, np.nan)
        with np.errstate(invalid="ignore"):
            prx = np.where(received, lora.prx_from_report(rssi, snr), np.nan)
        return {"received": received, "rssi_dbm": rssi, "snr_db": snr, "prx_dbm": prx}

    def distance_m(self, pos_en_m: np.ndarray) -> np.ndarray:
        p = np.asarray(pos_en_m, dtype=float)
        return np.hypot(p[..., 0] - self.person_en_m[0], p[..., 1] - self.person_en_m[1])


def _cache_get(cache: OrderedDict, key: tuple, build, size: int):
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = build()
    cache[key] = value
    while len(cache) > size:
        cache.popitem(last=False)
    return value


def clear_caches() -> None:
    _CHANNEL_CACHE.clear()
    _SHADOW_CACHE.clear()


def _resolve_scenario(scenario: Any):
    from sitl.world import Scenario, load_scenario

    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str):
        return load_scenario(scenario)
    raise TaskError(f"task option 'scenario': expected a scenario name, path or Scenario, got {scenario!r}")


def _pair(value: Any, key: str) -> tuple[float, float]:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.shape[0] != 2 or not np.all(np.isfinite(arr)):
        raise TaskError(f"task option {key!r}: expected (east_m, north_m), two finite numbers, got {value!r}")
    return float(arr[0]), float(arr[1])


#: overrides that are a ``[flight]`` key of a scenario file, checked with the loader's own rule
_FLIGHT_OPTIONS = ("altitude_m", "speed_m_s", "slot_s", "found_radius_m", "max_slots")


def _real(value: Any, key: str) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TaskError(f"task option {key!r} must be a number, got {value!r}")
    return float(value)


def _whole(value: Any, key: str) -> int:
    if isinstance(value, bool | np.bool_):
        raise TaskError(f"task option {key!r} must be a whole number, got {value!r}")
    try:
        return operator.index(value)
    except TypeError:
        pass
    if isinstance(value, numbers.Real) and math.isfinite(value) and float(value).is_integer():
        return int(value)
    raise TaskError(f"task option {key!r} must be a whole number, got {value!r}")


def _loader_check(key: str, value: Any, data: dict) -> None:
    """Run ``data`` (a scenario-file table holding the option) through the scenario loader, so an
    override obeys the very range and rule a scenario file's key does."""
    from sitl.world.scenario import ScenarioError, parse_scenario

    try:
        parse_scenario(data, source=f"task option {key!r} = {value!r}")
    except ScenarioError as exc:
        raise TaskError(str(exc)) from None


def _seed(sc: Any, value: Any, key: str) -> int:
    """A seed in the range a scenario file's ``seed`` allows (``Scenario.with_seed``)."""
    from sitl.world.scenario import ScenarioError

    if isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_) and \
            not isinstance(value, numbers.Integral):
        value = _whole(value, key)
    try:
        return sc.with_seed(value).seed
    except ScenarioError as exc:
        raise TaskError(f"task option {key!r}: {exc}") from None


def _radio(base: Any, radio: Any) -> Any:
    """The radio of a ``radio`` override: the loader's rules (known ``RadioParams`` fields, their
    ranges, the firmware's fixed LoRa settings)."""
    from sitl.world import lora
    from sitl.world.channel import RadioParams, radio_range_error

    if isinstance(radio, dict):
        unknown = set(radio) - RadioParams.field_names()
        if unknown:
            raise TaskError(f"task option 'radio': unknown RadioParams field(s) {sorted(unknown)}; known: "
                            f"{sorted(RadioParams.field_names())}")
        kw = {}
        for f, v in radio.items():
            x = _real(v, f"radio.{f}")
            why = radio_range_error(f, x)
            if why:
                raise TaskError(f"task option 'radio.{f}' = {v!r} {why}")
            kw[f] = type(getattr(base, f))(x) if float(x).is_integer() else x
        try:
            radio = replace(base, **kw)
        except ValueError as exc:
            raise TaskError(f"task option 'radio': {exc}") from None
    elif not isinstance(radio, RadioParams):
        raise TaskError(f"task option 'radio': expected a RadioParams or a dict of its fields, got {radio!r}")
    for f, fixed in lora.FIRMWARE_RADIO.items():
        if getattr(radio, f) != fixed:
            raise TaskError(f"task option 'radio.{f}' = {getattr(radio, f)!r}: the gateways' firmware implements "
                            f"{f} = {fixed} only (as the scenario loader requires)")
    return radio


def make_task(scenario: Any = "plain", **options: Any) -> Task:
    """Build a task from a scenario and overrides.

    Options (all optional): ``seed`` (scenario seed: terrain and shadowing map),
    ``person_en_m``, ``start_en_m``, ``radio`` (a RadioParams, or a dict of field overrides),
    ``loss_probability``, ``altitude_m``, ``speed_m_s``, ``slot_s``, ``found_radius_m``,
    ``max_slots``, ``fence_radius_m``, ``shadow_seed`` (a fresh shadowing field on the same
    map, see :meth:`Task.with_shadow_seed`).

    Every override is checked as the scenario loader (``sitl.world.scenario``) checks the key
    of a scenario file: ``altitude_m`` in [10, 2000], ``speed_m_s`` in [0.5, 40], ``slot_s`` in
    [0.2, 60] (and long enough for the beacon and the REPORT), ``found_radius_m`` in [1, 5000],
    ``max_slots`` a whole number in [1, 100000], ``loss_probability`` in [0, 1], ``seed`` and
    ``shadow_seed`` whole numbers in [0, 2**63 - 1], ``radio`` only ``RadioParams`` fields in
    their ranges with the firmware's LoRa settings, ``person_en_m`` inside the scenario's search
    area (``area_radius_m`` around home); ``fence_radius_m`` must be in (0, area_radius_m] (the
    terrain covers the area only). ``start_en_m`` must be finite (it is not held to the fence:
    the training sampler places starts beyond it). A bad value raises :class:`TaskError` (a
    ``ValueError``) naming the option and the value.
    """
    known = {"shadow_seed", "seed", "person_en_m", "start_en_m", "radio", "loss_probability", "altitude_m", "speed_m_s",
             "slot_s", "found_radius_m", "max_slots", "fence_radius_m"}
    unknown = set(options) - known
    if unknown:
        raise TaskError(f"unknown task option(s) {sorted(unknown)}; known: {sorted(known)}")
    sc = _resolve_scenario(scenario)
    changes: dict[str, Any] = {}
    if options.get("seed") is not None:
        changes["seed"] = _seed(sc, options["seed"], "seed")
    shadow_seed = options.get("shadow_seed")
    if shadow_seed is not None:
        shadow_seed = _seed(sc, shadow_seed, "shadow_seed")
    if options.get("person_en_m") is not None:
        person = _pair(options["person_en_m"], "person_en_m")
        if math.hypot(*person) > sc.area_radius_m:
            raise TaskError(f"task option 'person_en_m' = {options['person_en_m']!r} places the person "
                            f"{math.hypot(*person):.0f} m from home, outside the scenario's search area "
                            f"(area_radius_m = {sc.area_radius_m:.0f})")
        changes["person_en_m"] = person
    if options.get("start_en_m") is not None:
        changes["start_en_m"] = _pair(options["start_en_m"], "start_en_m")
    if options.get("radio") is not None:
        changes["radio"] = _radio(sc.radio, options["radio"])
    for key in _FLIGHT_OPTIONS:
        if options.get(key) is not None:
            v = options[key]
            x = _whole(v, key) if key == "max_slots" else _real(v, key)
            _loader_check(key, v, {"flight": {key: x}})
            changes[key] = x
    if options.get("loss_probability") is not None:
        v = options["loss_probability"]
        x = _real(v, "loss_probability")
        if not 0.0 <= x <= 1.0:  # the loader's [loss] probability range
            raise TaskError(f"task option 'loss_probability' must be in [0, 1], got {v!r}")
        changes["loss_probability"] = x
    fence_radius_m = options.get("fence_radius_m")
    if fence_radius_m is not None:
        r = _real(fence_radius_m, "fence_radius_m")
        if not (math.isfinite(r) and 0.0 < r <= sc.area_radius_m):
            raise TaskError(f"task option 'fence_radius_m' = {fence_radius_m!r} must be in (0, {sc.area_radius_m:g}] "
                            f"(the scenario's area_radius_m: the terrain covers the search area only)")
        fence_radius_m = r
    if changes:
        sc = replace(sc, **changes)
    task = task_from_scenario(sc, fence_radius_m=fence_radius_m)
    return task.with_shadow_seed(shadow_seed)


def task_from_scenario(sc: Any, fence_radius_m: float | None = None) -> Task:
    """The task of a scenario as it stands. The random beacon loss is applied per packet by
    the task (``extra_loss_probability``), so the channel is built, and cached, without it."""
    from sitl.world import lora

    person = _pair(sc.person_en_m, "person_en_m")
    start = _pair(sc.start_en_m, "start_en_m")
    map_sc = replace(sc, loss_probability=0.0, start_en_m=(0.0, 0.0), description="", source="",
                     max_slots=600, found_radius_m=50.0, speed_m_s=20.0, slot_s=2.0)
    channel = _cache_get(_CHANNEL_CACHE, (map_sc,), map_sc.build_channel, _CHANNEL_CACHE_SIZE)
    floor_dbm = float(lora.sensitivity_dbm(sc.radio.sf, sc.radio.bw_hz, sc.radio.noise_figure_db))
    peak = float(channel.mean_power_dbm(np.array([[person[0], person[1], sc.altitude_m]]))[0])
    if fence_radius_m is None:
        fence_radius_m = float(sc.area_radius_m)
    return Task(
        scenario=sc,
        channel=channel,
        person_en_m=person,
        start_en_m=start,
        altitude_m=float(sc.altitude_m),
        speed_m_s=float(sc.speed_m_s),
        slot_s=float(sc.slot_s),
        found_radius_m=float(sc.found_radius_m),
        max_slots=int(sc.max_slots),
        loss_probability=float(sc.loss_probability),
        fence_center_en_m=(0.0, 0.0),
        fence_radius_m=float(fence_radius_m),
        floor_dbm=floor_dbm,
        peak_dbm=peak if math.isfinite(peak) else floor_dbm + 60.0,
    )


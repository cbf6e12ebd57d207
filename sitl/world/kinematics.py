"""Point-mass multicopter kinematics and battery, vectorised over many vehicles.

This module owns the flight physics the SITL vehicle and the training environment share:
a velocity-setpoint tracking loop like PX4's multicopter position controller (first-order
response with a time constant, limited by MPC_ACC_HOR-like acceleration and
MPC_XY_VEL_MAX-like speed), altitude hold with climb/descent limits, an optional constant
wind with gusts, and a battery that drains with the aerodynamic power drawn.

Frame: local east/north/up in metres around home (see docs/ARCHITECTURE.md). Every array
carries a leading vehicle axis of length N. The module is pure: no clocks, no I/O,
randomness only through a passed ``numpy.random.Generator``.

Wind model: the velocity controller's integral action trims out the *constant* wind, so a
steady wind costs energy (power follows airspeed) but does not push the vehicle off its
setpoint; *gusts* (an Ornstein-Uhlenbeck process per vehicle, carried in the state) act as a
disturbance acceleration the loop has to reject, so they do move the vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

GRAVITY_M_S2 = 9.80665
STEP_S = 0.05
"""the SITL vehicle's physics step, seconds (its server, the offline multicopter rollout and
bayes's stop model step by it)"""


@dataclass(frozen=True)
class MulticopterParams:
    """Physical and controller parameters of one multicopter type (shared by all vehicles)."""

    max_speed_xy_m_s: float = 20.0
    """Horizontal speed limit (PX4 MPC_XY_VEL_MAX); the paper flies at 20 m/s."""
    accel_xy_m_s2: float = 5.0
    """Horizontal acceleration limit (PX4 MPC_ACC_HOR)."""
    tau_xy_s: float = 0.5
    """Time constant of the horizontal velocity loop (first-order response)."""
    max_climb_m_s: float = 5.0
    """Vertical speed limit upwards (PX4 MPC_Z_VEL_MAX_UP)."""
    max_descent_m_s: float = 3.0
    """Vertical speed limit downwards (PX4 MPC_Z_VEL_MAX_DN)."""
    accel_z_m_s2: float = 4.0
    """Vertical acceleration limit."""
    tau_z_s: float = 0.4
    """Time constant of the vertical velocity loop."""
    alt_gain_1_s: float = 1.0
    """Proportional gain from altitude error to vertical speed setpoint in altitude hold."""
    hover_power_w: float = 400.0
    """Electrical power drawn while hovering in still air."""
    cruise_power_w: float = 500.0
    """Electrical power drawn in level flight at cruise_speed_m_s airspeed."""
    cruise_speed_m_s: float = 20.0
    """Airspeed at which cruise_power_w applies."""
    climb_efficiency: float = 0.5
    """Fraction of extra electrical power that becomes potential energy when climbing."""
    mass_kg: float = 2.0
    """Take-off mass, for the climb power term."""
    endurance_s: float = 1200.0
    """Battery endurance at cruise (20 minutes by default); sets the battery capacity."""
    gust_sigma_m_s: float = 0.0
    """Standard deviation of each horizontal gust component (0 disables gusts)."""
    gust_tau_s: float = 5.0
    """Correlation time of the gust process."""
    gust_drag_1_s: float = 0.3
    """How strongly a gust pushes the airframe: disturbance acceleration = this x gust speed."""

    @property
    def battery_capacity_j(self) -> float:
        """Usable battery energy: cruise power for the whole endurance."""
        return self.cruise_power_w * self.endurance_s

    def __post_init__(self) -> None:
        for name in ("max_speed_xy_m_s", "accel_xy_m_s2", "tau_xy_s", "max_climb_m_s",
                     "max_descent_m_s", "accel_z_m_s2", "tau_z_s", "endurance_s", "gust_tau_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MulticopterParams.{name} must be > 0, got {getattr(self, name)!r}")
        if self.gust_sigma_m_s < 0:
            raise ValueError(f"MulticopterParams.gust_sigma_m_s must be >= 0, got {self.gust_sigma_m_s!r}")


@dataclass(frozen=True)
class MulticopterState:
    """State of N vehicles; every field has the vehicle axis first."""

    pos_enu_m: np.ndarray
    """(N, 3) position east/north/up relative to home, metres."""
    vel_enu_m_s: np.ndarray
    """(N, 3) ground velocity east/north/up."""
    battery_j: np.ndarray
    """(N,) remaining battery energy."""
    battery_capacity_j: np.ndarray
    """(N,) full battery energy."""
    gust_enu_m_s: np.ndarray = field(default=None)  # type: ignore[assignment]
    """(N, 2) current horizontal gust (deviation from the constant wind)."""

    def __post_init__(self) -> None:
        if self.gust_enu_m_s is None:
            object.__setattr__(self, "gust_enu_m_s", np.zeros((self.pos_enu_m.shape[0], 2)))

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return int(self.pos_enu_m.shape[0])

    @property
    def battery_fraction(self) -> np.ndarray:
        """(N,) remaining battery as a fraction of capacity, 0..1."""
        return self.battery_j / self.battery_capacity_j

    @property
    def alt_m(self) -> np.ndarray:
        """(N,) altitude above home."""
        return self.pos_enu_m[:, 2]

    @classmethod
    def at(cls, pos_enu_m, params: MulticopterParams | None = None, alt_m: float | None = None
           ) -> MulticopterState:
        """At rest at the given position(s), battery full.

        ``pos_enu_m`` may be (2,), (3,), (N, 2) or (N, 3); with two columns the altitude is
        ``alt_m`` (default 0, on the ground).
        """
        params = params or MulticopterParams()
        pos = np.atleast_2d(np.asarray(pos_enu_m, dtype=float))
        if pos.shape[1] == 2:
            pos = np.column_stack([pos, np.full(pos.shape[0], 0.0 if alt_m is None else float(alt_m))])
        elif pos.shape[1] != 3:
            raise ValueError(f"MulticopterState.at: pos_enu_m must have 2 or 3 columns, got shape {pos.shape}")
        elif alt_m is not None:
            pos = pos.copy()
            pos[:, 2] = float(alt_m)
        n = pos.shape[0]
        cap = np.full(n, params.battery_capacity_j)
        return cls(pos_enu_m=pos, vel_enu_m_s=np.zeros((n, 3)), battery_j=cap.copy(),
                   battery_capacity_j=cap, gust_enu_m_s=np.zeros((n, 2)))

    def select(self, index) -> MulticopterState:
        """The sub-state of the vehicles picked by ``index`` (slice, mask or integer array)."""
        idx = np.atleast_1d(np.arange(self.n)[index])
        return MulticopterState(self.pos_enu_m[idx], self.vel_enu_m_s[idx], self.battery_j[idx],
                                self.battery_capacity_j[idx], self.gust_enu_m_s[idx])


def _limit_norm(vec: np.ndarray, limit) -> np.ndarray:
    """Scale rows of ``vec`` down so their Euclidean norm is at most ``limit``."""
    norm = np.linalg.norm(vec, axis=-1, keepdims=True)
    limit = np.asarray(limit, dtype=float).reshape(-1, 1) if np.ndim(limit) else limit
    scale = np.minimum(1.0, np.divide(limit, norm, out=np.ones_like(norm), where=norm > 1e-12))
    return vec * scale


def power_w(vel_enu_m_s: np.ndarray, wind_enu_m_s: np.ndarray, p: MulticopterParams) -> np.ndarray:
    """(N,) electrical power for the given ground velocity in the given wind.

    Level-flight power rises quadratically with airspeed from hover power to cruise power
    at cruise speed; climbing adds the potential-energy rate divided by the efficiency.
    """
    air_xy = vel_enu_m_s[:, :2] - wind_enu_m_s
    air_speed = np.linalg.norm(air_xy, axis=-1)
    level = p.hover_power_w + (p.cruise_power_w - p.hover_power_w) * (air_speed / p.cruise_speed_m_s) ** 2
    climb = np.maximum(vel_enu_m_s[:, 2], 0.0) * p.mass_kg * GRAVITY_M_S2 / p.climb_efficiency
    return level + climb


def _broadcast_rows(value, n: int, cols: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1:
        arr = np.broadcast_to(arr, (n, arr.shape[0]))
    if arr.shape[0] != n or arr.shape[1] not in (cols if isinstance(cols, tuple) else (cols,)):
        raise ValueError(f"kinematics.step: {name} must be ({n}, {cols}) or broadcastable, got {arr.shape}")
    return arr


def step(s: MulticopterState, vel_sp_enu_m_s, dt_s: float, p: MulticopterParams,
         wind_enu_m_s=None, rng: np.random.Generator | None = None, alt_sp_m=None,
         powered=None) -> MulticopterState:
    """Advance N vehicles by ``dt_s`` seconds; pure, returns a new state.

    vel_sp_enu_m_s: (N, 2) horizontal velocity setpoints (altitude held at ``alt_sp_m`` or,
        without it, vertical speed setpoint 0) or (N, 3) with a vertical speed setpoint,
        which a finite ``alt_sp_m`` overrides. A (2,)/(3,) vector applies to all vehicles.
    alt_sp_m: optional (N,) or scalar altitude setpoint above home; NaN entries mean "use the
        vertical speed setpoint".
    wind_enu_m_s: optional (2,) or (N, 2) constant horizontal wind.
    rng: drives the gust process; without it the gust state is carried unchanged.
    powered: optional (N,) bool; unpowered vehicles (disarmed) neither move nor drain.
    """
    if not dt_s > 0:
        raise ValueError(f"kinematics.step: dt_s must be > 0, got {dt_s!r}")
    n = s.n
    sp = _broadcast_rows(vel_sp_enu_m_s, n, (2, 3), "vel_sp_enu_m_s")
    wind = np.zeros((n, 2)) if wind_enu_m_s is None else _broadcast_rows(wind_enu_m_s, n, 2, "wind_enu_m_s")
    pos, vel = s.pos_enu_m, s.vel_enu_m_s

    # Horizontal loop: speed-limited setpoint, first-order response, acceleration-limited.
    sp_xy = _limit_norm(sp[:, :2], p.max_speed_xy_m_s)
    acc_xy = _limit_norm((sp_xy - vel[:, :2]) / p.tau_xy_s, p.accel_xy_m_s2)

    gust = s.gust_enu_m_s
    if rng is not None and p.gust_sigma_m_s > 0:
        decay = np.exp(-dt_s / p.gust_tau_s)
        gust = gust * decay + p.gust_sigma_m_s * np.sqrt(1.0 - decay**2) * rng.standard_normal((n, 2))
    acc_xy = acc_xy + p.gust_drag_1_s * gust

    # Vertical loop: altitude hold (P on altitude) or a vertical speed setpoint, both limited.
    vz_sp = sp[:, 2] if sp.shape[1] == 3 else np.zeros(n)
    if alt_sp_m is not None:
        alt_sp = np.broadcast_to(np.asarray(alt_sp_m, dtype=float), (n,))
        hold = np.isfinite(alt_sp)
        vz_sp = np.where(hold, p.alt_gain_1_s * (np.where(hold, alt_sp, 0.0) - pos[:, 2]), vz_sp)
    vz_sp = np.clip(vz_sp, -p.max_descent_m_s, p.max_climb_m_s)
    acc_z = np.clip((vz_sp - vel[:, 2]) / p.tau_z_s, -p.accel_z_m_s2, p.accel_z_m_s2)

    new_vel = vel + np.column_stack([acc_xy, acc_z]) * dt_s
    new_pos = pos + 0.5 * (vel + new_vel) * dt_s

    # The ground (home level) stops the descent; a vehicle on the ground cannot slide.
    on_ground = new_pos[:, 2] <= 0.0
    new_pos[on_ground, 2] = 0.0
    new_vel[on_ground, 2] = np.maximum(new_vel[on_ground, 2], 0.0)
    grounded = on_ground & (vz_sp <= 0.0)
    new_vel[grounded] = 0.0
    new_pos[grounded, :2] = pos[grounded, :2]

    drain = power_w(0.5 * (vel + new_vel), wind + gust, p) * dt_s
    if powered is not None:
        off = ~np.broadcast_to(np.asarray(powered, dtype=bool), (n,))
        new_pos[off], new_vel[off] = pos[off], 0.0
        drain = np.where(off, 0.0, drain)
    battery = np.maximum(s.battery_j - drain, 0.0)
    return replace(s, pos_enu_m=new_pos, vel_enu_m_s=new_vel, battery_j=battery, gust_enu_m_s=gust)

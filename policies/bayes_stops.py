"""Where a multicopter stops: the vehicle model ``bayes`` plans its looks with.

A look is judged where the vehicle hovers at the end of the look slot, and from 20 m/s a
multicopter limited to 5 m/s^2 needs 40 m and two slots to stop. With the vehicle's response
known (``SearchContext.vehicle``: ``accel_m_s2``, ``tau_s``) the policy follows its own
commands through the same velocity loop as the SITL vehicle (``sitl.world.kinematics``: a
first-order response limited in acceleration) to know its velocity at each report, and asks
where a hover from there ends. Without those facts the model is the ideal move: the velocity
is the last command and a hover ends where it starts. Stated as the ideal move (``accel_m_s2``
= inf, the evaluation's slot move), a look needs no braking slot before it either.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.world.kinematics import STEP_S

SPEED_TIE_M_S = 1e-6
"""a vehicle this close to the braking speed is at it (not faster): one that flies on at a
speed it was commanded before comes out at it to within rounding, and which side of it the
rounding fell on decided whether a look needed a braking slot"""


def _faster(vel, speed_m_s: float) -> bool:
    """Whether ``vel`` (east, north) is faster than ``speed_m_s`` by more than ``SPEED_TIE_M_S``."""
    return math.hypot(vel[0], vel[1]) > speed_m_s + SPEED_TIE_M_S


class VehicleModel:
    DT_S = STEP_S

    def __init__(self, vehicle: dict | None, slot_s: float):
        v = vehicle or {}
        a = v.get("accel_m_s2")
        self.accel = float(a) if a is not None and math.isfinite(float(a)) and float(a) > 0 else None
        self.instant = a is not None and float(a) == math.inf
        """the context states the ideal move (``accel_m_s2`` = inf: the environment's slot move,
        the velocity changed at once), so a hover from cruise stops where it starts and a look
        needs no braking slot first; an empty context (a vehicle whose response is unknown) is
        planned as the ideal move but still brakes before a look"""
        self.tau = max(float(v.get("tau_s", 0.0) or 0.0), 0.0)
        self.slot_s = float(slot_s)
        self.vel = np.zeros(2)
        """the vehicle's velocity at the last report (the search starts from a hover)"""

    @property
    def ideal(self) -> bool:
        return self.accel is None

    def _steps(self, t_s: float) -> tuple[int, float, float]:
        """(steps, step length s, the loop's gain 1/s) of ``t_s`` of flight at the SITL's step."""
        n = max(1, int(round(t_s / self.DT_S)))
        dt = t_s / n
        return n, dt, 1.0 / max(self.tau, dt)

    def fly(self, v0: np.ndarray, cmd: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(displacement, velocity at the end) after commanding ``cmd`` for ``t_s`` from ``v0``:
        the SITL vehicle's steps (``sitl.world.kinematics.step``) summed in closed form. The error to the
        command, e = cmd - v, keeps its direction: while |e| k exceeds the acceleration limit a
        step takes a dt off |e| (the saturated steps), after that each step scales e by 1 - k dt,
        so the trapezoid sums of both phases are an arithmetic and a geometric series (a
        near-field decision asks for a few dozen slots of flight: 4 x less time per call than
        the steps, a refined grid's ``act`` 2.25 -> 2.11 ms)."""
        ce, cn = float(cmd[0]), float(cmd[1])
        if self.ideal:
            return np.array([ce * t_s, cn * t_s]), np.array([ce, cn])
        n, dt, k = self._steps(t_s)
        a = self.accel
        ee, en = ce - float(v0[0]), cn - float(v0[1])
        e0 = math.hypot(ee, en)
        step = a * dt  # |e| lost per saturated step
        m = 0
        if e0 * k > a:
            m = min(n, max(1, math.ceil((e0 - a / k) / step)))
            while m > 1 and (e0 - (m - 1) * step) * k <= a:  # the float boundary, as the steps see it
                m -= 1
            while m < n and (e0 - m * step) * k > a:
                m += 1
        # saturated steps: |e_i| = e0 - i step, so sum_i (|e_i| + |e_i+1|) / 2 = m e0 - step m^2 / 2
        if m:
            ue, un = ee / e0, en / e0
            mag = m * e0 - 0.5 * step * m * m
            de, dn = dt * (m * ce - ue * mag), dt * (m * cn - un * mag)
            left = e0 - m * step
            ee, en = ue * left, un * left
        else:
            de = dn = 0.0
        rest = n - m
        if rest:  # linear steps: e_j = e_m r^j, sum_j (e_j + e_j+1) / 2 = e_m (1 + r) / 2 sum_j r^j
            r = 1.0 - k * dt
            rl = r ** rest
            geo = rest if r == 1.0 else (1.0 - rl) / (1.0 - r)
            half = 0.5 * (1.0 + r) * geo
            de += dt * (rest * ce - ee * half)
            dn += dt * (rest * cn - en * half)
            ee, en = ee * rl, en * rl
        return np.array([de, dn]), np.array([ce - ee, cn - en])

    def advance(self, cmd: np.ndarray, slots: int = 1) -> None:
        """The last command flown for ``slots`` slots: the velocity at the next report (with
        the ideal move, the command itself)."""
        if self.ideal:
            self.vel = np.array(cmd, dtype=float)
            return
        for _ in range(max(slots, 0)):
            self.vel = self.fly(self.vel, cmd, self.slot_s)[1]

    def stopping_speed(self, here: np.ndarray, tgt: np.ndarray, u: np.ndarray, cruise_m_s: float,
                       brake_speed_m_s: float) -> float:
        """The speed along the unit ``u`` toward ``tgt`` for this slot such that the look after
        it (a braking slot first where still faster than ``brake_speed_m_s``) stops the vehicle
        nearest the target, of nine from the cruise speed down; the cruise speed while even
        that would stop short of it."""
        slot, step = self.slot_s, cruise_m_s * self.slot_s
        best, best_cost = cruise_m_s, math.inf
        for s in np.linspace(cruise_m_s, 0.0, 9):
            d1, v1 = self.fly(self.vel, u * s, slot)
            fast = _faster(v1, brake_speed_m_s)
            end = here + d1 + self.fly(v1, np.zeros(2), (2 if fast else 1) * slot)[0]
            if s == cruise_m_s and float((end - here) @ u) < float((tgt - here) @ u):
                return s  # too far yet to stop there
            cost = math.dist(end, tgt) / step + (1.0 if fast else 0.0)
            if cost < best_cost - 1e-9:
                best, best_cost = float(s), cost
        return best

    def faster_than(self, speed_m_s: float) -> bool:
        """Whether the vehicle at the last report is faster than ``speed_m_s`` (by more than
        ``SPEED_TIE_M_S``)."""
        return _faster(self.vel, speed_m_s)

    def hover_end(self, brake_speed_m_s: float) -> np.ndarray:
        """Displacement from the last report to where a look ends: a hover slot, or two when the
        vehicle is faster than ``brake_speed_m_s`` (a braking slot first)."""
        slots = 2 if self.faster_than(brake_speed_m_s) else 1
        return self.fly(self.vel, np.zeros(2), slots * self.slot_s)[0]

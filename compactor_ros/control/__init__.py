"""compactor_ros.control: the seat controllers (Fuzzy-PID of the paper, skyhook reference) and actuators.

``make_controller(cfg)`` is what the simulation loop and the ROS controller node call::

    ctrl = make_controller(cfg)        # None for cfg.run.seat 'passive' / 'nss'
    ctrl.reset()
    u_c = ctrl.update(t, e, ec, seat_vel)

**What u_c means.** The plant's seat equation is m_s z''_s = ... - c_s ec - u_c (eq. 18 sign, model.md §8) and
the plant always keeps its passive damper c_s ec. Hence

* ``controller.actuator = ideal``: u_c is the law's force (fuzzy-pid: eq. 22; skyhook: c_sky z'_s), any sign.
* ``controller.actuator = semi-active``: one controllable damper replaces c_s plus the actuator. The law gives
  the desired damper force F* (fuzzy-pid: c_s ec + u_pid; skyhook: c_sky z'_s), the damper realises F_D
  (dissipative, force-limited, control/actuator.py), and the controller **returns
  u_c = F_D - c_s ec**, so that the plant's c_s ec + u_c is exactly the damper force F_D.
  Anti-windup: while F_D != F* the Fuzzy-PID integral is frozen.
"""

from __future__ import annotations

import math
from typing import Any

from compactor_ros.control.actuator import IdealActuator, SemiActiveDamper, semi_active_force
from compactor_ros.control.fuzzy import TABLE3, FiredRule, FuzzyGainScheduler
from compactor_ros.control.fuzzy_pid import FuzzyPID
from compactor_ros.control.pid import PID
from compactor_ros.control.skyhook import Skyhook
from compactor_ros.errors import ConfigError, ModelError

__all__ = [
    "PID",
    "TABLE3",
    "FiredRule",
    "FuzzyGainScheduler",
    "FuzzyPID",
    "IdealActuator",
    "SeatController",
    "SemiActiveDamper",
    "Skyhook",
    "make_controller",
    "semi_active_force",
]

_CONTROLLED_SEATS = ("sac", "sac+nss")


class SeatController:
    """Control law + actuator + run statistics, driven once per exchange by :meth:`update`.

    Parameters
    ----------
    cfg
        Configuration; reads ``controller.*``, ``seat.c_s`` and ``run.dt_exchange``.
    """

    def __init__(self, cfg: Any) -> None:
        c = cfg.controller
        self.law_name = str(c.law)
        self.actuator_name = str(c.actuator)
        self.c_s = float(cfg.seat.c_s)
        self.dt0 = float(cfg.run.dt_exchange)
        if self.law_name == "fuzzy-pid":
            self.law: FuzzyPID | Skyhook = FuzzyPID(cfg)
            self._fuzzy = True
        elif self.law_name == "skyhook":
            self.law = Skyhook(cfg)
            self._fuzzy = False
        else:
            raise ConfigError(f"controller.law: unknown law {self.law_name!r}")
        if self.actuator_name == "ideal":
            self.actuator: IdealActuator | SemiActiveDamper = IdealActuator(float(c.lag_s))
            self._semi = False
        elif self.actuator_name == "semi-active":
            self.actuator = SemiActiveDamper(float(c.c_min_factor) * self.c_s, float(c.f_max), float(c.lag_s))
            self._semi = True
        else:
            raise ConfigError(f"controller.actuator: unknown actuator {self.actuator_name!r}")
        self.reset()

    def reset(self) -> None:
        """Back to t = 0: integral, lag state and statistics cleared."""
        self.law.reset()
        self.actuator.reset()
        self._t_prev: float | None = None
        self._e = 0.0
        self._ec = 0.0
        self.last_u = 0.0
        self.last_damper_force = 0.0
        self._n = 0
        self._n_clipped = 0
        self._inj = 0.0
        self._cmd_energy = 0.0
        self._n_active = 0
        self._active_energy = 0.0
        self._diss = 0.0
        self._max_u = 0.0
        self._max_fd = 0.0
        self._sum_K = [0.0, 0.0, 0.0]

    def update(self, t: float, e: float, ec: float, seat_vel: float) -> float:
        """Command u_c for the measurement at time ``t``, to be held over the next exchange.

        Parameters
        ----------
        t
            Sim time of the measurement [s]; dt = t - t_prev (first call: ``run.dt_exchange``). A repeated
            ``t`` returns the previous command unchanged; a decreasing ``t`` raises ModelError.
        e
            Suspension deflection from static equilibrium, z_s - z_cs - u_eq [m].
        ec
            Its rate [m/s].
        seat_vel
            Absolute seat velocity z'_s [m/s] (skyhook only).

        Returns
        -------
        float
            u_c [N], entering the seat equation as ``- u_c`` (eq. 18).
        """
        if self._t_prev is None:
            dt = self.dt0
        else:
            dt = t - self._t_prev
            if not dt > 0.0:
                if dt == 0.0:
                    return self.last_u
                raise ModelError(f"controller: time went backwards (t = {t!r} s after {self._t_prev!r} s)")
        self._t_prev = t
        self._e = e
        self._ec = ec
        if self._fuzzy:
            u_law = self.law.step(e, ec, dt)  # type: ignore[union-attr]
            K = self.law.last_K  # type: ignore[union-attr]
            s = self._sum_K
            s[0] += K[0]
            s[1] += K[1]
            s[2] += K[2]
            f_star = self.c_s * ec + u_law
        else:
            if not math.isfinite(seat_vel):
                raise ModelError(f"skyhook input seat_vel is not finite: {seat_vel!r}")
            u_law = self.law.force(seat_vel)  # type: ignore[union-attr]
            f_star = u_law
        self._n += 1
        if self._semi:
            f_d = self.actuator.apply(f_star, ec, dt)  # type: ignore[call-arg]
            if self.actuator.last_clipped:  # type: ignore[union-attr]
                self._n_clipped += 1
                if self._fuzzy:
                    self.law.freeze_last()  # type: ignore[union-attr]
            u = f_d - self.c_s * ec  # the plant keeps c_s ec: c_s ec + u_c = F_D
            self.last_damper_force = f_d
            self._inj -= f_d * ec * dt
            self._diss += f_d * ec * dt
            a = abs(f_d)
            if a > self._max_fd:
                self._max_fd = a
        else:
            u = self.actuator.apply(u_law, dt)  # type: ignore[call-arg]
            self._inj -= u * ec * dt
        p = -u * ec  # power of the command into the seat [W]
        self._cmd_energy += p * dt
        if p > 0.0:
            self._n_active += 1
            self._active_energy += p * dt
        a = abs(u)
        if a > self._max_u:
            self._max_u = a
        self.last_u = u
        return u

    def stats(self) -> dict[str, Any]:
        """Run statistics (JSON-able).

        Keys: ``law``, ``actuator``, ``n_updates``, ``clipped_fraction`` (semi-active: share of updates with
        F_D != F*; ideal: 0), ``injected_energy_J`` (ideal: -int u_c ec dt, > 0 means the actuator needs
        active power; semi-active: -int F_D ec dt of the damper, <= 0 by construction),
        ``command_energy_J`` (-int u_c ec dt in both modes, for side-by-side reports),
        ``active_power_fraction`` and ``active_energy_J`` (share of updates with -u_c ec > 0 and the
        integral of that positive part: what a force actuator would have to supply from a power source),
        ``max_abs_force`` (max |u_c|) [N]; semi-active also ``dissipated_energy_J`` and
        ``max_abs_damper_force`` (max |F_D|) [N]; fuzzy-pid also ``mean_gains`` (mean K_p, K_i, K_d) and
        ``integral`` [m s].
        """
        n = self._n
        out: dict[str, Any] = {
            "law": self.law_name,
            "actuator": self.actuator_name,
            "n_updates": n,
            "clipped_fraction": (self._n_clipped / n) if n else 0.0,
            "injected_energy_J": float(self._inj),
            "command_energy_J": float(self._cmd_energy),
            "active_power_fraction": (self._n_active / n) if n else 0.0,
            "active_energy_J": float(self._active_energy),
            "max_abs_force": float(self._max_u),
        }
        if self._semi:
            out["dissipated_energy_J"] = float(self._diss)
            out["max_abs_damper_force"] = float(self._max_fd)
        if self._fuzzy:
            out["mean_gains"] = [float(s / n) if n else 0.0 for s in self._sum_K]
            out["integral"] = float(self.law.integral)  # type: ignore[union-attr]
        return out

    def last_rules(self) -> list[tuple[int, str, str, float]]:
        """(rule number, e set, ec set, firing strength) of the rules that fired at the last update."""
        if not self._fuzzy or self._t_prev is None:
            return []
        return [(r.index, r.e_set, r.ec_set, r.strength)
                for r in self.law.fired_rules(self._e, self._ec)]  # type: ignore[union-attr]


def make_controller(cfg: Any) -> SeatController | None:
    """The seat controller for ``cfg``: None for seats 'passive' and 'nss', else a :class:`SeatController`.

    Parameters
    ----------
    cfg
        Configuration (``run.seat``, ``controller.*``, ``seat.c_s``, ``run.dt_exchange``).
    """
    seat = cfg.run.seat
    if seat in ("passive", "nss"):
        return None
    if seat not in _CONTROLLED_SEATS:
        raise ConfigError(f"run.seat: unknown seat {seat!r}")
    return SeatController(cfg)

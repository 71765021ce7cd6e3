"""Discrete PID law of eq. 19 with a clamped, freezable integral (anti-windup).

u = k_p e + k_i I + k_d ec, with I the integral of e (eq. 19). The derivative term uses the measured rate
ec = de/dt directly (the seat suspension's relative velocity), so no numerical differentiation is involved.

Integral: trapezoidal rule between successive samples, I_k = I_k-1 + (e_k-1 + e_k) dt_k / 2, clamped to
|I| <= integral_limit. The first step after :meth:`PID.reset` has no previous sample and adds nothing:
eq. 19's integral starts at 0 at t = 0, the first measurement (docs/model.md (controlled seat)). Anti-windup
is conditional integration: the caller that finds the actuator clipped calls :meth:`PID.freeze_last`, which
undoes the last increment, so the integral stays frozen for as long as the output is clipped.
"""

from __future__ import annotations

import math

from compactor_ros.errors import ModelError

__all__ = ["PID"]


class PID:
    """PID with externally scheduled gains.

    Parameters
    ----------
    integral_limit
        Clamp on |integral of e| [m s] (anti-windup); ``math.inf`` disables it.
    """

    def __init__(self, integral_limit: float = math.inf) -> None:
        if not integral_limit > 0.0:
            raise ModelError(f"controller.integral_limit must be > 0 m s, got {integral_limit!r}")
        self.integral_limit = float(integral_limit)
        self.reset()

    def reset(self) -> None:
        """Integral to 0 and forget the previous sample."""
        self.integral = 0.0
        self._prev_integral = 0.0
        self._e_prev: float | None = None
        self.n_frozen = 0

    def step(self, e: float, ec: float, dt: float, kp: float, ki: float, kd: float) -> float:
        """Advance the integral by one sample and return u (eq. 19).

        Parameters
        ----------
        e
            Error (suspension deflection from equilibrium) [m].
        ec
            Its rate [m/s].
        dt
            Time since the previous sample [s] (ignored on the first step after reset).
        kp, ki, kd
            Gains [N/m], [N/(m s)], [N s/m].

        Returns
        -------
        float
            Command u [N].
        """
        self._prev_integral = self.integral
        if self._e_prev is not None:
            i = self.integral + 0.5 * (self._e_prev + e) * dt
            lim = self.integral_limit
            if i > lim:
                i = lim
            elif i < -lim:
                i = -lim
            self.integral = i
        self._e_prev = e
        return kp * e + ki * self.integral + kd * ec

    def freeze_last(self) -> None:
        """Undo the integral increment of the last :meth:`step` (conditional integration while clipped)."""
        self.integral = self._prev_integral
        self.n_frozen += 1

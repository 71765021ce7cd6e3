"""Suspension deflection e and its rate ė from the seat and cab-floor accelerometers (no deflection sensor).

ë = z̈_s − z̈_cs (architecture.md: e = (z_s − z_cs) − u_eq, so the static offset drops out), hence e is the
double integral of the relative acceleration a_rel = a_seat − a_floor. Plain double integration drifts
without bound (bias, noise, unknown initial velocity), so the integral is band-limited by a 3rd-order
Butterworth high-pass HP₃(s) with corner f_c (typ. 0.1–0.2 Hz, below the seat resonance ≈ 0.5–1.5 Hz):

    E(s)/A_rel(s)  = HP₃(s)/s² = s  / B₃(s),       B₃(s) = (s + ω_c)(s² + ω_c s + ω_c²),  ω_c = 2π f_c
    Ė(s)/A_rel(s)  = s·E/A_rel = s² / B₃(s)

Three high-pass orders make the estimate drift-free: a constant accelerometer bias gives zero e and ė in
steady state, and a velocity offset decays. In controllable canonical form x₁' = x₂, x₂' = x₃,
x₃' = −ω³x₁ − 2ω²x₂ − 2ωx₃ + a_rel the outputs are simply e = x₂ and ė = x₃.

Error against the true deflection (analytic, steady state): |HP₃(jω)| = 1/√(1 + (f_c/f)⁶) and a phase
lead φ = atan(f_c/f) + atan((f/f_c)/((f/f_c)² − 1)) ≈ 2 f_c/f for f ≫ f_c; at f = 10 f_c the amplitude
error is 5·10⁻⁴ and the lead 11.5°, at 20 f_c 5.7°. The DC part of e (a sagging seat, a controller's
integral offset) is unobservable from accelerations and is estimated as zero. After start, the unknown
initial velocity decays with the slowest pole, time constant 2/ω_c (≈ 2.1 s at 0.15 Hz); ``settle_s``
gives 5 time constants, during which the controller should stay passive.

Measured on a passive 1-DOF seat (config seat.mass, k_s, c_s; f_n = 1.31 Hz) over a random 0.5–20 Hz floor
plus 35 Hz, truth from scipy lsim, 60 s at 1 kHz (test_estimator.py): r.m.s. error of e after ``settle_s``
8.6 % (f_c = 0.05 Hz), 17.1 % (0.1), 25.7 % (0.15), 34.4 % (0.2); of ė 7.5 / 14.9 / 22.3 / 29.8 %. The error
is the phase lead, ≈ 2 f_c/f_n. On simulated runs (compactor_ros.sim, 3-D model, defaults, 120 s, warm-up 0
so the plant starts at rest like the estimator), r.m.s. error of e at f_c = 0.05 / 0.1 / 0.15 / 0.2 Hz:
passive 8.0 / 13.7 / 20.5 / 27.3 %, sac 7.2 / 12.9 / 19.4 / 25.9 %, sac+nss 7.5 / 15.0 / 22.6 / 30.2 %,
nss 17 / 32 / 45 / 55 % (its e holds slow, sub-Hz wander); of ė 6–7 / 13–14 / 19–21 / 25–28 % for all four.
The 1-D test in test_estimator.py checks that this error equals the one predicted from the true e's
spectrum and the analytic response (no drift). A lower corner is more accurate but settles slower and
lets bias steps and noise wander further (e std from white noise of density q grows as q/ω_c^1.5).

Discretisation: exact for a piecewise-linear input (first-order hold) with the true dt between stamps,
so any sample rate and jittered stamps are handled; Φ(dt) = e^{A dt} and the FOH input matrices are
summed from a power series (‖A dt‖ ≤ 0.2; beyond it scipy's expm).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from compactor_ros.errors import ConfigError

__all__ = ["DeflectionEstimator", "design_response"]

_N_SERIES = 10  # power-series terms; ‖A dt‖ ≤ 0.2 → truncation < 0.2¹⁰/10! ≈ 3e-14


def design_response(f_hz: np.ndarray | float, corner_hz: float) -> np.ndarray:
    """Complex steady-state ratio e_hat/e of the estimator at frequency ``f_hz`` [Hz] (= HP₃(j2πf))."""
    x = 1j * np.asarray(f_hz, dtype=float) / corner_hz
    return x**3 / ((x + 1) * (x**2 + x + 1))


class DeflectionEstimator:
    """Drift-free double integration of a_seat − a_floor into (e, ė).

    Parameters
    ----------
    corner_hz
        High-pass corner f_c [Hz]; 0.01–1.0 accepted, 0.1–0.2 recommended (below the seat resonance).
    max_gap_s
        A stamp gap longer than this [s] restarts the estimator from rest (after a stale sensor).
    init_s
        Bias capture at start [s], 0 = off: the mean of a_rel over the first ``init_s`` seconds is taken
        as the accelerometers' relative bias b, and the filter starts in its steady state for b
        (x₁ = b/ω_c³, e = ė = 0) instead of from rest. Without it a bias b appears as a step at start,
        whose transient peaks at ≈ b/ω_c² (0.18 m per 0.07 m/s² at 0.1 Hz). Meant for a seat at rest
        during the first ``init_s``; outputs are zero meanwhile.

    Notes
    -----
    Inputs may both include gravity (IMU specific force, REP-145) or both exclude it: the difference
    removes it. ``update`` ignores a sample whose stamp does not advance or whose values are not finite
    (the :class:`~compactor_ros.sensing.faults.SensorMonitor` reports those) and returns the last estimate.
    """

    def __init__(self, corner_hz: float, max_gap_s: float = 0.1, init_s: float = 0.0) -> None:
        if not (0.01 <= corner_hz <= 1.0):
            raise ConfigError(f"corner_hz: {corner_hz!r} Hz outside [0.01, 1.0]")
        if not (max_gap_s > 0):
            raise ConfigError(f"max_gap_s: {max_gap_s!r} must be positive")
        if not (0.0 <= init_s <= 60.0):
            raise ConfigError(f"init_s: {init_s!r} s outside [0, 60]")
        self.init_s = float(init_s)
        self.corner_hz = float(corner_hz)
        self.max_gap_s = float(max_gap_s)
        w = 2.0 * math.pi * self.corner_hz
        self._w = w
        # controllable canonical form of s/B3(s), B3 = s^3 + 2w s^2 + 2w^2 s + w^3
        self._A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-(w**3), -2.0 * w**2, -2.0 * w]])
        self._B = np.array([0.0, 0.0, 1.0])
        powers = [np.eye(3)]
        for _ in range(_N_SERIES + 2):
            powers.append(powers[-1] @ self._A)
        self._Apow = np.stack(powers[: _N_SERIES + 1])  # (N+1, 3, 3)
        self._ApowB = self._Apow @ self._B  # (N+1, 3)
        self._fact = np.array([math.factorial(j) for j in range(_N_SERIES + 3)], dtype=float)
        self._cache_dt = math.nan
        self._cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.reset()

    @classmethod
    def from_config(cls, cfg: Any, prefix: str = "sensing.estimator") -> DeflectionEstimator:
        """From ``<prefix>.corner_hz``, ``.max_gap_s``, ``.init_s`` of a Config (ConfigError if missing)."""
        vals = {}
        for key in ("corner_hz", "max_gap_s", "init_s"):
            v = cfg.get(f"{prefix}.{key}")
            if v is None:
                raise ConfigError(f"missing parameter '{prefix}.{key}' (deflection estimator)")
            vals[key] = float(v)
        return cls(**vals)

    @property
    def settle_s(self) -> float:
        """``init_s`` + five time constants of the slowest pole (2/ω_c each) [s]: start-up transient < 1 %."""
        return self.init_s + 5.0 * 2.0 / self._w

    def reset(self) -> None:
        """Back to rest; the next sample starts the integration."""
        self._x = np.zeros(3)
        self._t: float | None = None
        self._a: float = 0.0
        self.t0: float | None = None
        self._init_sum = 0.0
        self._init_n = 0
        self._initialising = False

    @property
    def e(self) -> float:
        """Current deflection estimate [m]."""
        return float(self._x[1])

    @property
    def ec(self) -> float:
        """Current deflection-rate estimate [m/s]."""
        return float(self._x[2])

    def settled(self, t: float) -> bool:
        """True once ``t`` [s] is ``settle_s`` past the first sample."""
        return self.t0 is not None and t - self.t0 >= self.settle_s

    def _matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if dt == self._cache_dt and self._cache is not None:
            return self._cache
        if np.max(np.abs(self._A)) * dt * 3.0 <= 0.2:
            # Φ = Σ (A dt)^j / j!, Γ1 = Σ A^j B dt^{j+1}/(j+1)!, Γ2 = Σ A^j B dt^{j+1}/(j+2)!
            j = np.arange(_N_SERIES + 1)
            dtp = dt ** j
            phi = np.tensordot(dtp / self._fact[j], self._Apow, axes=1)
            g1 = (dtp * dt / self._fact[j + 1]) @ self._ApowB
            g2 = (dtp * dt / self._fact[j + 2]) @ self._ApowB
        else:
            from scipy.linalg import expm

            m = np.zeros((5, 5))
            m[:3, :3] = self._A * dt
            m[:3, 3] = self._B * dt
            m[3, 4] = 1.0
            em = expm(m)
            phi, g1, g2 = em[:3, :3], em[:3, 3], em[:3, 4]
        self._cache_dt, self._cache = dt, (phi, g1, g2)
        return self._cache

    def update(self, t: float, a_seat: float, a_floor: float) -> tuple[float, float]:
        """Advance to stamp ``t`` [s] with seat and floor accelerations [m/s²]; returns (e [m], ė [m/s])."""
        return self.update_rel(t, a_seat - a_floor)

    def update_rel(self, t: float, a_rel: float) -> tuple[float, float]:
        """As :meth:`update` with the relative acceleration a_rel = ë [m/s²] given directly."""
        if not (math.isfinite(t) and math.isfinite(a_rel)):
            return self.e, self.ec
        if self._t is None or t - self._t > self.max_gap_s:
            self._x[:] = 0.0
            self._t, self._a, self.t0 = float(t), float(a_rel), float(t)
            self._initialising = self.init_s > 0.0
            self._init_sum, self._init_n = float(a_rel), 1
            return 0.0, 0.0
        dt = t - self._t
        if dt <= 0.0:
            return self.e, self.ec
        if self._initialising:
            self._init_sum += a_rel
            self._init_n += 1
            self._t, self._a = float(t), float(a_rel)
            if t - self.t0 >= self.init_s:
                # steady state of s/B3 for a constant input b: x1 = b/ω³, x2 = x3 = 0
                self._x[:] = (self._init_sum / self._init_n / self._w**3, 0.0, 0.0)
                self._initialising = False
            return 0.0, 0.0
        phi, g1, g2 = self._matrices(dt)
        # exact FOH step: x+ = Φx + Γ1 a_k + Γ2 (a_{k+1} − a_k)
        self._x = phi @ self._x + g1 * self._a + g2 * (a_rel - self._a)
        self._t, self._a = float(t), float(a_rel)
        return self.e, self.ec

    def estimate(self, t: np.ndarray, a_seat: np.ndarray, a_floor: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Offline: run over arrays from rest; ``a_floor`` None means ``a_seat`` is already a_rel.

        Returns
        -------
        (e, ec)
            Arrays [m], [m/s] of the input's length.
        """
        self.reset()
        t = np.asarray(t, dtype=float)
        a = np.asarray(a_seat, dtype=float)
        if a_floor is not None:
            a = a - np.asarray(a_floor, dtype=float)
        if t.shape != a.shape:
            raise ValueError(f"t {t.shape} and accelerations {a.shape} differ in shape")
        e = np.empty_like(a)
        ec = np.empty_like(a)
        for k in range(t.size):
            e[k], ec[k] = self.update_rel(t[k], a[k])
        return e, ec

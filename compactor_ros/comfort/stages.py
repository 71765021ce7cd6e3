"""ISO 2631-1 Annex A weighting stages as small biquad objects (configure / reset / filter).

Each stage holds its analog transfer function H(s) = B(s)/A(s) (second order at most, coefficients in
descending powers of s), its exact analog frequency response, and a digital realisation obtained with the
bilinear transform, optionally prewarped at one frequency of the stage's choosing. ``filter`` maps one sample
to one sample (transposed direct form II), so a cascade of stages is an O(1)-per-sample streaming filter.
The shape follows Chrono's ``ChButterworthHighpass`` / ``ChISO2631_1_AVTransition`` /
``ChISO2631_1_UpwardStep``, with the transfer functions written out (docs/comfort.md (weightings)).
"""

from __future__ import annotations

import math

import numpy as np

from compactor_ros.comfort.dsp import bilinear

__all__ = [
    "AVTransition",
    "Biquad",
    "HighPass",
    "LowPass",
    "Stage",
    "UpwardStep",
]

_SQRT2 = math.sqrt(2.0)


class Biquad:
    """One second-order section in transposed direct form II, normalised so that a0 = 1."""

    __slots__ = ("a1", "a2", "b0", "b1", "b2", "z1", "z2")

    def __init__(self, b: tuple[float, float, float] = (1.0, 0.0, 0.0),
                 a: tuple[float, float, float] = (1.0, 0.0, 0.0)) -> None:
        self.configure(b, a)

    def configure(self, b: tuple[float, float, float], a: tuple[float, float, float]) -> None:
        """Set the coefficients (b0, b1, b2), (a0, a1, a2) and reset the state."""
        a0 = float(a[0])
        self.b0, self.b1, self.b2 = (float(v) / a0 for v in b)
        self.a1, self.a2 = float(a[1]) / a0, float(a[2]) / a0
        self.reset()

    def reset(self) -> None:
        """Zero the history (filter at rest)."""
        self.z1 = 0.0
        self.z2 = 0.0

    def filter(self, u: float) -> float:
        """One input sample → one output sample."""
        y = self.b0 * u + self.z1
        self.z1 = self.b1 * u - self.a1 * y + self.z2
        self.z2 = self.b2 * u - self.a2 * y
        return y

    @property
    def sos(self) -> np.ndarray:
        """The section as one row of a second-order-sections array: [b0, b1, b2, 1, a1, a2]."""
        return np.array([self.b0, self.b1, self.b2, 1.0, self.a1, self.a2])


class Stage:
    """An analog second-order stage H(s) = (b0 s² + b1 s + b2) / (a0 s² + a1 s + a2).

    Subclasses set ``b_s``/``a_s`` (descending powers of s, rad/s) and ``prewarp_hz``, the frequency at which
    the bilinear transform is made exact when ``configure(fs, prewarp=True)`` is used.
    """

    b_s: tuple[float, float, float] = (0.0, 0.0, 1.0)
    a_s: tuple[float, float, float] = (0.0, 0.0, 1.0)
    prewarp_hz: float | None = None

    def __init__(self) -> None:
        self.biquad = Biquad()
        self.fs: float | None = None

    # --- analog ------------------------------------------------------------------------------------
    def response(self, f: np.ndarray | float) -> np.ndarray:
        """Exact analog complex response H(j2πf) [-] at frequencies ``f`` [Hz]."""
        s = 2j * np.pi * np.asarray(f, dtype=float)
        b, a = self.b_s, self.a_s
        return (b[0] * s**2 + b[1] * s + b[2]) / (a[0] * s**2 + a[1] * s + a[2])

    # --- digital -----------------------------------------------------------------------------------
    def digital(self, fs: float, prewarp: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Bilinear-transform coefficients (b, a) of length 3 for sample rate ``fs`` [Hz].

        With ``prewarp`` the substitution s = ω_p / tan(ω_p/(2 fs)) · (z − 1)/(z + 1) makes the digital
        response equal the analog one at ``prewarp_hz`` (ω_p = 2π·prewarp_hz); plain bilinear is
        s = 2 fs (z−1)/(z+1).
        """
        fs_eff = float(fs)
        fp = self.prewarp_hz
        if prewarp and fp is not None and math.isfinite(fp) and 0.0 < fp < 0.5 * fs:
            wp = 2.0 * math.pi * fp
            fs_eff = wp / (2.0 * math.tan(wp / (2.0 * fs)))
        bs = np.trim_zeros(np.asarray(self.b_s, float), "f")
        as_ = np.trim_zeros(np.asarray(self.a_s, float), "f")
        b, a = bilinear(bs, as_, fs_eff)
        # polynomials in z^-1: trailing zeros leave them unchanged
        return np.pad(np.asarray(b, float), (0, 3 - len(b))), np.pad(np.asarray(a, float), (0, 3 - len(a)))

    def configure(self, fs: float, prewarp: bool = True) -> None:
        """Compute the digital coefficients for sample rate ``fs`` [Hz] and reset the state."""
        b, a = self.digital(fs, prewarp)
        self.biquad.configure(tuple(b), tuple(a))
        self.fs = float(fs)

    def reset(self) -> None:
        """Zero the filter history."""
        self.biquad.reset()

    def filter(self, u: float) -> float:
        """One sample through the digital stage (``configure`` first)."""
        return self.biquad.filter(u)


class HighPass(Stage):
    """Butterworth high-pass, H_h(s) = s² / (s² + √2 ω₁ s + ω₁²) (ISO 2631-1 Annex A, eq. A.1)."""

    def __init__(self, f1: float) -> None:
        super().__init__()
        self.f1 = f1
        if math.isinf(f1):
            self.b_s, self.a_s = (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)
        else:
            w1 = 2.0 * math.pi * f1
            self.b_s, self.a_s = (1.0, 0.0, 0.0), (1.0, _SQRT2 * w1, w1 * w1)
            self.prewarp_hz = f1


class LowPass(Stage):
    """Butterworth low-pass, H_l(s) = ω₂² / (s² + √2 ω₂ s + ω₂²) (ISO 2631-1 Annex A, eq. A.2)."""

    def __init__(self, f2: float) -> None:
        super().__init__()
        self.f2 = f2
        if math.isinf(f2):
            self.b_s, self.a_s = (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)
        else:
            w2 = 2.0 * math.pi * f2
            self.b_s, self.a_s = (0.0, 0.0, w2 * w2), (1.0, _SQRT2 * w2, w2 * w2)
            self.prewarp_hz = f2


class AVTransition(Stage):
    """Acceleration–velocity transition, H_t(s) = (1 + s/ω₃) / (1 + s/(Q₄ω₄) + s²/ω₄²) (Annex A, eq. A.3).

    With f₃ = ∞ the numerator is 1; with f₄ = ∞ the stage is absent. ISO 8041's gain K is 1 here.
    """

    def __init__(self, f3: float, f4: float, q4: float) -> None:
        super().__init__()
        self.f3, self.f4, self.q4 = f3, f4, q4
        if math.isinf(f4):
            self.b_s, self.a_s = (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)
            return
        w4 = 2.0 * math.pi * f4
        num = (0.0, 0.0, 1.0) if math.isinf(f3) else (0.0, 1.0 / (2.0 * math.pi * f3), 1.0)
        self.b_s = num
        self.a_s = (1.0 / w4**2, 1.0 / (q4 * w4), 1.0)
        self.prewarp_hz = f4


class UpwardStep(Stage):
    """Upward step, H_s(s) = (1 + s/(Q₅ω₅) + s²/ω₅²)/(1 + s/(Q₆ω₆) + s²/ω₆²) · (ω₅/ω₆)² (Annex A, eq. A.4).

    Gain (f₅/f₆)² at DC and 1 at high frequency; absent when f₅ = f₆ = ∞.
    """

    def __init__(self, f5: float, q5: float, f6: float, q6: float) -> None:
        super().__init__()
        self.f5, self.q5, self.f6, self.q6 = f5, q5, f6, q6
        if math.isinf(f5) or math.isinf(f6):
            self.b_s, self.a_s = (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)
            return
        w5, w6 = 2.0 * math.pi * f5, 2.0 * math.pi * f6
        # Chrono's equivalent form: (s² + ω₅ s/Q₅ + ω₅²) / (s² + ω₆ s/Q₆ + ω₆²)
        self.b_s = (1.0, w5 / q5, w5 * w5)
        self.a_s = (1.0, w6 / q6, w6 * w6)
        self.prewarp_hz = math.sqrt(f5 * f6)

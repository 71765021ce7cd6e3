"""ISO 2631-1 frequency weightings Wk, Wd, Wf, Wc, We, Wj: parameter table, exact analog H(f), digital SOS.

Each weighting is the cascade H = H_h·H_l·H_t·H_s of the four Annex A stages (docs/comfort.md (weightings)); a
corner at infinity removes its stage. ``Weighting.response(f)`` is the exact analog response used offline
(FFT); ``Weighting.sos(fs)`` is the streaming realisation as scipy second-order sections (bilinear transform,
each section prewarped, see :data:`PREWARP_AV_LP_HZ`); ``Weighting.stages(fs)`` gives configured stages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from compactor_ros.comfort.stages import AVTransition, HighPass, LowPass, Stage, UpwardStep
from compactor_ros.errors import ConfigError

__all__ = ["PARAMETERS", "PREWARP_AV_LP_HZ", "Weighting", "weighting"]

_INF = math.inf

#: ISO 2631-1:1997 Annex A (= ISO 8041-1 Table 3) corner frequencies [Hz] and quality factors [-]:
#: (f1, f2, f3, f4, Q4, f5, Q5, f6, Q6); ``inf`` removes the stage, ``nan`` marks an unused Q.
PARAMETERS: dict[str, tuple[float, ...]] = {
    "Wk": (0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91),
    "Wd": (0.4, 100.0, 2.0, 2.0, 0.63, _INF, math.nan, _INF, math.nan),
    "Wf": (0.08, 0.63, _INF, 0.25, 0.86, 0.0625, 0.80, 0.10, 0.80),
    "Wc": (0.4, 100.0, 8.0, 8.0, 0.63, _INF, math.nan, _INF, math.nan),
    "We": (0.4, 100.0, 1.0, 1.0, 0.63, _INF, math.nan, _INF, math.nan),
    "Wj": (0.4, 100.0, _INF, _INF, math.nan, 3.75, 0.91, 5.32, 0.91),
}

#: Use of each weighting (ISO 2631-1 Table 1 / Annex A).
USES: dict[str, str] = {
    "Wk": "z: seat, feet, standing",
    "Wd": "x, y: seat, standing",
    "Wf": "motion sickness, z",
    "Wc": "seat-back, x",
    "We": "rotation",
    "Wj": "head, recumbent",
}

#: Prewarp frequencies [Hz] of the streaming cascade (design choice, docs/comfort.md (digital realisation)),
#: used when the weighting has an acceleration–velocity transition with f3 < ∞ (Wk, Wd, Wc, We): (a-v
#: transition, low-pass). The a-v transition falls as 1/f above f4, so its bilinear error grows towards the
#: top of the band; the pair was chosen by a minimax search of the whole cascade's |H| error against the
#: analog response over 0.5–80 Hz at fs = 1 kHz (prewarping the low-pass above its corner offsets the a-v
#: stage's error). Measured max |error| to 80 Hz (test/unit/test_weightings.py): 1 kHz 0.16 %, 2 kHz 0.04 %,
#: 500 Hz 0.98 %, 400 Hz 2.2 % (plain bilinear: 3.4 %, 0.8 %, 13.9 %, 22 %). Below 400 Hz the pair scales with
#: fs (PREWARP_LOW_RATE × fs): 200 Hz gives 1.05 % to 16 Hz and 7.1 % to 31.5 Hz (200 Hz cannot carry Wk).
#: The high-pass and upward step are prewarped at their corners (geometric mean f5·f6 for the step), and so is
#: the low-pass of a weighting without an a-v transition (Wj: 0.71 % to 80 Hz at 1 kHz).
PREWARP_AV_LP_HZ = (22.0, 130.0)
PREWARP_LOW_RATE = (0.06, 0.26)
PREWARP_MIN_FS = 400.0


@dataclass(frozen=True)
class Weighting:
    """One ISO 2631-1 weighting: name and Annex A parameters."""

    name: str
    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float
    q5: float
    f6: float
    q6: float

    def stages(self, fs: float | None = None, prewarp: bool = True) -> list[Stage]:
        """Fresh stage objects (high-pass, low-pass, a-v transition, upward step), present ones only.

        Parameters
        ----------
        fs
            Sample rate [Hz]; when given, each stage is configured (digital coefficients, state at rest).
        prewarp
            Prewarp each section (see :data:`PREWARP_AV_LP_HZ`); False gives the plain bilinear transform.
        """
        out: list[Stage] = []
        tuned = fs is not None and math.isfinite(self.f3) and math.isfinite(self.f4) and self.f2 >= 50.0
        if tuned:
            assert fs is not None
            p_av, p_lp = (PREWARP_AV_LP_HZ if fs >= PREWARP_MIN_FS
                          else (PREWARP_LOW_RATE[0] * fs, PREWARP_LOW_RATE[1] * fs))
        if math.isfinite(self.f1):
            out.append(HighPass(self.f1))
        if math.isfinite(self.f2):
            lp = LowPass(self.f2)
            if tuned:
                lp.prewarp_hz = p_lp
            out.append(lp)
        if math.isfinite(self.f4):
            st = AVTransition(self.f3, self.f4, self.q4)
            if tuned:
                st.prewarp_hz = p_av
            out.append(st)
        if math.isfinite(self.f5) and math.isfinite(self.f6):
            out.append(UpwardStep(self.f5, self.q5, self.f6, self.q6))
        if fs is not None:
            for st in out:
                st.configure(fs, prewarp)
        return out

    def response(self, f: np.ndarray | float) -> np.ndarray:
        """Exact analog complex response H(j2πf) [-] at ``f`` [Hz] (ISO 2631-1 Annex A)."""
        h = np.ones(np.shape(f), dtype=complex)
        for st in self.stages():
            h = h * st.response(f)
        return h

    def magnitude(self, f: np.ndarray | float) -> np.ndarray:
        """Weighting factor W(f) = |H(j2πf)| [-] at ``f`` [Hz]."""
        return np.abs(self.response(f))

    def sos(self, fs: float, prewarp: bool = True) -> np.ndarray:
        """Digital second-order sections for ``scipy.signal.sosfilt`` at ``fs`` [Hz], shape (n, 6)."""
        if not fs > 0:
            raise ConfigError(f"sample rate must be > 0 Hz, got {fs!r}")
        return np.vstack([st.biquad.sos for st in self.stages(fs, prewarp)])


def weighting(name: str) -> Weighting:
    """The ISO 2631-1 weighting called ``name`` ('Wk', 'Wd', 'Wf', 'Wc', 'We' or 'Wj')."""
    key = name[:1].upper() + name[1:].lower() if name else name
    if key not in PARAMETERS:
        raise ConfigError(f"unknown frequency weighting {name!r} (choose from {', '.join(PARAMETERS)})")
    return Weighting(key, *PARAMETERS[key])

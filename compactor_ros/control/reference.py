"""scikit-fuzzy reference of the Fuzzy-PID gain scheduler (independent check of control/fuzzy.py).

Built with ``skfuzzy.control`` from the description of docs/model.md (controlled seat) only: triangles from
``skfuzzy.trimf`` on sampled universes, Mamdani rules, default min / max operators, centroid. It imports
nothing from the fast path and takes the rule table as an argument (tests type Table 3 in themselves). skfuzzy
is a test/reference dependency and is imported lazily; the simulation never needs it. Cost: ~15 ms per
``compute()``.

Out-of-range inputs are clipped to the universe (``clip_to_bounds=True``), which is the saturation the fast
path documents.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["SkfuzzyReference"]

_IN = ("NB", "NS", "Z", "PS", "PB")
_OUT = ("S", "MS", "M", "MB", "B")


class SkfuzzyReference:
    """The gain scheduler as a scikit-fuzzy control system.

    Parameters
    ----------
    table
        ``{"K_p": rows, "K_i": rows, "K_d": rows}``, rows laid out as Table 3: rows e = PB, PS, Z, NS, NB,
        columns ec = PB, PS, Z, NS, NB, entries "S" ... "B".
    e_max, ec_max
        Outer set centres of e [m] and ec [m/s] (Table 2).
    n_in
        Samples of each input universe (a multiple of 4 plus 1 puts every set corner on the grid).
    n_out
        Samples of the output universe [0, 1.2] (docs/model.md (controlled seat): >= 1201).
    """

    def __init__(
        self,
        table: Mapping[str, Sequence[Sequence[str]]],
        e_max: float,
        ec_max: float,
        n_in: int = 241,
        n_out: int = 1201,
    ) -> None:
        import skfuzzy as fuzz
        from skfuzzy import control as ctrl

        self.e_max = float(e_max)
        self.ec_max = float(ec_max)
        e = ctrl.Antecedent(np.linspace(-e_max, e_max, n_in), "e")
        ec = ctrl.Antecedent(np.linspace(-ec_max, ec_max, n_in), "ec")
        for var, xm in ((e, e_max), (ec, ec_max)):
            c = [-xm, -xm / 2, 0.0, xm / 2, xm]
            for k, name in enumerate(_IN):
                lo = c[max(k - 1, 0)]
                hi = c[min(k + 1, 4)]
                var[name] = fuzz.trimf(var.universe, [lo, c[k], hi])
        y = np.linspace(0.0, 1.2, n_out)
        outs = {}
        for name in ("K_p", "K_i", "K_d"):
            v = ctrl.Consequent(y, name, defuzzify_method="centroid")
            for k, s in enumerate(_OUT):
                ck = 0.2 * (k + 1)
                v[s] = fuzz.trimf(y, [ck - 0.2, ck, ck + 0.2])
            outs[name] = v
        printed = ("PB", "PS", "Z", "NS", "NB")
        rules = []
        for r, es in enumerate(printed):
            for c_, cs in enumerate(printed):
                rules.append(
                    ctrl.Rule(
                        e[es] & ec[cs],
                        [outs[name][table[name][r][c_]] for name in ("K_p", "K_i", "K_d")],
                    )
                )
        self.system = ctrl.ControlSystem(rules)
        self._sim: Any = ctrl.ControlSystemSimulation(self.system, clip_to_bounds=True, cache=False)

    def compute(self, e: float | np.ndarray, ec: float | np.ndarray) -> tuple[Any, Any, Any]:
        """(K_p, K_i, K_d) for scalar or equal-shape array inputs (e [m], ec [m/s])."""
        sim = self._sim
        with warnings.catch_warnings():
            # skfuzzy 0.5 calls np.maximum(a, b, out) positionally (numpy >= 2.4 deprecation), harmless.
            warnings.simplefilter("ignore", DeprecationWarning)
            sim.input["e"] = e
            sim.input["ec"] = ec
            sim.compute()
        return sim.output["K_p"], sim.output["K_i"], sim.output["K_d"]

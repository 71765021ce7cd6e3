"""Skyhook (Karnopp) damping on the absolute seat velocity: the classic semi-active reference law.

The ideal skyhook force on the seat is -c_sky z'_s (a damper to an inertial "sky"). With the seat equation
m_s z''_s = ... - c_s ec - u_c (eq. 18 sign), the demanded damper force is F* = c_sky z'_s:

* ``ideal`` actuator: u_c = c_sky z'_s, added to the passive damper c_s ec the plant keeps.
* ``semi-active``: the realisable damper force follows from F* by the dissipativity rule (docs/model.md,
  controlled seat; control/actuator.py): if z'_s ec > 0 (F* opposes the relative motion) the damper gives F*
  within [c_min |ec|, max(F_max, c_min |ec|)]; otherwise it goes to its off state c_min ec. This is the
  continuous ("clipped") Karnopp skyhook, not the two-state on-off variant.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Skyhook"]


class Skyhook:
    """Demanded skyhook force.

    Parameters
    ----------
    cfg
        Configuration; reads ``controller.skyhook_c`` [N s/m].
    """

    def __init__(self, cfg: Any) -> None:
        self.c_sky = float(cfg.controller.skyhook_c)

    def reset(self) -> None:
        """Stateless; present for a uniform law interface."""

    def force(self, seat_vel: float) -> float:
        """Demanded force F* = c_sky z'_s [N] for the absolute seat velocity ``seat_vel`` [m/s]."""
        return self.c_sky * seat_vel

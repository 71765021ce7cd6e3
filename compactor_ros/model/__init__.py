"""compactor_ros.model: element laws, vehicle assembly, the numba plant (no ROS, no file I/O).

Public face of the plant kernel (``model/_kernel.py``) for code that fuses its own loop around it
(``sim/_fused.py``): :func:`advance` (one exchange of RK4 substeps, what :meth:`Plant.step` calls),
:func:`run_open` (the whole open-loop run), the layout constants ``M_LEN`` (measurement values) and
``IP_SUB`` (substep count slot), ``KERNEL_DEPS`` (the kernel's module and those of its jitted callees) and
:func:`depend_on` (stamp a caller's numba cache with those sources).
"""

from compactor_ros.model._jitcache import depend_on
from compactor_ros.model._kernel import DEPS as _DEPS
from compactor_ros.model._kernel import IP_SUB, M_LEN, advance, run_open
from compactor_ros.model.plant import Measurement, Plant

#: modules whose source the compiled plant kernel is made of (itself and its jitted callees), for depend_on
KERNEL_DEPS = ("compactor_ros.model._kernel", *_DEPS)

__all__ = ["IP_SUB", "KERNEL_DEPS", "M_LEN", "Measurement", "Plant", "advance", "depend_on", "run_open"]

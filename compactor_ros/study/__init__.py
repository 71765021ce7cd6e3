"""Parameter studies: sweep grids, parallel runners, the paper's reported numbers and the reproduction report.

``grid`` parses ``--param`` axes and validates every point through the config loader; ``runner`` runs
points in-process, in local processes or on a Dask cluster; ``paper`` holds the paper's results as data
for comparison only (never model inputs). The reproduction: ``cases`` (what runs), ``analysis`` (paper vs
ours), ``report`` (REPORT.md and JSON), ``figures`` (PNGs) and ``reproduce`` (the driver). Calibration:
``calibrate`` (targets and bag modes), ``fit`` (optimiser, identifiability), ``targets``, ``sysid`` (bag
replay through the seat rig), ``calreport`` (YAML, Markdown, PNG); ``diagnose`` (modes, transmissibility).
"""

from compactor_ros.study.grid import Axis, Grid, Point, build_grid, parse_param, parse_seats
from compactor_ros.study.runner import Progress, SimTask, run_configs, run_sim_task, run_tasks

__all__ = [
    "Axis",
    "Grid",
    "Point",
    "Progress",
    "SimTask",
    "build_grid",
    "parse_param",
    "parse_seats",
    "run_configs",
    "run_sim_task",
    "run_tasks",
]

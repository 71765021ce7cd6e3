"""Real seat sensors (docs/sensors.md): supervision, deflection estimation, sensor models. Pure numerics.

- ``faults``: :class:`SensorMonitor`, :class:`FaultIntervals`, :func:`mask_intervals`.
- ``estimator``: :class:`DeflectionEstimator` (e, ė from seat and floor IMUs).
- ``inputs``: the node input adapters, :class:`SeatInputs` (monitors + estimator: what the controller
  node needs, or None = passive) and :class:`MetricsInputs` (validity-flagged IMU samples for metrics).
- ``noise``: a "real sensor" model (noise, bias, jitter, rate, saturation, dropouts) and the streaming
  resamplers that put jittered streams back on a uniform grid (wall-clock metrics).

Numbers come from the proposed ``sensing`` block of ``config/compactor.yaml`` through the ``from_config``
constructors; the classes themselves take every threshold as an argument.
"""

from compactor_ros.sensing.estimator import DeflectionEstimator
from compactor_ros.sensing.faults import (
    FaultEpisode,
    FaultEvent,
    FaultIntervals,
    FaultKind,
    MonitorLimits,
    SensorMonitor,
    mask_intervals,
    valid_segments,
)
from compactor_ros.sensing.inputs import MetricsInputs, SeatInputs
from compactor_ros.sensing.noise import PairedResampler, SensorModel, StreamResampler

__all__ = [
    "DeflectionEstimator",
    "FaultEpisode",
    "FaultEvent",
    "FaultIntervals",
    "FaultKind",
    "MetricsInputs",
    "MonitorLimits",
    "PairedResampler",
    "SeatInputs",
    "SensorModel",
    "SensorMonitor",
    "StreamResampler",
    "mask_intervals",
    "valid_segments",
]

"""ISO 2631-1 ride-comfort evaluation: weightings, clause-6 metrics (offline and streaming), Welch PSD.

Pure numerics (numpy only, no file I/O): the caller passes the settings (:class:`ComfortSettings`, or a
Config whose ``comfort`` section they are read from).
"""

from compactor_ros.comfort.accumulator import ComfortAccumulator
from compactor_ros.comfort.metrics import (
    COMFORT_CONVENTION,
    ComfortResult,
    a8,
    comfort_class,
    evaluate,
    running_rms,
    weight_signal,
)
from compactor_ros.comfort.psd import PsdResult, StreamingWelch, peak, peak_below, welch_psd
from compactor_ros.comfort.settings import ComfortSettings, comfort_settings
from compactor_ros.comfort.weightings import PARAMETERS, Weighting, weighting

__all__ = [
    "COMFORT_CONVENTION",
    "PARAMETERS",
    "ComfortAccumulator",
    "ComfortResult",
    "ComfortSettings",
    "PsdResult",
    "StreamingWelch",
    "Weighting",
    "a8",
    "comfort_class",
    "comfort_settings",
    "evaluate",
    "peak",
    "peak_below",
    "running_rms",
    "weight_signal",
    "weighting",
    "welch_psd",
]

"""ISO 2631-1 ride-comfort evaluation: weightings, clause-6 metrics (offline and streaming), Welch PSD."""

from compactor_ros.comfort.metrics import (
    COMFORT_CONVENTION,
    ComfortAccumulator,
    ComfortResult,
    a8,
    comfort_class,
    evaluate,
    running_rms,
    weight_signal,
)
from compactor_ros.comfort.psd import PsdResult, StreamingWelch, peak, peak_below, welch_psd
from compactor_ros.comfort.weightings import PARAMETERS, Weighting, weighting

__all__ = [
    "COMFORT_CONVENTION",
    "PARAMETERS",
    "ComfortAccumulator",
    "ComfortResult",
    "PsdResult",
    "StreamingWelch",
    "Weighting",
    "a8",
    "comfort_class",
    "evaluate",
    "peak",
    "peak_below",
    "running_rms",
    "weight_signal",
    "weighting",
    "welch_psd",
]

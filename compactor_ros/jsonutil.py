"""One JSON sanitizer for every report, summary and run record (standard library + numpy only)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["json_safe"]


def json_safe(x: Any) -> Any:
    """``x`` as plain JSON types, so ``json.dumps(..., allow_nan=False)`` accepts it.

    NaN and ±inf become None (JSON has no such numbers); numpy scalars become int/float/bool; arrays and
    tuples become lists; mapping keys become strings. Nested containers are converted recursively; any
    other object (str, None, ...) is returned as is.
    """
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return [json_safe(v) for v in x.tolist()]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (float, np.floating)):
        f = float(x)
        return f if math.isfinite(f) else None
    return x

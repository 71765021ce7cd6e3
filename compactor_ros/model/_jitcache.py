"""Make a numba on-disk cache entry depend on the source of the jitted functions it calls in other modules.

numba's ``cache=True`` invalidates a cached function only when *its own* source file changes (mtime and
size); a callee in another file that was edited is silently kept as it was compiled in. For the fused
closed loop that would break the bit-identical parity with the per-step path (the callee's own cache is
refreshed, the inlined copy is not). :func:`depend_on` adds a content hash of the callee modules' sources to
the cache stamp, so any edit there recompiles the caller. This reads the package's own ``.py`` files once at
import (no data I/O). It uses numba's cache internals (``_cache._cache_file._source_stamp``, numba 0.5x-0.6x);
if they are absent the default behaviour is kept.
"""

from __future__ import annotations

import hashlib
from typing import Any

__all__ = ["depend_on", "source_digest"]


def source_digest(modules: tuple[str, ...]) -> str:
    """SHA-1 over the source files of the named modules (dotted names), in the given order."""
    from compactor_ros._native import _file_bytes  # the one "module source without importing it"

    h = hashlib.sha1()
    for name in modules:
        h.update(name.encode())
        h.update(_file_bytes(name))
    return h.hexdigest()


def depend_on(dispatcher: Any, modules: tuple[str, ...]) -> Any:
    """Stamp ``dispatcher``'s cache with the sources of ``modules`` as well as its own; returns it.

    Call at import, right after the ``@njit(cache=True)`` definition (before the first call).
    """
    try:
        cf = dispatcher._cache._cache_file
        cf._source_stamp = (cf._source_stamp, source_digest(modules))
    except AttributeError:  # pragma: no cover - other numba versions / caching disabled
        pass
    return dispatcher

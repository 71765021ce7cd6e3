"""Compiled kernels: numba's JIT with its on-disk cache, or the same functions compiled ahead of time.

Every numba function of the package is declared with :func:`njit` from here (same options as
``numba.njit``). By default that *is* ``numba.njit``: the first call in a process loads the machine code from
numba's cache, which costs about a second here (importing numba, initialising its compiler, importing
scipy.linalg for BLAS), whatever the function — more than a short run itself takes.

``python -m compactor_ros._native build`` (``make venv`` runs it) compiles every kernel ahead of time with
numba's ``pycc`` into one extension module, with the signatures the package calls them with and for this
machine's CPU (the instruction set numba's JIT uses). When that module exists and was built from the current
sources (a digest of the kernel modules, numba, numpy and Python), :func:`njit` returns its functions
instead: numba is then never imported and a process starts in the time of ``import numpy``. Both are the
same LLVM compilation of the same code, so they give the same floating-point results (a test compares
whole runs to the last bit); any edit of a kernel module changes the digest and the JIT is used again until
the next build. ``COMPACTOR_NATIVE=0`` forces the JIT; ``COMPACTOR_NATIVE_DIR`` sets where the module lives
(default ``$XDG_CACHE_HOME/compactor_ros``, else ``~/.cache/compactor_ros``).

The build finds the signatures by running each model, seat, rig and controller path once under the JIT with
an empty numba cache (:func:`_exercise`), then exports every registered kernel with each signature numba
compiled for it. This module imports neither numba nor numpy at import.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.machinery
import importlib.util
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["KERNEL_MODULES", "NativeKernel", "available", "build", "digest", "mode", "native_dir", "njit"]

#: every module that declares kernels with :func:`njit` (test/unit/test_native.py checks the list is whole)
KERNEL_MODULES = (
    "compactor_ros.model.seat",
    "compactor_ros.model.soil",
    "compactor_ros.model.terrain",
    "compactor_ros.model.rig",
    "compactor_ros.model._kernel",
    "compactor_ros.control.actuator",
    "compactor_ros.control.fuzzy",
    "compactor_ros.control._kernel",
    "compactor_ros.sim._fused",
    "compactor_ros.comfort.dsp",
)
MODULE_NAME = "compactor_native"
KEEP_BUILDS = 4  # builds kept in the cache directory (the current one included)

#: key ("module.qualname") → (python function, numba options, the object njit returned)
_REGISTRY: dict[str, tuple[Callable[..., Any], dict[str, Any], Any]] = {}
_STATE: dict[str, Any] = {}  # "mode": "native" | "jit", "module": the loaded extension


def _export_name(key: str) -> str:
    return key.replace(".", "__")


def _file_bytes(name: str) -> bytes:
    """Bytes of module ``name``'s source, found without importing it (nor, for ``pkg.mod``, ``pkg``)."""
    top, _, rest = name.partition(".")
    spec = importlib.util.find_spec(top)  # a top-level lookup imports nothing
    if spec is None or not spec.origin:
        return b"?"
    path = Path(spec.origin)
    if rest:
        path = path.parent.joinpath(*rest.split(".")).with_suffix(".py")
        if not path.is_file():
            path = path.with_suffix("") / "__init__.py"
    try:
        return path.read_bytes()
    except OSError:
        return b"?"


def digest() -> str:
    """Hash of what the compiled code depends on: the kernel sources, this file, numba, numpy, Python, CPU."""
    h = hashlib.sha1()
    for name in (*KERNEL_MODULES, __name__):
        h.update(name.encode())
        h.update(_file_bytes(name))
    h.update(_file_bytes("numba._version"))
    h.update(_file_bytes("numpy.version"))
    h.update(sys.version.encode())
    h.update(_cpu_name().encode())
    return h.hexdigest()[:16]


def _cpu_name() -> str:
    """The CPU model line of /proc/cpuinfo (the module is built for this CPU's instruction set)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith(("model name", "Processor", "cpu model")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return os.uname().machine


def native_dir() -> Path:
    """Directory of the ahead-of-time module for the current digest."""
    base = os.environ.get("COMPACTOR_NATIVE_DIR")
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        base = str(Path(xdg) / "compactor_ros")
    return Path(base) / f"native-{digest()}"


def _load_native() -> Any:
    """The extension module if built for the current digest, else None (never raises)."""
    try:
        folder = native_dir()
        files = sorted(folder.glob(f"{MODULE_NAME}.*.so")) if folder.is_dir() else []
        if not files:
            return None
        loader = importlib.machinery.ExtensionFileLoader(MODULE_NAME, str(files[0]))
        spec = importlib.util.spec_from_file_location(MODULE_NAME, files[0], loader=loader)
        if spec is None:
            return None
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
        return module
    except Exception:  # a broken or foreign file: the JIT is always there
        return None


def _forced_jit() -> bool:
    return os.environ.get("COMPACTOR_NATIVE", "1").strip().lower() in ("0", "jit", "no", "false", "off")


def mode() -> str:
    """``"native"`` (ahead-of-time module in use) or ``"jit"``; decided once, at the first kernel."""
    if "mode" not in _STATE:
        module = None
        if not _forced_jit():
            module = _load_native()
        _STATE["module"] = module
        _STATE["mode"] = "native" if module is not None else "jit"
    return str(_STATE["mode"])


def available() -> bool:
    """True when compiled kernels are cheap to call in this process (native module, or numba loaded)."""
    return mode() == "native" or "numba" in sys.modules


class NativeKernel:
    """A kernel from the ahead-of-time module.

    Called from Python it runs the compiled function. Used inside a caller's own ``numba.njit`` function
    (an element law in a user's integrator, say) it is, through numba's ``_numba_type_`` protocol, the
    JIT dispatcher of the same source, compiled on that first use (uncached: its callees are resolved the
    same way, so it is always the current source).
    """

    def __init__(self, compiled: Callable[..., Any], f: Callable[..., Any], options: dict[str, Any]) -> None:
        self._compiled = compiled
        self.py_func = f
        self._options = {k: v for k, v in options.items() if k != "cache"}
        self._jit: Any = None
        functools.update_wrapper(self, f)

    def __call__(self, *args: Any) -> Any:
        return self._compiled(*args)

    @property
    def _numba_type_(self) -> Any:
        if self._jit is None:
            import numba

            self._jit = numba.njit(**self._options)(self.py_func)
        return self._jit._numba_type_

    def __repr__(self) -> str:
        return f"<compiled kernel {self.__module__}.{self.__qualname__}>"


def njit(fn: Callable[..., Any] | None = None, **options: Any) -> Any:
    """``numba.njit(**options)`` or, when the ahead-of-time module is in use, a :class:`NativeKernel`."""

    def decorate(f: Callable[..., Any]) -> Any:
        key = f"{f.__module__}.{f.__qualname__}"
        if mode() == "native":
            compiled = getattr(_STATE["module"], _export_name(key), None)
            if compiled is None:
                raise ImportError(
                    f"compactor_ros: the compiled kernels in {native_dir()} lack {key} (a broken build); "
                    f"delete that directory or rebuild with 'python -m compactor_ros._native build'"
                )
            kernel = NativeKernel(compiled, f, options)
            _REGISTRY[key] = (f, options, kernel)
            return kernel
        import numba

        dispatcher = numba.njit(**options)(f)
        _REGISTRY[key] = (f, options, dispatcher)
        return dispatcher

    return decorate if fn is None else decorate(fn)


# ---- build ---------------------------------------------------------------------------------------------


def _exercise() -> None:
    """Call every kernel the way the package does: each model × seat (fused and per-step), the rigs,
    the controller per step, the element laws' Python wrappers, the compiled comfort loop."""
    import numpy as np

    from compactor_ros.comfort import dsp
    from compactor_ros.config import load_config
    from compactor_ros.control import make_controller
    from compactor_ros.control.actuator import SemiActiveDamper
    from compactor_ros.control.fuzzy import FuzzyGainScheduler
    from compactor_ros.model.plant import Plant
    from compactor_ros.model.rig import floor_sine
    from compactor_ros.sim import simulate

    for model in ("1d", "2d", "3d"):
        for seat in ("passive", "nss", "sac", "sac+nss"):
            cfg = load_config(None, {"run.model": model, "run.seat": seat, "run.duration_s": 1.0,
                                     "run.warmup_s": 0.0})
            simulate(cfg)  # whole-run kernels (open loop, or the fused closed loop)
            plant = Plant(cfg)  # the per-step path of the node graph
            ctrl = make_controller(cfg)
            m = plant.reset()
            for _ in range(3):
                m = plant.step(ctrl.update(m.t, m.e, m.ec, m.seat_vel) if ctrl is not None else 0.0)
            plant.step_into(0.0, np.zeros(8))
            plant.run_open(plant.k + 3)
    for rig in ("sine", "sweep"):
        simulate(load_config(None, {"run.model": "1d", "rig.kind": rig, "run.duration_s": 1.0,
                                    "run.warmup_s": 0.0}))
    FuzzyGainScheduler(0.02, 0.2).gains(0.01, -0.02)
    floor_sine(0.1, 1.0, 2.0)
    SemiActiveDamper(300.0, 1500.0, 0.002).apply(100.0, 0.1, 0.001)
    SemiActiveDamper(300.0, 1500.0).apply(100.0, 0.1, 0.001)
    dsp._compiled_exp_smooth()(np.ones(8), 0.5, 0.5)


def build(verbose: bool = False) -> Path:
    """Compile every kernel ahead of time into :func:`native_dir`; returns the module's path.

    Runs in a fresh process (:func:`main`): numba must not be imported yet and its cache must be empty
    for the calls of :func:`_exercise` to record every signature.
    """
    import shutil
    import tempfile

    if "numba" in sys.modules or _REGISTRY:
        raise RuntimeError("build() must run in a fresh process: python -m compactor_ros._native build")
    _STATE["mode"] = "jit"
    _STATE["module"] = None
    target = native_dir()
    try:  # fail before the compile, not after it
        _mkdir(target.parent)
    except OSError as exc:
        raise RuntimeError(f"cannot create {target.parent}: {exc.strerror}") from None
    with tempfile.TemporaryDirectory(prefix="compactor-native-") as tmp:
        os.environ["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba-cache")  # cold: every callee records its types
        import importlib

        for name in KERNEL_MODULES:
            importlib.import_module(name)
        _exercise()
        import warnings

        with warnings.catch_warnings():  # pending deprecation since numba 0.57; documented in architecture.md
            warnings.simplefilter("ignore")
            from numba.pycc import CC

        cc = CC(MODULE_NAME, source_module=__name__)
        cc.output_dir = str(Path(tmp) / "out")
        cc.target_cpu = "host"  # the JIT's instruction set: the same code, the same floats
        cc.verbose = verbose
        missing = []
        for key, (f, _options, dispatcher) in sorted(_REGISTRY.items()):
            sigs = list(dispatcher.nopython_signatures)
            if len(sigs) != 1:
                missing.append(f"{key} ({len(sigs)} signatures)")
                continue
            cc.export(_export_name(key), sigs[0])(f)
        if missing:
            raise RuntimeError("kernels without exactly one signature after the exercise: "
                               + ", ".join(missing))
        cc.compile()
        built = sorted(Path(cc.output_dir).glob(f"{MODULE_NAME}.*.so"))
        if not built:
            raise RuntimeError("numba.pycc produced no extension module")
        staging = Path(tempfile.mkdtemp(prefix=target.name + ".", dir=_mkdir(target.parent)))
        shutil.copy2(built[0], staging / built[0].name)
        if target.exists():
            shutil.rmtree(target)
        os.replace(staging, target)
    # keep the newest few builds (other checkouts or branches may share the directory), drop older ones
    others = [d for d in target.parent.glob("native-*") if d.is_dir() and d != target and "." not in d.name]
    builds = sorted(others, key=lambda d: d.stat().st_mtime, reverse=True)  # (a "." is a build in progress)
    for old in builds[KEEP_BUILDS - 1:]:
        shutil.rmtree(old, ignore_errors=True)
    return next(target.glob(f"{MODULE_NAME}.*.so"))


def _mkdir(p: Path) -> Path:
    p.mkdir(parents=True, exist_ok=True)
    return p


def main(argv: list[str] | None = None) -> int:
    """``python -m compactor_ros._native {build,status}``."""
    import argparse
    import time

    parser = argparse.ArgumentParser(prog="python -m compactor_ros._native",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("action", choices=("build", "status"), help="build the module, or say what is in use")
    parser.add_argument("--verbose", action="store_true", help="show the compiler's steps")
    parser.add_argument("--if-stale", action="store_true",
                        help="build only when no module matches the current sources")
    args = parser.parse_args(argv)
    if args.action == "build" and args.if_stale and mode() == "native":
        print(f"compactor_ros._native: up to date ({native_dir()})")
        return 0
    if args.action == "status":
        if mode() == "native":
            print(f"native: {native_dir()}")
        elif _forced_jit():
            print("jit (COMPACTOR_NATIVE forces it)")
        else:
            print(f"jit (no module for these sources at {native_dir()}; build it with "
                  "'python -m compactor_ros._native build')")
        return 0
    t0 = time.perf_counter()
    try:
        path = build(verbose=args.verbose)
    except Exception as exc:  # one line; the JIT keeps working without the module
        print(f"compactor_ros._native: error: build failed: {exc}", file=sys.stderr)
        return 1
    print(f"compactor_ros._native: built {path} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":  # run as the package's module, not as a second copy named __main__
    from compactor_ros import _native

    sys.exit(_native.main())

"""Node processes started the way a user starts them: the installed console scripts, no runner.

Every wait is bounded, every process is stopped by its PID (SIGINT, then SIGKILL), stdout/stderr go to
files that the tests read (no pipe can fill up and stall a node).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

BIN = Path(sys.executable).parent
#: The managed (lifecycle) nodes: started by hand with ``-p autostart:=true`` (README, "Use the nodes
#: yourself"), as a user does; ``autostart=False`` leaves one unconfigured for a lifecycle manager.
MANAGED = ("plant", "controller", "metrics", "recorder")


def with_autostart(args: list[str]) -> list[str]:
    """``args`` with ``-p autostart:=true`` among the ROS arguments (unless they set autostart)."""
    if any("autostart:=" in a for a in args):
        return list(args)
    if "--ros-args" in args:
        i = args.index("--ros-args") + 1
        return [*args[:i], "-p", "autostart:=true", *args[i:]]
    return [*args, "--ros-args", "-p", "autostart:=true"]


def logs(stderr: dict[str, str], tail: int = 4000) -> str:
    """Each node's stderr (its last ``tail`` characters) under its name: an assertion message that pytest
    shows whole (a dict of long strings is cut short in the middle, where the reason usually is)."""
    return "\n".join(f"----- {n} -----\n{e[-tail:]}" for n, e in stderr.items())


class NodeProc:
    """One node process (console script ``name`` in the venv's bin) with its stderr in a file."""

    def __init__(self, name: str, args: list[str], log_dir: Path, tag: str = "",
                 autostart: bool = True) -> None:
        self.name = tag or name
        self.err_path = log_dir / f"{self.name}.err"
        self.out_path = log_dir / f"{self.name}.out"
        self._err = open(self.err_path, "wb")
        self._out = open(self.out_path, "wb")
        exe = BIN / name
        assert exe.is_file(), f"console script {exe} not installed (pip install -e .)"
        if name in MANAGED and autostart:
            args = with_autostart(args)
        self.proc = subprocess.Popen([str(exe), *args], stdout=self._out, stderr=self._err,
                                     stdin=subprocess.DEVNULL, env=dict(os.environ))

    @property
    def stderr(self) -> str:
        self._err.flush()
        return self.err_path.read_text(errors="replace")

    def wait_for_line(self, needle: str, timeout: float) -> bool:
        """Until ``needle`` appears in stderr (bounded); False if the process ended or time ran out."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if needle in self.stderr:
                return True
            if self.proc.poll() is not None:
                return needle in self.stderr
            time.sleep(0.05)
        return False

    def wait(self, timeout: float) -> int | None:
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, sig)

    def stop(self) -> None:
        """SIGINT by PID, bounded wait, then SIGKILL; close the log files."""
        if self.proc.poll() is None:
            self.signal(signal.SIGINT)
            if self.wait(10.0) is None:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=10.0)
        self._err.close()
        self._out.close()


def wait_until(cond: Callable[[], bool], timeout: float, step: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(step)
    return cond()

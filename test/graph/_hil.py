"""What the real-time graph tests share: ``compactor run --realtime`` started as a user starts it, its end,
and a params file with plant parameters of the test's own."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import yaml

BIN = Path(sys.executable).parent


def run_realtime(tmp_path: Path, ns: str, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([str(BIN / "compactor"), "run", "--realtime", "--model", "1d", "--seat",
                             "sac+nss", "--warmup", "0.5", "--namespace", ns, "--bag", str(tmp_path / "bag"),
                             "--json", "--keep-logs", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ))


def finish(proc: subprocess.Popen[str], timeout: float, stale_ok: bool = False) -> dict:
    """The run's JSON report once it has ended with exit 0 (or, ``stale_ok``, with the documented exit 4 of
    a real-time run whose controller missed the command timeout: a loaded machine can stall a process for
    100 ms; then the report must say how many steps ran without a fresh command and warn COMMAND_STALE)."""
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)
    if stale_ok and proc.returncode == 4:
        rep = json.loads(out)
        assert rep["exit_code"] == 4 and rep["plant"]["steps_without_command"] > 0, err[-3000:]
        assert "COMMAND_STALE" in {w["code"] for w in rep["warnings"]}, rep["warnings"]
        assert "without a fresh command" in err.splitlines()[-1], err[-3000:]
        return rep
    assert proc.returncode == 0, err[-3000:]
    return json.loads(out)


def params_file(tmp: Path, **plant: object) -> Path:
    """config/graph.yaml plus plant parameters."""
    from compactor_ros.cli.run import graph_params_file

    doc = yaml.safe_load(graph_params_file().read_text())
    doc["/**/plant"]["ros__parameters"].update(plant)
    p = tmp / "graph.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p

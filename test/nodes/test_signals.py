"""Every stop of a node started by hand is orderly: documented exit code, no traceback (docs/graph.md,
"Shutdown"). Consumers exit 0 on SIGINT/SIGTERM/SIGHUP; the plant 128 + signal number after an
'interrupted' status, on which its consumers end on their own (metrics with an incomplete summary)."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest
import rclpy

from test.nodes._procs import NodeProc, logs

pytestmark = pytest.mark.graph


def _clean(p: NodeProc) -> None:
    err = p.stderr
    assert "Traceback" not in err and "context is invalid" not in err, err


@pytest.mark.parametrize("node,sig", [("controller", signal.SIGTERM), ("metrics", signal.SIGHUP),
                                      ("recorder", signal.SIGINT)])
def test_consumer_waiting_for_a_plant_stops_with_0(tmp_path: Path, node: str, sig: int) -> None:
    args = ["--ros-args", "-p", f"bag_path:={tmp_path / 'bag'}"] if node == "recorder" else []
    p = NodeProc(node, args, tmp_path)
    try:
        assert p.wait_for_line("/run/config", 60.0), p.stderr
        p.signal(sig)
        assert p.wait(15.0) == 0, p.stderr
        _clean(p)
    finally:
        p.stop()
    if node == "recorder":  # stopped before any run: still a finalised (empty) bag
        assert (tmp_path / "bag" / "metadata.yaml").is_file()


def test_plant_sigterm_mid_run_stops_the_graph_in_order(tmp_path: Path) -> None:
    summary = tmp_path / "metrics.json"
    procs = {"metrics": NodeProc("metrics", ["--ros-args", "-p", f"summary_path:={summary}"], tmp_path),
             "controller": NodeProc("controller", [], tmp_path)}
    try:
        for p in procs.values():
            assert p.wait_for_line("/run/config", 60.0), p.stderr
        procs["plant"] = NodeProc("plant", ["--ros-args", "-p", "model:=1d", "-p", "seat:=sac",
                                            "-p", "duration_s:=120.0", "-p", "warmup_s:=0.0",
                                            "-p", "progress_period:=0.0"], tmp_path)
        assert procs["plant"].wait_for_line("running 1d / sac", 90.0), procs["plant"].stderr
        assert procs["metrics"].wait_for_line("lock-step", 30.0)
        time.sleep(1.5)  # some steps in every consumer (a summary needs samples)
        procs["plant"].signal(signal.SIGTERM)
        codes = {n: p.wait(20.0) for n, p in procs.items()}
        assert codes == {"metrics": 0, "controller": 0, "plant": 143}, logs(
            {n: p.stderr for n, p in procs.items()})
        for p in procs.values():
            _clean(p)
        assert "interrupted by signal 15" in procs["plant"].stderr
        assert "plant was interrupted" in procs["controller"].stderr
    finally:
        for p in procs.values():
            p.stop()
    s = json.loads(summary.read_text())
    assert s["complete"] is False and s["samples"] > 0


def test_plant_sigint_free_running_exits_130(tmp_path: Path) -> None:
    p = NodeProc("plant", ["--ros-args", "-p", "model:=1d", "-p", "duration_s:=120.0", "-p", "warmup_s:=0.0",
                           "-p", "discovery_s:=0.0", "-p", "progress_period:=0.0"], tmp_path)
    try:
        assert p.wait_for_line("running 1d / passive", 60.0), p.stderr
        p.signal(signal.SIGINT)
        assert p.wait(15.0) == 130, p.stderr
        _clean(p)
    finally:
        p.stop()


def test_plant_killed_mid_run_consumers_say_so_and_stop(tmp_path: Path) -> None:
    """SIGKILL of the plant (no last status): each consumer says so on one line within seconds (the plant's
    status liveliness lapses), finalises what it has and exits 1."""
    summary, bag = tmp_path / "metrics.json", tmp_path / "bag"
    procs = {"metrics": NodeProc("metrics", ["--ros-args", "-p", f"summary_path:={summary}"], tmp_path),
             "controller": NodeProc("controller", [], tmp_path),
             "recorder": NodeProc("recorder", ["--ros-args", "-p", f"bag_path:={bag}"], tmp_path)}
    try:
        for p in procs.values():
            assert p.wait_for_line("/run/config", 60.0), p.stderr
        procs["plant"] = plant = NodeProc("plant", [
            "--ros-args", "-p", "model:=1d", "-p", "seat:=sac", "-p", "duration_s:=120.0",
            "-p", "warmup_s:=0.0", "-p", "progress_period:=0.0"], tmp_path)
        assert plant.wait_for_line("running 1d / sac", 90.0), plant.stderr
        assert procs["metrics"].wait_for_line("lock-step", 30.0)
        time.sleep(1.5)  # some steps in every consumer (a summary needs samples)
        plant.signal(signal.SIGKILL)
        t_kill = time.monotonic()
        codes = {n: p.wait(30.0) for n, p in procs.items()}
        took = time.monotonic() - t_kill
        err = logs({n: p.stderr for n, p in procs.items()})
        assert codes == {"metrics": 1, "controller": 1, "recorder": 1, "plant": -signal.SIGKILL}, logs(err)
        for n, p in procs.items():
            if n == "plant":
                continue
            _clean(p)
            gone = [ln for ln in p.stderr.splitlines() if "the plant is gone" in ln]
            assert len(gone) == 1, p.stderr
    finally:
        for p in procs.values():
            p.stop()
    assert json.loads(summary.read_text())["complete"] is False
    assert (bag / "metadata.yaml").is_file()
    assert took < 20.0  # the liveliness lease, not DDS's participant lease (about 20 s), told them


@pytest.mark.parametrize("node", ["controller", "metrics", "recorder"])
def test_a_stopped_node_leaves_the_graph_at_once(ctx, tmp_path: Path, node: str) -> None:
    """A node process that has exited is gone from every other process's graph within a second or two, not
    after its DDS lease (about 20 s): a node started meanwhile under the same name (the next run) must not
    be taken for it, nor its get_state service answered by nobody."""
    name = f"leaver_{node}"
    args = ["--ros-args", "-r", f"__node:={name}"]
    if node == "recorder":
        args += ["-p", f"bag_path:={tmp_path / 'bag'}"]
    watcher = ctx.add(rclpy.create_node("watcher", context=ctx.context))

    def here() -> bool:
        return (name, "/") in watcher.get_node_names_and_namespaces()

    p = NodeProc(node, args, tmp_path)
    try:
        assert p.wait_for_line("/run/config", 60.0), p.stderr
        assert ctx.spin_until(here, 10.0), "the node never appeared"
        p.signal(signal.SIGINT)
        assert p.wait(15.0) == 0, p.stderr
        t0 = time.monotonic()
        assert ctx.spin_until(lambda: not here(), 5.0), "still in the graph 5 s after its exit"
        assert time.monotonic() - t0 < 5.0
    finally:
        p.stop()

"""The metrics node's own findings in its final summary and /metrics message (docs/validity.md, docs/graph.md
"Findings"), in-process on hand-made lock-step samples: a run interrupted at a known step (RUN_INTERRUPTED
with that stop time and the planned end; the final message stamped at the last sample, not the planned
end), a run with one stamp missing from both streams (SAMPLES_LOST, 1 sample), and a plant that says
'finished' and leaves before its last samples arrived (counted lost, never a wait for ever)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from rclpy.parameter import Parameter

from compactor_ros.bag.cdr import ImuCdr
from compactor_ros.config import load_config
from compactor_ros.nodes import _convert as cv
from compactor_ros.nodes.metrics_node import MetricsNode
from test.nodes.test_controller_metrics_nodes import Bench

OV = ["run.duration_s=12.0", "run.warmup_s=0.2"]
N_W, N_R = 200, 12_000


def _setup(ctx, tmp_path: Path):
    summary = tmp_path / "summary.json"
    node = ctx.add(MetricsNode(context=ctx.context, parameter_overrides=[
        Parameter("overrides", value=OV), Parameter("summary_path", value=str(summary))]))
    b = ctx.add(Bench(ctx.context))
    assert ctx.spin_until(lambda: b.seat.get_subscription_count() >= 1
                          and b.floor.get_subscription_count() >= 1
                          and b.status.get_subscription_count() >= 1 and "metrics" in b.acks, 5.0)
    return node, b, summary


def _feed(ctx, b, upto: int, skip: int = -1) -> None:
    """Samples k = 0 .. upto−1 (a 1.7 Hz sine plus noise, m/s², gravity added as REP-145), pacing on the
    node's acks; stamp ``skip`` left out of both streams."""
    g = load_config(None, OV).gravity
    rng = np.random.default_rng(5)
    si, fi = ImuCdr("seat"), ImuCdr("cab_floor")
    for k in range(upto):
        if k == skip:
            continue
        z = 0.8 * np.sin(2 * np.pi * 1.7 * k / 1000.0) + 0.3 * rng.normal()
        b.floor.publish(fi.encode(k * 1_000_000, 1.2 * z + g))
        b.seat.publish(si.encode(k * 1_000_000, z + g))
        if k % 200 == 199:
            assert ctx.spin_until(lambda k=k: b.acks.get("metrics", -1) >= (k - 300) * 1_000_000, 5.0)


def _final(ctx, b):
    assert ctx.spin_until(lambda: any(m.status[0].name == "metrics/final" for m in b.metrics), 5.0)
    (m,) = [m for m in b.metrics if m.status[0].name == "metrics/final"]
    return cv.stamp_ns(m.header.stamp), cv.diagnostic_values(m)[2]


def test_interrupted_run_says_where_it_stopped(ctx, tmp_path: Path) -> None:
    node, b, summary = _setup(ctx, tmp_path)
    stop = 7_000  # the plant stops at step 7000: samples 0 .. 6999 were published
    _feed(ctx, b, stop)
    assert ctx.spin_until(lambda: node.acc.samples == stop - N_W, 5.0)  # every sample in
    b.status.publish(cv.diagnostic_array(stop * 1_000_000, "plant", {"state": "interrupted", "step": stop},
                                         message="interrupted"))
    assert ctx.spin_until(lambda: summary.exists(), 5.0)
    s = json.loads(summary.read_text())
    assert s["complete"] is False and s["samples"] == stop - N_W
    (f,) = [w for w in s["warnings"] if w["code"] == "RUN_INTERRUPTED"]
    assert f["source"] == "metrics" and f["severity"] == "warning"
    assert f["stopped_at_s"] == 7.0 and f["planned_end_s"] == (N_W + N_R - 1) / 1000.0
    assert f["value"] == 7.0 - N_W / 1000.0 and "the plant was interrupted at t = 7.000 s" in f["message"]
    t_pub, kv = _final(ctx, b)
    assert t_pub == (stop - 1) * 1_000_000  # the last sample evaluated, not the planned end (12.199 s)
    assert "RUN_INTERRUPTED" in kv["findings"].split(",")
    assert [w["code"] for w in json.loads(kv["warnings"])] == [w["code"] for w in s["warnings"]]


def test_lost_sample_is_a_finding(ctx, tmp_path: Path) -> None:
    node, b, summary = _setup(ctx, tmp_path)
    _feed(ctx, b, N_W + N_R, skip=5_000)
    final = (N_W + N_R - 1) * 1_000_000
    assert ctx.spin_until(lambda: b.acks.get("metrics") == final - 1, 5.0)
    b.status.publish(cv.diagnostic_array(final, "plant", {"state": "finished"}, message="finished"))
    assert ctx.spin_until(lambda: summary.exists(), 5.0)
    s = json.loads(summary.read_text())
    assert s["lost_samples"] == 1 and s["complete"] is False and s["samples"] == N_R - 1
    (f,) = [w for w in s["warnings"] if w["code"] == "SAMPLES_LOST"]
    assert f["value"] == 1 and f["source"] == "metrics" and "1 of 12000" in f["message"]
    assert not [w for w in s["warnings"] if w["code"] == "RUN_INTERRUPTED"]  # it ran to its end
    t_pub, kv = _final(ctx, b)
    assert t_pub == final and "SAMPLES_LOST" in kv["findings"].split(",")
    del node


def test_plant_leaving_without_its_last_samples(ctx, tmp_path: Path) -> None:
    """A plant that did not pace on this node may exit before its last samples were delivered: once it has
    left after its 'finished' status, nothing more can come. The missing tail is counted lost and the
    summary made (SAMPLES_LOST), the node ends; it does not wait for samples that cannot arrive."""
    node, b, summary = _setup(ctx, tmp_path)
    tail = 7
    _feed(ctx, b, N_W + N_R - tail)
    final = (N_W + N_R - 1) * 1_000_000
    b.status.publish(cv.diagnostic_array(final, "plant", {"state": "finished"}, message="finished"))
    ctx.spin_for(1.5)  # the plant is still there: its samples may still come, so none is counted yet
    assert not summary.exists() and not node.done and node.lost_samples == 0
    b.destroy_publisher(b.status)  # the plant leaves
    assert ctx.spin_until(lambda: summary.exists() and node.done, 5.0)
    s = json.loads(summary.read_text())
    assert s["lost_samples"] == tail and s["samples"] == N_R - tail and s["complete"] is False
    (f,) = [w for w in s["warnings"] if w["code"] == "SAMPLES_LOST"]
    assert f["value"] == tail and f"{tail} of {N_R}" in f["message"]
    # the final ack: a plant still waiting for it is released
    assert ctx.spin_until(lambda: b.acks.get("metrics") == final, 5.0), b.acks


def test_a_run_with_nothing_to_evaluate_is_a_failure_not_a_summary(ctx, tmp_path: Path, capfd) -> None:
    """No sample of the run reached the node (the plant paced on it not, its data went elsewhere): at the
    run's finish there is nothing to evaluate. No summary, no number, and the node's exit code 1 with one
    line saying why (before, exit 0 and a warning only)."""
    node, b, summary = _setup(ctx, tmp_path)
    final = (N_W + N_R - 1) * 1_000_000
    b.status.publish(cv.diagnostic_array(final, "plant", {"state": "finished"}, message="finished"))
    ctx.spin_for(0.3)
    b.destroy_publisher(b.status)
    assert ctx.spin_until(lambda: node.done, 8.0)
    assert node.exit_code == 1 and node.summary is None and not summary.exists()
    err = capfd.readouterr().err
    assert "metrics: error: the run finished and nothing on /seat/imu could be evaluated" in err, err

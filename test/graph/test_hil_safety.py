"""A safe real-time loop (docs/hil.md, "A safe loop"): the real-time plant against a user's controller that
this test starts itself (test/graph/_hil_controller.py, a plain rclpy node) and then breaks on purpose.

1. ``compactor run --realtime --controller external``, the controller killed with SIGKILL (by PID) mid-run:
   the seat signal in the bag equals an in-process simulation that applies the controller's force except on
   the steps the plant calls stale (zero force there); the last stale interval, from the kill to the end,
   starts more than ``command_timeout_ms`` after the last command the controller sent (its stamp in the bag)
   and within the timeout plus one step, the plant's own lateness and transport after the kill; exit 4 and a
   last line saying how many steps ran stale and why; COMMAND_STALE in the JSON warnings.
2. A controller that takes 5 ms per sample: a fresh command on at most 1/5 of the steps (it cannot publish
   more often), COMMAND_FRESH_LOW; the sensor-to-actuation latency from the command stamp is at least the
   5 ms plus the arrival age of the same step (the arrival age understates it); ``--strict`` exits 5.
3. By hand (``plant -p realtime:=true``) with a controller that does not echo the stamp, killed mid-run: the
   plant exits 4 with the same last line, and says the latency is unknown.

Wall-clock bounds have generous margins (a loaded, shared 2-core machine).
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from test.graph._hil import params_file as _params_file
from test.graph._hil import run_realtime as _run
from test.nodes._procs import NodeProc, wait_until

pytestmark = pytest.mark.graph

HELPER = Path(__file__).with_name("_hil_controller.py")
TIMEOUT_MS = 50.0  # the plant's default command_timeout_ms (nodes/_params.py)
DT_NS = 1_000_000


class _Controller:
    """The test's own controller process (constant force, stamps echoed unless told otherwise)."""

    def __init__(self, tmp: Path, ns: str, force: float, *args: str) -> None:
        self.ready = tmp / "ctl.ready"
        self.log = open(tmp / "ctl.log", "wb")
        self.proc = subprocess.Popen([sys.executable, str(HELPER), "--namespace", ns, "--force", str(force),
                                      "--ready-file", str(self.ready), *args],
                                     stdout=self.log, stderr=self.log, stdin=subprocess.DEVNULL,
                                     env=dict(os.environ))

    def wait_ready(self, timeout: float = 90.0) -> None:
        assert wait_until(lambda: self.ready.exists() or self.proc.poll() is not None, timeout), \
            "the controller never answered"
        assert self.proc.poll() is None, (self.log.name, Path(self.log.name).read_text())

    def kill(self) -> int:
        """SIGKILL by PID; the system time [ns] just before."""
        t = time.time_ns()
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=10)
        return t

    def close(self) -> None:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=10)
        self.log.close()


def _communicate(proc: subprocess.Popen[str], timeout: float) -> tuple[str, str]:
    try:
        return proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)


def _run_with(tmp: Path, ns: str, force: float, run_args: list[str], ctl_args: tuple[str, ...] = (),
              during: Any = None) -> tuple[int, str, str, Any]:
    """``compactor run --realtime`` (run_args) against the test's own controller (``force``, ctl_args);
    ``during(controller)`` runs meanwhile (e.g. kills it) and its result is returned. Returns the run's exit
    code, stdout, stderr and that result; the controller is always stopped."""
    proc = _run(tmp, ns, *run_args)
    ctl = _Controller(tmp, ns, force, *ctl_args)
    try:
        got = during(ctl) if during is not None else None
        out, err = _communicate(proc, 120.0)
    finally:
        ctl.close()
    return int(proc.returncode), out, err, got


def _seat_in_process(cfg, n_warmup: int, n: int, j: int, stale: list[tuple[int, int]],
                     force: float) -> np.ndarray:
    """The real-time plant's stepping in process: zero force before step j (no command yet), ``force`` from
    there, zero force (the safe state) on the stale steps [a, b) of each interval."""
    from compactor_ros.model.plant import Plant

    u = np.where(np.arange(n) >= j, force, 0.0)
    for a, b in stale:
        u[a:b] = 0.0
    plant = Plant(cfg)
    m = plant.reset()
    for _ in range(n_warmup):
        m = plant.step(0.0)
    out = np.empty(n)
    for k in range(n):
        out[k] = m.seat_acc
        if k < n - 1:
            m = plant.step(float(u[k]))
    return out


def _stamps(imu) -> np.ndarray:
    return imu.stamp0_ns + np.round(np.asarray(imu.t) * 1e9).astype(np.int64)


def _command_stamps(bag: Path, name: str) -> np.ndarray:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for conn, _t, raw in r.messages(connections=[c for c in r.connections if c.topic == name]):
            st = r.deserialize(raw, conn.msgtype).header.stamp
            out.append(st.sec * 1_000_000_000 + st.nanosec)
    return np.array(out, dtype=np.int64)


def test_killed_controller_zero_force_within_the_timeout(tmp_path: Path) -> None:
    from compactor_ros.bag.reader import read_imu
    from compactor_ros.config import load_config

    force, duration = -5.3, 4.0
    ns = f"/hilk_{os.getpid()}"

    def kill_mid_run(ctl: _Controller) -> int:
        ctl.wait_ready()
        time.sleep(1.0)
        return ctl.kill()

    code, out, err, t_kill = _run_with(tmp_path, ns, force, ["--duration", str(duration), "--controller",
                                                            "external"], during=kill_mid_run)
    assert code == 4, err[-3000:]
    rep = json.loads(out)
    pl = rep["plant"]
    n, j = pl["steps"], pl["steps_without_command"]
    # the stale intervals (steps); the last one, from the kill on, runs to the end (a loaded machine may
    # have stalled the controller past the timeout before: such an episode is counted and listed too)
    stale = [(round(a / 1e-3), round(b / 1e-3)) for a, b in pl["stale_intervals_s"]]
    assert 1 <= pl["stale_episodes"] == len(stale) <= 20, pl["stale_intervals_s"]
    s = stale[-1][0]
    assert stale[-1][1] == n and pl["stale_steps"] == sum(b - a for a, b in stale)
    assert pl["longest_stale_ms"] == pytest.approx((n - s) * DT_NS / 1e6)
    assert pl["applied_command_min_n"] == pl["applied_command_max_n"] == force
    # the last line: how many steps and why, exit code 4
    last = err.strip().splitlines()[-1]
    m = re.match(r"compactor run: (\d+) of (\d+) steps ran without a fresh command on (\S+) within 50 ms "
                 r"\(zero force applied, the safe state\)", last)
    assert m, last
    got = (int(m.group(1)), int(m.group(2)), m.group(3))
    assert got == (pl["stale_steps"], n, f"{ns}/seat/command"), last
    assert "exit code 4" in last
    codes = [w["code"] for w in rep["warnings"]]
    assert "COMMAND_STALE" in codes and rep["valid"] is False and rep["exit_code"] == 4
    # the seat signal: the controller's force up to step s, zero force from s (the in-process truth)
    cfg = load_config(None, ["run.model=1d", "run.seat=sac+nss", f"run.duration_s={duration}",
                             "run.warmup_s=0.5"])
    imu = read_imu(tmp_path / "bag", f"{ns}/seat/imu")
    seat = np.asarray(imu.az) - float(cfg.gravity)
    assert seat.size == n
    np.testing.assert_allclose(seat, _seat_in_process(cfg, pl["n_warmup"], n, j, stale, force), rtol=0,
                               atol=1e-9)
    # when: step s began more than the timeout after the last command was sent (its stamp, the answered
    # sample's, is before its arrival) and within the timeout + one step + the plant's lateness + transport
    stamps = _stamps(imu)
    sent = _command_stamps(tmp_path / "bag", f"{ns}/seat/command")
    assert sent.size > 0 and sent.max() < t_kill < stamps[s]
    assert (stamps[s] - sent.max()) / 1e6 > TIMEOUT_MS - 0.1
    delay_ms = (stamps[s] - t_kill) / 1e6
    assert delay_ms <= TIMEOUT_MS + 1.0 + pl["period_jitter_max_ms"] + 25.0, delay_ms
    print(f"\nforce to zero {delay_ms:.1f} ms after the SIGKILL (timeout {TIMEOUT_MS:g} ms, plant lateness "
          f"max {pl['period_jitter_max_ms']:.1f} ms); {n - s} stale steps of {n}")


def test_slow_controller_fresh_fraction_low_and_latency_from_the_stamp(tmp_path: Path) -> None:
    sleep_ms, duration = 5.0, 3.0
    ns = f"/hils_{os.getpid()}"
    # a long timeout: what is tested here is freshness, not a stall of the loaded machine
    params = _params_file(tmp_path, command_timeout_ms=2000.0)
    run = ["--duration", str(duration), "--controller", "external", "--strict", "--params-file", str(params)]
    slow = ("--sleep-ms", str(sleep_ms), "--ready-after", "1")
    code, out, err, _ = _run_with(tmp_path, ns, 10.0, run, slow)
    rep = json.loads(out)
    pl = rep["plant"]
    assert code == 5, err[-3000:]  # --strict: exit 0 but a finding
    assert pl["stale_steps"] == 0 and pl["exit_code"] == 0 and pl["command_timeout_ms"] == 2000.0
    # one command per sleep at most: fresh on no more than 1/5 of the steps
    n = pl["steps"]
    assert pl["fresh_steps"] <= n * DT_NS / (sleep_ms * 1e6) + 1
    fresh = [w for w in rep["warnings"] if w["code"] == "COMMAND_FRESH_LOW"]
    assert len(fresh) == 1 and fresh[0]["value"] == pytest.approx(100 * pl["fresh_fraction"])
    assert fresh[0]["severity"] == "warning" and fresh[0]["limit"] == 50.0
    # every applied command answers a sample at least 5 ms older than its arrival: latency >= age + 5 ms,
    # step by step, so for the medians too
    assert pl["command_latency_unknown_steps"] == 0
    assert pl["command_latency_p50_ms"] >= pl["command_age_p50_ms"] + sleep_ms - 0.1
    last = err.strip().splitlines()[-1]
    assert "--strict: " in last and "COMMAND_FRESH_LOW" in last
    print(f"\nslow controller ({sleep_ms:g} ms per sample): fresh on {100 * pl['fresh_fraction']:.1f} % of "
          f"the steps; latency p50 {pl['command_latency_p50_ms']:.2f} ms, arrival age p50 "
          f"{pl['command_age_p50_ms']:.2f} ms")


def test_by_hand_plant_exits_4_and_says_latency_unknown(tmp_path: Path) -> None:
    ns = f"/hilh_{os.getpid()}"
    summary = tmp_path / "plant.json"
    ctl = _Controller(tmp_path, ns, 7.5, "--zero-stamp")
    plant = NodeProc("plant", ["--ros-args", "-r", f"__ns:={ns}", "-p", "model:=1d", "-p", "seat:=sac+nss",
                               "-p", "duration_s:=3.0", "-p", "warmup_s:=0.5", "-p", "realtime:=true",
                               "-p", "discovery_s:=1.0", "-p", "start_timeout:=60.0",
                               "-p", f"summary_path:={summary}"], tmp_path)
    try:
        ctl.wait_ready()
        time.sleep(0.8)
        ctl.kill()
        code = plant.wait(90.0)
        err = plant.stderr
    finally:
        plant.stop()
        ctl.close()
    assert code == 4, err[-3000:]
    s = json.loads(summary.read_text())
    assert s["exit_code"] == 4 and s["stale_steps"] > 0 and s["first_stale_step"] > 0
    assert s["stale_intervals_s"][-1][1] == pytest.approx(3.0)  # stale from the kill to the end
    assert s["fallback_reason"].startswith(f"{s['stale_steps']} of {s['steps']} steps ran without a fresh "
                                           f"command on {ns}/seat/command within 50 ms")
    # the last line is the reason; each transition logged once, with the time (the last one: the kill)
    last = err.strip().splitlines()[-1]
    assert s["fallback_reason"] in last and last.endswith("exit code 4")
    eps = s["stale_episodes"]
    assert err.count("command stale at t = ") == min(eps, 5)
    assert err.count("command back at") == min(eps - 1, 5)
    assert err.rindex("command stale at t = ") > err.rfind("command back at")
    # stamps not echoed: the latency is not known, said so (no number)
    assert s["command_latency_p50_ms"] is None and s["command_latency_samples"] == 0
    assert s["command_latency_unknown_steps"] == s["steps_with_command"] > 0
    assert s["warnings"][0]["code"] == "COMMAND_STALE" and s["valid"] is False


def test_a_controller_sending_nan_gets_the_safe_state(tmp_path: Path) -> None:
    """A user's controller that answers every sample with NaN (a bug in its law): no command is applied, the
    seat gets zero force (the safe state) on every step, and the run says why: exit 4, COMMAND_STALE, the
    count of non-finite commands in the summary and in the last line. Before, the model integrated the NaN
    and the plant died with 'the state became non-finite (integration diverged)'."""
    ns = f"/hiln_{os.getpid()}"
    code, out, err, _ = _run_with(tmp_path, ns, math.nan, ["--duration", "2", "--controller", "external"],
                                  ("--ready-after", "1"))
    assert code == 4, err[-3000:]
    rep = json.loads(out)
    pl = rep["plant"]
    assert pl["nonfinite_commands"] > 0 and pl["applied_command_min_n"] is None  # none ever applied
    assert pl["steps_without_command"] == pl["steps"] and pl["commands_received"] == 0
    assert "COMMAND_STALE" in [w["code"] for w in rep["warnings"]] and rep["valid"] is False
    assert "non-finite" in err.strip().splitlines()[-1] and "integration diverged" not in err

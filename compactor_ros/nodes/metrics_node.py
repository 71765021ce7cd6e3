"""metrics: the streaming ISO 2631-1 evaluator (``comfort.ComfortAccumulator``) on /seat/imu + /cab_floor/imu.

Seat and floor samples are paired by ``header.stamp`` (never ``now()``), gravity is subtracted (REP-145,
spec/ros2.md §10) and warm-up stamps are ignored (docs/architecture.md), so the filter starts from rest at
the first recorded sample exactly as ``compactor analyze`` does on the bag. Running a_w, VDV, MTVV and crest
factor go out on /metrics (diagnostic_msgs/DiagnosticArray, keys with units) every ``publish_period`` of
sim time; when the plant's 'finished' status arrives and every sample is in, the final summary is published,
logged as JSON and written to ``summary_path``.

Real sensors (issue 7): each IMU stream goes through a ``sensing.SensorMonitor`` (NaN/Inf, out-of-order or
repeated stamps, saturated or stuck values; in wall-clock mode also a stale stream). A fault episode is
logged once when it starts and once when it ends; its samples are marked invalid and left out of every
metric (``ComfortAccumulator.add(..., valid=False)``: the filter is fed the last valid input, T counts valid
samples only). The final summary reports the excluded intervals and seconds and carries a warning.
``resample_hz`` 0 (lock-step, sim time): samples paired by stamp on the exchange grid, as above.
``resample_hz`` > 0 (wall-clock mode, real sensors at any rate with jittered stamps): both streams are
resampled by their stamps onto that rate (``sensing.MetricsInputs``) and evaluated from the first sample;
stale checks run on the steady clock; the summary is final at the plant's 'finished' status or shutdown.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from compactor_ros.nodes import CpuMeter, _qos, spin_main
from compactor_ros.nodes import _convert as cv
from compactor_ros.nodes._params import declare, load_node_config, timing
from compactor_ros.nodes._typecheck import TopicTypeGuard

__all__ = ["RUNNING_KEYS", "MetricsNode", "main"]

#: Running values published on /metrics: snapshot key → (KeyValue key with unit).
RUNNING_KEYS = {
    "a_w": "a_w [m/s^2]",
    "vdv": "vdv [m/s^1.75]",
    "mtvv": "mtvv [m/s^2]",
    "crest_factor": "crest_factor [-]",
    "running_rms": "running_rms [m/s^2]",
    "a_rms": "a_rms [m/s^2]",
    "seat_value": "seat_value [%]",
    "samples": "samples [-]",
    "duration_s": "duration [s]",
}


class MetricsNode(cv.ImuCallbacks, Node):
    """Streaming comfort evaluation of the recorded interval; see the module docstring."""

    def __init__(self, accumulator: Any = None, **kwargs: Any) -> None:
        super().__init__("metrics", **kwargs)
        v = declare(self, "metrics")
        self.executor_kind = v["executor"]
        self.cfg = load_node_config(v)
        self.timing = timing(self.cfg)
        self.g = float(self.cfg.gravity)
        self.resample_hz = float(v["resample_hz"])
        self.wall = self.resample_hz > 0
        fs = self.resample_hz if self.wall else 1e9 / self.timing.dt_ns
        if accumulator is None:
            from compactor_ros.comfort import ComfortAccumulator

            accumulator = ComfortAccumulator(fs, cfg=self.cfg, with_floor=True)
        self.acc = accumulator
        self.fs = fs
        self.summary_path = v["summary_path"]
        self._period_ns = round(float(v["publish_period"]) * 1e9)
        self._next_pub = self.timing.first_ns + self._period_ns
        self._ack_every_ns = int(v["ack_every"]) * self.timing.dt_ns
        self._seat: dict[int, float] = {}
        self._floor: dict[int, float] = {}
        self._next = self.timing.first_ns  # next stamp to evaluate
        self._last_seat = cv.ACK_NONE_NS
        self._last_floor = cv.ACK_NONE_NS
        self._acked = cv.ACK_NONE_NS
        self._finished_status = False
        self.summary: dict[str, Any] | None = None
        self.cpu = CpuMeter()
        self.seat_topic = v["topics.seat_imu"]
        imu = cv.MSG_CLASSES["sensor_msgs/msg/Imu"]
        fast = bool(v["fast_cdr"])
        da = "diagnostic_msgs/msg/DiagnosticArray"
        seat = self.create_subscription(imu, v["topics.seat_imu"],
                                        self._on_seat_raw if fast else self._on_seat,
                                        _qos.topic_qos("seat_imu"), raw=fast)
        floor = self.create_subscription(imu, v["topics.floor_imu"],
                                         self._on_floor_raw if fast else self._on_floor,
                                         _qos.topic_qos("floor_imu"), raw=fast)
        status = self.create_subscription(cv.MSG_CLASSES[da], v["topics.status"], self._on_status,
                                          _qos.topic_qos("status"))
        subs = [(seat, "sensor_msgs/msg/Imu"), (floor, "sensor_msgs/msg/Imu"), (status, da)]
        self.exit_code = 0
        self._type_guard = TopicTypeGuard(self, subs)  # a wrong -r remapping: one error line, exit 2
        self._init_inputs(seat.topic_name, floor.topic_name)
        self.pub = self.create_publisher(cv.MSG_CLASSES["diagnostic_msgs/msg/DiagnosticArray"],
                                         v["topics.metrics"], _qos.topic_qos("metrics"))
        self._ack_pub = self.create_publisher(cv.MSG_CLASSES["std_msgs/msg/Header"], v["topics.ack"],
                                              _qos.ACK_QOS)
        self._ack(cv.ACK_NONE_NS)

    # --- sensor supervision (issue 7) ----------------------------------------------------------------
    def _init_inputs(self, seat: str, floor: str) -> None:
        from compactor_ros.sensing import MetricsInputs, MonitorLimits

        lim = MonitorLimits.from_config(self.cfg)
        self.inputs = MetricsInputs(lim, self.g, self.resample_hz if self.wall else None, names=(seat, floor))
        self.mon_seat, self.mon_floor = self.inputs.monitors
        self.fault_log: list[str] = []
        self._wall_first: float | None = None
        self._wall_last: float | None = None
        self._wall_next_pub = -math.inf
        if self.wall:
            self._rx = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(lim.stale_after_s / 5.0, self._tick, clock=self._rx)

    def _now(self) -> float:
        return self._rx.now().nanoseconds / 1e9

    def _tick(self) -> None:
        if self._wall_first is not None:  # stale only once data has started
            self._log(self.inputs.tick(self._now()))
            self.inputs.pop_events()

    def _log(self, events: Any) -> None:
        """One line per fault episode start (warning: the interval is excluded) and end (info)."""
        for ev in events:
            if ev is None:
                continue
            self.fault_log.append(ev.message)
            if ev.is_fault:  # separate call sites: rclpy keys a logger's severity by call site
                self.get_logger().warning(ev.message)
            else:
                self.get_logger().info(ev.message)

    def _wall_samples(self, out: list[tuple[float, float, float, bool]]) -> None:
        self._log(self.inputs.pop_events())
        for t, a_s, a_f, ok in out:
            if self._wall_first is None:
                self._wall_first = t
                self._wall_next_pub = t + self._period_ns / 1e9
            self._wall_last = t
            self.acc.add(a_s, floor=a_f, valid=ok)
            if t >= self._wall_next_pub:
                self._publish_running(round(t * 1e9))
                self._wall_next_pub += self._period_ns / 1e9

    # --- inputs ------------------------------------------------------------------------------------
    def _seat_sample(self, t: int, z: float) -> None:
        if self.wall:
            self._wall_samples(self.inputs.seat(t / 1e9, z, self._now()))
            return
        self._last_seat = max(self._last_seat, t)
        self._lockstep_sample(t, z, self.mon_seat, self._seat)

    def _floor_sample(self, t: int, z: float) -> None:
        if self.wall:
            self._wall_samples(self.inputs.floor(t / 1e9, z, self._now()))
            return
        self._last_floor = max(self._last_floor, t)
        self._lockstep_sample(t, z, self.mon_floor, self._floor)

    def _lockstep_sample(self, t: int, z: float, monitor: Any, store: dict[int, Any]) -> None:
        """Supervise one lock-step sample and queue it (gravity removed) for pairing by stamp."""
        if t >= self.timing.first_ns:  # warm-up stamps are never evaluated, so never supervised either
            ok, ev = monitor.feed(t / 1e9, z)  # lock-step: receive time = stamp
            if ev is not None:
                self._log((ev,))
            if t >= self._next:
                store[t] = (z - self.g, ok)  # REP-145: gravity included
        self._advance()

    def _on_status(self, msg: Any) -> None:
        _name, state, _values = cv.diagnostic_values(msg)
        if state == "running":
            self.cpu.start()
        if state == "finished":
            self._finished_status = True
            if self.wall:
                if self.summary is None:
                    self._finalise(complete=True)
                return
            self._advance()

    # --- evaluation --------------------------------------------------------------------------------
    def _advance(self) -> None:
        tm = self.timing
        dt = tm.dt_ns
        seat, floor = self._seat, self._floor
        while self._next <= tm.last_ns and self._next in seat and self._next in floor:
            t = self._next
            a_s, ok_s = seat.pop(t)
            a_f, ok_f = floor.pop(t)
            # a fault interval of either stream is left out of every metric (issue 7)
            self.acc.add(a_s, floor=a_f, valid=ok_s and ok_f)
            self._next = t + dt
            if self._next >= self._next_pub:
                self._publish_running(t)
                self._next_pub += self._period_ns
        if self._next > tm.last_ns:  # every recorded sample evaluated
            if self.summary is None and self._finished_status:
                self._finalise(complete=True)
            done = tm.final_ns if self._finished_status else tm.final_ns - 1
        else:
            done = min(self._last_seat, self._last_floor, self._next - dt)
        if done != self._acked and (done >= tm.final_ns - 1 or done - self._acked >= self._ack_every_ns):
            self._ack(done)

    def _publish_running(self, t_ns: int) -> None:
        snap = self.acc.snapshot()
        values = {label: snap.get(key) for key, label in RUNNING_KEYS.items()}
        values["t [s]"] = t_ns / 1e9
        self.pub.publish(cv.diagnostic_array(t_ns, "metrics/running", values, message="running",
                                             hardware_id=self.seat_topic))

    def _finalise(self, complete: bool) -> None:
        tm = self.timing
        n = int(getattr(self.acc, "samples", 0))
        if n < 2:
            self.get_logger().warning(f"only {n} samples evaluated; no summary")
            return
        res = self.acc.result().to_dict()
        n_all = n + int(getattr(self.acc, "excluded_samples", 0))
        if self.wall:
            first, last = self._wall_first, self._wall_last
        else:
            first, last = tm.first_ns / 1e9, (tm.first_ns + (n_all - 1) * tm.dt_ns) / 1e9
        summary = {
            "complete": complete,
            "mode": f"wall-clock, resampled at {self.resample_hz:g} Hz" if self.wall else "lock-step",
            "topic": self.seat_topic,
            "samples": n,
            "fs_hz": self.fs,
            "t_first_s": first,
            "t_last_s": last,
            "expected_samples": None if self.wall else tm.n_record,
            "excluded_intervals": [[a, b] for a, b in self.inputs.intervals()],
            "fault_episodes": sum(len(m.episodes) for m in self.inputs.monitors),
            "sensor_faults": {m.name: [ep.to_dict() for ep in m.episodes] for m in self.inputs.monitors},
            "config_digest": self.cfg.digest(),
            "model": str(self.cfg.run.model),
            "seat": str(self.cfg.run.seat),
            "seed": int(self.cfg.run.seed),
        }
        summary.update(res)
        if res.get("warning"):
            self.get_logger().warning("metrics: " + res["warning"] + "; intervals [s] "
                                      + json.dumps(summary["excluded_intervals"]))
        self.summary = summary
        self.pub.publish(cv.diagnostic_array(
            tm.final_ns, "metrics/final",
            {k: v for k, v in summary.items() if isinstance(v, (int, float, str, bool)) or v is None},
            message="final" if complete else "final (incomplete run)", hardware_id=self.seat_topic))
        text = json.dumps(summary, default=_json_default, sort_keys=True)
        self.get_logger().info("comfort summary: " + text)
        self.get_logger().info(self.cpu.report(tm.n_total))
        if self.summary_path:
            p = Path(self.summary_path)
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_name(p.name + ".tmp")
            tmp.write_text(text + "\n")
            os.replace(tmp, p)

    def _ack(self, t_ns: int) -> None:
        self._acked = t_ns
        self._ack_pub.publish(cv.ack_msg(self.get_name(), t_ns))

    def finish(self) -> None:
        """On shutdown: an interrupted run still gets a (marked incomplete) summary of what arrived."""
        if self.summary is None and not getattr(self, "exit_code", 0):
            try:
                self._finalise(complete=False)
            except Exception as exc:  # shutting down: log, never raise from here
                self.get_logger().warning(f"no summary at shutdown: {exc}")


def _json_default(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "tolist"):
        return v.tolist()
    return str(v)


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``metrics``."""
    return spin_main(MetricsNode, args, "metrics")


if __name__ == "__main__":
    sys.exit(main())

"""metrics: the streaming ISO 2631-1 evaluator (``comfort.ComfortAccumulator``) on /seat/imu + /cab_floor/imu.

Lock-step (a plant drives the run): seat and floor samples are paired by ``header.stamp`` (never ``now()``),
gravity is subtracted (REP-145) and warm-up stamps are ignored, so the filter starts from rest at the first
recorded sample exactly as ``compactor analyze`` does on the bag. Running a_w, VDV, MTVV and crest factor go
out on /metrics (diagnostic_msgs/DiagnosticArray, keys with units) every ``publish_period`` of data time;
when the plant's 'finished' status arrives and every sample is in, the final summary is published, logged
as JSON and written to ``summary_path``, and the node ends (``exit_on_finish``).

Which mode: given ``config_path``/``overrides`` the node is in lock-step (``resample_hz`` > 0: wall-clock
mode on that configuration). Given none, it waits: the plant's configuration on ``topics.config`` makes it
lock-step on the plant's scenario; a publisher on the seat topic with no plant in the graph makes it live.

Live (a real seat IMU, docs/sensors.md): sensor-data QoS (best effort; reliable drivers match too), samples
resampled by their stamps onto ``resample_hz`` (0: the mean stamp rate of the first 0.5 s), the floor IMU
optional (without one SEAT is not evaluated), stale checks on the steady clock. The summary (labelled with
the topic actually subscribed, no model/seat labels) is made at SIGINT/SIGTERM/SIGHUP, on the ``~/summary``
service (std_srvs/srv/Trigger; the JSON is the response message) and at a plant's finish.

Sensor faults (``sensing.SensorMonitor`` per stream): a fault episode is logged once when it starts and once
when it ends; its samples are left out of every metric (``ComfortAccumulator.add(..., valid=False)``). The
final summary reports the excluded intervals and seconds and carries a warning.

Findings (docs/validity.md): the final summary's ``warnings`` are the evaluation's
(``ComfortResult.to_dict``) merged with the node's own — SAMPLES_LOST when lock-step samples were lost on the
way, RUN_INTERRUPTED when the run ended before its planned end (the plant interrupted or gone, a stop signal,
a graph conflict: where it stopped and the planned end, on the run's clock). The /metrics final message
carries them too (``warnings`` as JSON text, ``findings`` the codes). An incomplete lock-step summary is
stamped with its last evaluated sample, not the planned end, so a bag of an interrupted run ends where the run
stopped.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from std_msgs.msg import String

from compactor_ros.catalogue import METRIC_UNITS
from compactor_ros.jsonutil import json_safe
from compactor_ros.nodes import CpuMeter, _qos, error_line, spin_main, stop_signal
from compactor_ros.nodes import _convert as cv
from compactor_ros.nodes._identity import CONFLICT_EXIT, OneWriterGuard, RunBinding, check_not_late
from compactor_ros.nodes._lifecycle import ManagedNode, declare_autostart
from compactor_ros.nodes._params import declare, load_node_config, timing
from compactor_ros.nodes._scenario import (
    config_from_text,
    explicit,
    realtime_from_text,
    run_from_text,
)
from compactor_ros.nodes._typecheck import TopicTypeGuard
from compactor_ros.nodes._watch import PlantWatch
from compactor_ros.sensing.timing import interrupted_finding
from compactor_ros.validity import Finding, finding, findings_from, gate, merge

__all__ = ["RUNNING_KEYS", "MetricsNode", "main"]

#: Running values published on /metrics: snapshot key → (KeyValue key with unit).
RUNNING_KEYS = {
    **{k: f"{k} [{METRIC_UNITS[k]}]"
       for k in ("a_w", "vdv", "mtvv", "crest_factor", "running_rms", "a_rms", "seat_value")},
    "samples": "samples [-]",
    "duration_s": "duration [s]",
}

#: Live mode: seat stamps buffered before the rate (and whether a floor IMU exists) is settled [s].
LIVE_PROBE_S = 0.5
#: Lock-step: how long after the plant's 'finished' status the last samples are waited for while the plant
#: stays (it leaves within its ack_timeout; once it has left they are counted lost at once) [s].
TAIL_WAIT_S = 30.0


class MetricsNode(cv.ImuCallbacks, ManagedNode):
    """Streaming comfort evaluation (lock-step or live); see the module docstring.

    A managed node (nodes/_lifecycle.py): configure takes the configuration, creates the endpoints and the
    evaluator (or, given none, decides between the plant's scenario and a live sensor); activate: a
    lock-step node must not join a run already under way (nodes/_identity.py ``check_not_late``); a
    real-time run may be joined (the summary says from when). Data are evaluated from configure on.
    """

    def __init__(self, accumulator: Any = None, **kwargs: Any) -> None:
        super().__init__("metrics", **kwargs)
        v = declare(self, "metrics")
        self.params = v
        self.autostart_param = declare_autostart(self)
        self.executor_kind = v["executor"]
        # the run this node evaluates (nodes/_identity.py): bound by the configuration or the first status
        self.binding = RunBinding(self, self.resolve_topic_name(v["topics.status"]))
        self._conflict: str | None = None
        self._accumulator = accumulator
        self.summary: dict[str, Any] | None = None
        self.mode: str | None = None  # lockstep | wall | live
        self.exit_code = 0
        self.done = False
        self._ever_active = False
        self.joined_late: dict[str, Any] | None = None  # a real-time run joined while running

    def _activate(self) -> None:
        if self.mode in (None, "lockstep") and not self.realtime_plant:
            check_not_late(self, self.binding, self._status_sub.topic_name)  # a real-time run: accepted
        self._ever_active = True

    def _note_status(self, state: str, values: dict[str, str]) -> None:
        """A real-time run that was already running when this node first saw it (its first status is
        'running', not 'configured'): accepted — it paces on nobody — said once and in the summary."""
        if (self._last_status is None and state == "running" and values.get("realtime") == "True"
                and self.joined_late is None):
            self.joined_late = {"run_step_when_joined": values.get("step"),
                                "run_elapsed_s_when_joined": values.get("wall_s")}
            self.get_logger().warning("joined a real-time run already under way: the summary covers the "
                                      "samples from here on (complete: false, joined_late)")
        self._last_status = (state, values)

    def _release(self) -> None:
        for t in list(self.timers):
            self.destroy_timer(t)
        for sub in list(self.subscriptions):
            self.destroy_subscription(sub)

    def _configure(self) -> None:
        v = self.params
        # the ack publisher first: a plant discovers this node by it while it still waits for a mode
        self._ack_pub = self.create_publisher(cv.MSG_CLASSES["std_msgs/msg/Header"], v["topics.ack"],
                                              _qos.ACK_QOS)
        self.cfg = load_node_config(v)
        self.timing = timing(self.cfg)
        self.resample_hz = float(v["resample_hz"])
        self.summary_path = v["summary_path"]
        self.exit_on_finish = bool(v["exit_on_finish"])
        self.realtime_plant = False  # the plant runs on the wall clock (docs/hil.md)
        self._last_status: tuple[str, dict[str, str]] | None = None
        self.cpu = CpuMeter()
        self.fault_log: list[str] = []
        self._finished_status = False
        self._ended_by: str | None = None  # why the run ended before its planned end (RUN_INTERRUPTED)
        self._stopped_step: int | None = None  # the plant's step at its 'interrupted' status
        self._tail_timer: Any = None  # after 'finished': waiting for the last samples (_wait_tail)
        self._tail_since = 0.0
        self._tail_gone_ticks = 0
        da = "diagnostic_msgs/msg/DiagnosticArray"
        self._watch = PlantWatch(self, v["topics.status"], self._on_status, self._plant_gone)
        self._status_sub = self._watch.sub
        # one plant (and one writer per sensor) where this node reads; inputs added once subscribed
        self._guard = OneWriterGuard(self, [(self._status_sub.topic_name, 0, 1, "plant")],
                                     self._on_conflict, known=lambda: self.binding.known)
        self.seat_topic = self.resolve_topic_name(v["topics.seat_imu"])
        self.floor_topic = self.resolve_topic_name(v["topics.floor_imu"])
        self.pub = self.create_publisher(cv.MSG_CLASSES[da], v["topics.metrics"], _qos.topic_qos("metrics"))
        from std_srvs.srv import Trigger

        self.create_service(Trigger, "~/summary", self._on_trigger)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._steady = steady
        self._pending_config: str | None = None
        self._config_sub = None
        self._probe: list[tuple[int, int, float, float]] = []  # live: (stream, t_ns, z, rx) before setup
        self._no_plant_since: float | None = None
        if explicit(v):
            self._setup("wall" if self.resample_hz > 0 else "lockstep")
        else:
            self._config_sub = self.create_subscription(String, v["topics.config"], self._on_config,
                                                        _qos.CONFIG_QOS)
            self._decide_timer = self.create_timer(0.1, self._decide, clock=steady)
            self.get_logger().info(f"no config_path/overrides: lock-step with a plant's configuration on "
                                   f"{self._config_sub.topic_name}, or live on {self.seat_topic}")

    # --- which mode ----------------------------------------------------------------------------------
    def _on_config(self, msg: Any) -> None:
        self._pending_config = msg.data

    def _decide(self) -> None:
        if self.mode is not None:
            self._decide_timer.cancel()
            return
        if self._pending_config is not None:
            reason = self.binding.bind(run_from_text(self._pending_config))
            if reason is not None:
                self._report_conflict(reason)
                return
            self.cfg = config_from_text(self._pending_config, self.cfg)
            if realtime_from_text(self._pending_config):
                # a real-time plant (docs/hil.md): wall-clock stamps on sensor-data QoS, resampled at the
                # exchange rate unless resample_hz says otherwise
                self.realtime_plant = True
                if self.resample_hz <= 0:
                    self.resample_hz = 1.0 / float(self.cfg.run.dt_exchange)
            self.timing = timing(self.cfg)
            self._setup("wall" if self.resample_hz > 0 else "lockstep")
            return
        plant = self._config_sub is not None and self._config_sub.get_publisher_count() > 0
        sensor = self.count_publishers(self.seat_topic) > 0
        now = self._steady.now().nanoseconds / 1e9
        if plant or not sensor:
            self._no_plant_since = None
        elif self._no_plant_since is None:
            self._no_plant_since = now
        elif now - self._no_plant_since >= 0.5:  # a sensor, and no plant for 0.5 s: a real seat IMU
            self._setup("live")

    def _setup(self, mode: str) -> None:
        """Create the sensor subscriptions (QoS by mode) and, except in live mode, the evaluator."""
        v = self.params
        self.mode = mode
        self.wall = mode != "lockstep"
        self.live = mode == "live"
        if self._config_sub is not None:
            self.destroy_subscription(self._config_sub)
            self._config_sub = None
        self.g = float(self.cfg.gravity)
        self._period_ns = round(float(v["publish_period"]) * 1e9)
        self._next_pub = self.timing.first_ns + self._period_ns
        self._ack_every_ns = int(v["ack_every"]) * self.timing.dt_ns
        self._seat: dict[int, tuple[float, bool]] = {}
        self._floor: dict[int, tuple[float, bool]] = {}
        self._next = self.timing.first_ns  # next stamp to evaluate
        self._last_seat = cv.ACK_NONE_NS
        self._last_floor = cv.ACK_NONE_NS
        self._acked = cv.ACK_NONE_NS
        self.lost_samples = 0
        self._wall_first: float | None = None
        self._wall_last: float | None = None
        self._wall_next_pub = -math.inf
        self.acc: Any = None
        self.inputs: Any = None
        lockstep_qos = not self.live and not self.realtime_plant  # a real-time plant: sensor-data QoS
        self.sensor_qos = _qos.sensor_reliability(str(v["sensor_qos"]), lockstep_qos)
        imu = cv.MSG_CLASSES["sensor_msgs/msg/Imu"]
        q = self.sensor_qos
        if mode == "lockstep" and v["step_source"] == "batch":
            # the plant's batched step feed: the same Imu bytes, one delivery per batch (nodes/_lockstep.py)
            from compactor_ros.nodes._lockstep import BATCH_MSGTYPE, subscribe_steps

            batch = subscribe_steps(self, v["topics.steps"], {"seat_imu": self._on_seat,
                                                              "floor_imu": self._on_floor})
            subs = [(batch, BATCH_MSGTYPE), (self._status_sub, "diagnostic_msgs/msg/DiagnosticArray")]
            self._guard.add(batch.topic_name, 0, 1, "plant")
        else:
            seat = self.create_subscription(imu, v["topics.seat_imu"],
                                            self._on_seat,
                                            _qos.topic_qos("seat_imu", reliability=q), raw=True)
            floor = self.create_subscription(imu, v["topics.floor_imu"],
                                             self._on_floor,
                                             _qos.topic_qos("floor_imu", reliability=q), raw=True)
            self.seat_topic, self.floor_topic = seat.topic_name, floor.topic_name  # after remapping
            subs = [(seat, "sensor_msgs/msg/Imu"), (floor, "sensor_msgs/msg/Imu"),
                    (self._status_sub, "diagnostic_msgs/msg/DiagnosticArray")]
            self._guard.add(seat.topic_name, 0, 1, "sensor writer")
            self._guard.add(floor.topic_name, 0, 1, "sensor writer")
        self._type_guard = TopicTypeGuard(self, subs)  # a wrong -r remapping: one error line, exit 2
        from compactor_ros.sensing import MonitorLimits

        self._limits = MonitorLimits.from_config(self.cfg)
        if self.wall:
            self._rx = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(self._limits.stale_after_s / 5.0, self._tick, clock=self._rx)
        if self.wall and not self.realtime_plant:
            # no lock-step progress to report: a plant must neither wait for nor pace on this node (a
            # real-time plant waits for its readiness ack below, and paces on nobody)
            self.destroy_publisher(self._ack_pub)
            self._ack_pub = None
        if not self.live:
            self._build(self.resample_hz if self.wall else None, True)
            self._ack(cv.ACK_NONE_NS)  # ready
            what = (f"wall-clock mode at {self.resample_hz:g} Hz" if self.wall else
                    f"lock-step, {self.timing.n_record} samples from t = {self.timing.first_ns / 1e9:g} s")
        else:
            what = "live: rate and floor IMU settled from the first 0.5 s of data"
        self.get_logger().info(f"metrics on {self.seat_topic} + {self.floor_topic} ({q}), {what}")

    def _build(self, rate_hz: float | None, with_floor: bool) -> None:
        from compactor_ros.comfort import ComfortAccumulator
        from compactor_ros.sensing import MetricsInputs

        self.fs = rate_hz if rate_hz is not None else 1e9 / self.timing.dt_ns
        self.with_floor = with_floor
        acc = self._accumulator
        if acc is None:
            acc = ComfortAccumulator(self.fs, cfg=self.cfg, with_floor=with_floor)
        self.acc = acc
        self.inputs = MetricsInputs(self._limits, self.g, rate_hz,
                                    names=(self.seat_topic, self.floor_topic if with_floor else None))
        self.mon_seat = self.inputs.monitors[0]
        self.mon_floor = self.inputs.monitors[1] if with_floor else None

    def _live_probe(self, stream: int, t_ns: int, z: float) -> None:
        """Live mode, before the evaluator exists: buffer, then settle rate and floor, then replay."""
        self._probe.append((stream, t_ns, z, self._now()))
        seat = [t for s, t, *_ in self._probe if s == 0]
        if len(seat) < 3 or (seat[-1] - seat[0]) / 1e9 < LIVE_PROBE_S:
            return
        rate = self.resample_hz
        how = "resample_hz"
        if rate <= 0:
            rate = float(round(stamp_rate(seat)))
            how = "the rate of the first stamps"
        with_floor = any(s == 1 for s, *_ in self._probe)
        self._build(rate, with_floor)
        self.live_rate_source = how
        self.get_logger().info(f"live: {self.seat_topic} resampled at {rate:g} Hz ({how}); "
                               + (f"floor IMU {self.floor_topic}" if with_floor else
                                  f"no floor IMU on {self.floor_topic}: seat only, SEAT not evaluated"))
        self._warn_inputs(seat, [z for s, _t, z, _rx in self._probe if s == 0])
        probe, self._probe = self._probe, []
        for s, t, zz, rx in probe:
            out = self.inputs.seat(t / 1e9, zz, rx) if s == 0 else self.inputs.floor(t / 1e9, zz, rx)
            self._wall_samples(out)

    def _warn_inputs(self, seat_ns: list[int], seat_z: list[float]) -> None:
        """What the first samples of a live IMU already show, said at once rather than only in the final
        summary: stamps on a clock coarser than the samples (each repeat is a sensor fault, its samples
        excluded), values in g or with gravity removed against REP-145 (ACC_UNIT, GRAVITY_MEAN)."""
        from compactor_ros.comfort.checks import mean_findings
        from compactor_ros.measure import STAMP_INVALID_FRACTION  # the offline STAMP_ORDER threshold

        repeats = sum(1 for a, b in itertools.pairwise(seat_ns) if b <= a)
        if repeats > STAMP_INVALID_FRACTION * len(seat_ns):
            self.get_logger().warning(
                f"{self.seat_topic}: {repeats} of the first {len(seat_ns)} stamps repeat or go back: a stamp "
                "clock coarser than the sample interval (or two publishers on the topic)? Every such sample "
                "is a sensor fault and excluded, and the rate is read from the distinct stamps only")
        finite = [z for z in seat_z if math.isfinite(z)]
        for f in mean_findings(statistics.fmean(finite) - self.g, self.g, self.seat_topic) if finite else ():
            self.get_logger().warning(f"{f.code}: {f.message} (the first {LIVE_PROBE_S:g} s; the summary "
                                      "will withhold the verdicts)")

    # --- sensor supervision ----------------------------------------------------------------------------
    def _now(self) -> float:
        return self._rx.now().nanoseconds / 1e9

    def _tick(self) -> None:
        if self._wall_first is not None and self.inputs is not None and not self._finished_status:
            self._log(self.inputs.tick(self._now()))  # stale only once data has started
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
        floor = self.with_floor
        for t, a_s, a_f, ok in out:
            if self._wall_first is None:
                self._wall_first = t
                self._wall_next_pub = t + self._period_ns / 1e9
            self._wall_last = t
            self.acc.add(a_s, floor=a_f if floor else None, valid=ok)
            if t >= self._wall_next_pub:
                self._publish_running(round(t * 1e9))
                self._wall_next_pub += self._period_ns / 1e9

    # --- inputs ------------------------------------------------------------------------------------
    def _seat_sample(self, t: int, z: float) -> None:
        if self.wall:
            if self.inputs is None:
                self._live_probe(0, t, z)
                return
            self._wall_samples(self.inputs.seat(t / 1e9, z, self._now()))
            return
        self._last_seat = max(self._last_seat, t)
        self._lockstep_sample(t, z, self.mon_seat, self._seat)

    def _floor_sample(self, t: int, z: float) -> None:
        if self.wall:
            if self.inputs is None:
                self._live_probe(1, t, z)
                return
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

    def _on_conflict(self, reason: str) -> None:
        """Another graph's data could reach this node (the line is printed): a summary marked incomplete
        with the reason, exit code 3."""
        if self._conflict is not None:
            return
        self._conflict = reason
        self._ended_by = self._ended_by or "ended by a graph conflict"
        self._finished_status = True
        if self.mode is not None and self.summary is None:
            self._finalise(complete=False)
        self.exit_code, self.done = CONFLICT_EXIT, True

    def _report_conflict(self, reason: str) -> None:
        if self._conflict is None:
            print(error_line(self.get_name(), reason), file=sys.stderr, flush=True)
            self._on_conflict(reason)

    def _on_status(self, msg: Any) -> None:
        _name, state, values = cv.diagnostic_values(msg)
        reason = self.binding.status(values, state, self.mode in (None, "lockstep"), self._ever_active,
                                     paced=self._ack_pub is not None)
        if reason is not None:
            self._report_conflict(reason)
            return
        self._note_status(state, values)
        if state == "running":
            self.cpu.start()
        if state in ("interrupted", "finished"):
            self._watch.active = False
        if self.mode is None:
            return
        if state == "interrupted" and not self._finished_status:
            self._finished_status = True
            self._ended_by = "the plant was interrupted"
            try:
                self._stopped_step = int(values.get("step", ""))
            except ValueError:
                self._stopped_step = None
            self.get_logger().warning("the plant was interrupted; final summary of what arrived")
            self._finalise(complete=False)
            self.done = self.exit_on_finish
        if state == "finished":
            self._finished_status = True
            if self.wall:
                if self.summary is None:
                    self._final_of_run()
                self.done = self.exit_on_finish
                return
            self._advance()
            if self.summary is None and self._tail_timer is None:  # the last samples not in yet
                self._tail_since = time.monotonic()
                self._tail_timer = self.create_timer(0.5, self._wait_tail, clock=self._steady)

    def _wait_tail(self) -> None:
        """After the 'finished' status, the last samples still missing: they come while the plant is there
        (reliable QoS). Once it has left (seen on two ticks) or after ``TAIL_WAIT_S``, nothing more can
        come: the missing samples are counted lost (SAMPLES_LOST) and the summary made, never a wait for
        ever (a plant that did not pace on this node need not wait for its delivery before it exits)."""
        if self.summary is not None or self.done:
            self._tail_timer.cancel()
            return
        gone = self._status_sub.get_publisher_count() == 0
        self._tail_gone_ticks = self._tail_gone_ticks + 1 if gone else 0
        if self._tail_gone_ticks < 2 and time.monotonic() - self._tail_since < TAIL_WAIT_S:
            return
        self._tail_timer.cancel()
        tm = self.timing
        missing = sum(1 for t in range(self._next, tm.last_ns + 1, tm.dt_ns)
                      if t not in self._seat or t not in self._floor)
        why = "the plant has left" if gone else f"none came for {TAIL_WAIT_S:g} s"
        self.get_logger().warning(f"{missing} samples of the run's end never arrived ({why}): counted in "
                                  "lost_samples")
        self._last_seat = self._last_floor = tm.final_ns + tm.dt_ns  # both streams are over
        self._advance()

    def _plant_gone(self, reason: str) -> None:
        if self._finished_status or self.mode is None or self._conflict is not None:
            return
        self.get_logger().error(f"the plant is gone before its run finished ({reason}); final summary of "
                                "what arrived, stopping")
        self._finished_status = True
        self._ended_by = "the plant vanished"
        self._finalise(complete=False)
        self.exit_code, self.done = 1, True

    def _on_trigger(self, _request: Any, response: Any) -> Any:
        """~/summary (std_srvs/Trigger): the summary so far (also written to summary_path)."""
        s = self._finalise(complete=False, final=False) if self.summary is None else self.summary
        response.success = s is not None
        response.message = summary_json(s) if s else "no samples yet"
        return response

    # --- evaluation --------------------------------------------------------------------------------
    def _advance(self) -> None:
        tm = self.timing
        dt = tm.dt_ns
        seat, floor = self._seat, self._floor
        while self._next <= tm.last_ns:
            t = self._next
            if t in seat and t in floor:
                a_s, ok_s = seat.pop(t)
                a_f, ok_f = floor.pop(t)
                # a fault interval of either stream is left out of every metric
                self.acc.add(a_s, floor=a_f, valid=ok_s and ok_f)
            elif min(self._last_seat, self._last_floor) > t:
                # both streams are past t (each is delivered in order): this sample was lost on the way
                # (a reader queue overflowed); counted, never waited for
                seat.pop(t, None)
                floor.pop(t, None)
                self.lost_samples += 1
                if self.lost_samples == 1:
                    self.get_logger().warning(f"sample t = {t / 1e9:.3f} s lost (seat or floor); counted "
                                              "in lost_samples")
            else:
                break
            self._next = t + dt
            if self._next >= self._next_pub:
                self._publish_running(t)
                self._next_pub += self._period_ns
        if self._next > tm.last_ns:  # every recorded sample evaluated
            if self.summary is None and self._finished_status:
                self._final_of_run()
                self.done = self.exit_on_finish
            done = tm.final_ns if self._finished_status else tm.final_ns - 1
        else:
            done = min(self._last_seat, self._last_floor, self._next - dt)
        if done != self._acked and (done >= tm.final_ns - 1 or done - self._acked >= self._ack_every_ns):
            self._ack(done)

    def _final_of_run(self) -> None:
        """The summary at the run's finish; a run that ended with nothing to evaluate (every sample lost or
        excluded as a fault, or none arrived) is this node's failure, exit 1, not a quiet success."""
        if self._finalise(complete=True) is None and self.exit_code == 0:
            self.exit_code = 1
            print(error_line(self.get_name(), f"the run finished and nothing on {self.seat_topic} could be "
                             "evaluated (no samples, or all lost or excluded as sensor faults): no summary"),
                  file=sys.stderr, flush=True)

    def _publish_running(self, t_ns: int) -> None:
        snap = self.acc.snapshot()
        values = {label: snap.get(key) for key, label in RUNNING_KEYS.items()}
        values["t [s]"] = t_ns / 1e9
        self.pub.publish(cv.diagnostic_array(t_ns, "metrics/running", values, message="running",
                                             hardware_id=self.seat_topic))

    def _finalise(self, complete: bool, final: bool = True) -> dict[str, Any] | None:
        """Build, log, publish and write the summary (``final`` False: an on-request snapshot)."""
        tm = self.timing
        n = int(getattr(self.acc, "samples", 0)) if self.acc is not None else 0
        if n < 2:
            if final:
                self.get_logger().warning(f"only {n} samples evaluated on {self.seat_topic}; no summary")
            return None
        res = self.acc.result().to_dict()
        n_all = n + int(getattr(self.acc, "excluded_samples", 0))
        if self.wall:
            first, last = self._wall_first, self._wall_last
        else:
            first, last = tm.first_ns / 1e9, (tm.first_ns + (n_all + self.lost_samples - 1) * tm.dt_ns) / 1e9
        if self.live:
            mode = (f"live, resampled at {self.fs:g} Hz ({self.live_rate_source})"
                    + ("" if self.with_floor else ", seat IMU only (no floor: SEAT not evaluated)"))
        elif self.wall:
            mode = f"wall-clock, resampled at {self.resample_hz:g} Hz"
        else:
            mode = "lock-step"
        if not self.wall and self.lost_samples:
            complete = False  # a lost sample is a gap in the record
        if self.joined_late is not None:
            complete = False  # a real-time run joined while running: its start is not in the record
        summary: dict[str, Any] = {
            "complete": complete,
            "conflict": self._conflict,
            "run_id": self.binding.run.run_id if self.binding.run is not None else None,
            "final": final,
            "mode": mode,
            "topic": self.seat_topic,
            "floor_topic": self.floor_topic if self.with_floor else None,
            "samples": n,
            "fs_hz": self.fs,
            "t_first_s": first,
            "t_last_s": last,
            "expected_samples": None if self.wall else tm.n_record,
            "lost_samples": None if self.wall else self.lost_samples,
            "excluded_intervals": [[a, b] for a, b in self.inputs.intervals()],
            "fault_episodes": sum(len(m.episodes) for m in self.inputs.monitors),
            "sensor_faults": {m.name: [ep.to_dict() for ep in m.episodes] for m in self.inputs.monitors},
            "joined_late": self.joined_late,
        }
        if not self.live:  # a simulated run: what was simulated
            summary.update({"config_digest": self.cfg.digest(), "model": str(self.cfg.run.model),
                            "seat": str(self.cfg.run.seat), "seed": int(self.cfg.run.seed)})
        summary.update(res)
        # the evaluation's findings and the node's own (docs/validity.md); the verdicts gated on all of them
        found = merge(findings_from(res.get("warnings") or ()), self._findings(first, last) if final else ())
        gate(summary, found)
        if final and res.get("warning"):
            self.get_logger().warning("metrics: " + res["warning"] + "; intervals [s] "
                                      + json.dumps(summary["excluded_intervals"]))
        if final:
            self.summary = summary
        # on the run's clock up to where it stopped: a lock-step summary of the whole run at the planned end,
        # an incomplete one at its last evaluated sample (docs/graph.md, "Bag metadata")
        if self.wall:
            t_pub = round(float(last or 0.0) * 1e9)
        else:
            t_pub = tm.final_ns if complete else round(float(last) * 1e9)
        if self.context.ok():
            values = {k: v for k, v in summary.items() if isinstance(v, (int, float, str, bool)) or v is None}
            values["warnings"] = json.dumps(json_safe(summary["warnings"]), allow_nan=False)
            values["findings"] = ",".join(f.code for f in found)
            self.pub.publish(cv.diagnostic_array(
                t_pub, "metrics/final" if final else "metrics/summary", values,
                message=("final" if complete else "final (incomplete run)") if final else "on request",
                hardware_id=self.seat_topic))
        for f in found if final else ():
            self.get_logger().warning("metrics: " + f.line())
        text = summary_json(summary)
        self.get_logger().info(("comfort summary: " if final else "comfort summary (on request): ") + text)
        if final and not self.live:
            self.get_logger().info(self.cpu.report(tm.n_total))
        if self.summary_path:
            p = Path(self.summary_path)
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_name(p.name + ".tmp")
            tmp.write_text(text + "\n")
            os.replace(tmp, p)
            if final:
                self.get_logger().info(f"summary written to {p}")
        return summary

    def _findings(self, first: float | None, last: float | None) -> list[Finding]:
        """The node's own findings for the final summary: SAMPLES_LOST (lock-step) and RUN_INTERRUPTED
        (the run ended before its planned end: where, on the run's clock, and the planned end)."""
        tm = self.timing
        dt = tm.dt_ns / 1e9
        out: list[Finding] = []
        if not self.wall and self.lost_samples:
            out.append(finding(
                "SAMPLES_LOST", f"{self.lost_samples} of {tm.n_record} lock-step samples of "
                f"{self.seat_topic} or its floor were lost on the way (a reader queue overflowed, or the "
                "plant left before they were delivered): the record has gaps",
                value=float(self.lost_samples), limit=0.0, unit="samples", source="metrics",
                clause="docs/graph.md, QoS"))
        if self._ended_by is None or self.live or first is None or last is None:
            return out
        if self.wall:  # a real-time plant: wall-clock stamps from the first sample on
            planned_last = first + (tm.n_record - 1) * dt
            stop = last
        else:
            planned_last = tm.last_ns / 1e9
            stop = self._stopped_step * dt if self._stopped_step is not None else last
        if stop < planned_last:
            out.append(interrupted_finding(self._ended_by, stop, first, planned_last, "metrics"))
        return out

    def _ack(self, t_ns: int) -> None:
        self._acked = t_ns
        if self._ack_pub is not None:
            self._ack_pub.publish(cv.ack_msg(self.binding.ack_frame(), t_ns))

    def finish(self) -> None:
        """On a stop signal (the context is still valid): the summary of what arrived; in lock-step it is
        marked incomplete unless the run had finished."""
        if self.summary is None and self.mode is not None and self.exit_code not in (2, CONFLICT_EXIT):
            if not self.live:
                sig = stop_signal()
                self._ended_by = self._ended_by or (f"stopped by {signal.Signals(sig).name}" if sig else
                                                    "stopped")
            self._finalise(complete=self.live and self.acc is not None)


def stamp_rate(stamps_ns: Sequence[int]) -> float:
    """Mean sample rate [Hz] of a stamp sequence, gaps (> 3 median periods) left out: the jitter of a
    stamp only moves the two ends of the span, so the error is ~ jitter / span."""
    d = [b - a for a, b in itertools.pairwise(stamps_ns) if b > a]
    med = statistics.median(d)
    kept = [x for x in d if x <= 3 * med]
    return 1e9 * len(kept) / sum(kept)


def summary_json(summary: dict[str, Any]) -> str:
    """The summary as strict JSON: NaN/inf (e.g. a metric of too short a record) become null, not ``NaN``."""
    return json.dumps(json_safe(summary), sort_keys=True, allow_nan=False, default=str)


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``metrics``."""
    return spin_main(MetricsNode, args, "metrics")


if __name__ == "__main__":
    sys.exit(main())

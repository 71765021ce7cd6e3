"""plant: the time master. Steps ``model.plant.Plant`` one exchange at a time and publishes the sensors.

At each exchange k (t_k = k·dt_ns; docs/graph.md, lock-step timing): publish /clock(t_k), /cab_floor/imu and
/seat/imu (REP-145: z'' + g), /seat/suspension, all stamped t_k; for the sac / sac+nss seats wait (bounded)
for the controller's command stamped t_k, else hold the fallback and count the miss; then integrate [t_k,
t_k+1) with that command held. Paced consumers (recorder, metrics) ack their progress on /run/ack and the
plant never leads them by more than ``max_lead_steps`` (below the sensor QoS depth: nothing is lost). At the
end a 'finished' /run/status (latched) lets metrics and recorder finalise; the plant exits 0.

The scenario is plain ROS parameters (``model``, ``seat``, ``duration_s``, ``warmup_s``, ``seed`` over
``config_path`` + ``overrides``); the resolved configuration goes out latched on ``topics.config`` for the
nodes that were given none. With ``wait_for``/``pace`` empty (the default) the plant waits for the
controller when its seat has one and for every node it discovers publishing on ``topics.ack`` within
``discovery_s`` (bounded by ``start_timeout``), and paces on the discovered ones other than the controller.
A stop signal ends the run at the next step: an 'interrupted' status, exit 128 + signal (docs/graph.md).

``realtime:=true`` (hardware in the loop, docs/hil.md): the warm-up is simulated first, unpublished (zero
command), then the recorded interval runs on the wall clock, one exchange per ``run.dt_exchange`` against an
absolute schedule: the sensors go out stamped with the system time on sensor-data QoS, the latest command
received on ``topics.command`` (any stamp) is applied, nobody is waited for or paced on, no /clock. The
loop's timing (``sensing.timing``: start jitter, overruns caught up back-to-back, command age, real-time
factor) is in the status values every ``realtime_stats_period``, the final log line and the summary JSON.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rclpy.qos import qos_profile_sensor_data
from std_msgs.msg import String

from compactor_ros._proc import set_timer_slack
from compactor_ros.catalogue import has_controller
from compactor_ros.errors import CompactorError
from compactor_ros.nodes import _convert as cv
from compactor_ros.nodes import _qos, signal_exit_code, spin_main, stop_signal
from compactor_ros.nodes._identity import (
    CONFLICT_EXIT,
    GUARD_PERIOD_S,
    OneWriterGuard,
    RunIdentity,
    idle_spin,
    probe,
    spin_alone,
    split_ack,
)
from compactor_ros.nodes._lifecycle import ManagedNode, declare_autostart
from compactor_ros.nodes._lockstep import PlantFeed
from compactor_ros.nodes._params import declare, load_node_config, timing
from compactor_ros.nodes._rt import apply_measures
from compactor_ros.nodes._scenario import config_text, run_from_text
from compactor_ros.nodes._typecheck import TopicTypeGuard
from compactor_ros.nodes._watch import status_pub_qos
from compactor_ros.sensing.timing import DEFAULT_CAPACITY, CommandWatch, PeriodStats, interrupted_finding
from compactor_ros.validity import Finding, finding

__all__ = ["FALLBACK_EXIT", "LISTENERS", "PlantNode", "main"]

#: Exit code of a lock-step run that completed with steps on the fallback command (missed replies).
FALLBACK_EXIT = 4

#: Period [s] of the one-writer check while the plant waits for its consumers.
WAIT_GUARD_PERIOD_S = 0.25
#: How long [s] past ``discovery_s`` the plant waits for an ack writer DDS has not named yet.
UNNAMED_GRACE_S = 5.0
#: How long [s] a wait_for node must be seen without lifecycle services to count as an unmanaged node (its
#: endpoints and its services are discovered a moment apart).
PLAIN_NODE_S = 0.5
#: How long [s] an unanswered get_state request waits before it is sent again.
STATE_RETRY_S = 0.25
#: "Lowest paced ack" when nothing is paced: no stamp is ahead of it by more than max_lead_steps.
_NO_PACE = 1 << 62
#: realtime: below this much time [ns] to the next deadline the loop sleeps instead of spinning the executor.
RT_SPIN_MARGIN_NS = 300_000
#: realtime: wall time [ns] between the start signal and step 0 (the first deadline is on schedule).
RT_LEAD_NS = 2_000_000
#: realtime: stale-command episodes logged (start and recovery); later ones are counted, not logged.
RT_STALE_LOGGED = 5

class _Stopped(Exception):
    """A stop signal arrived during the run."""


#: Which plant topics each known consumer subscribes (used to wait for the topic matches at start).
LISTENERS: dict[str, tuple[str, ...]] = {
    "recorder": ("clock", "seat_imu", "floor_imu", "suspension", "status"),
    "metrics": ("seat_imu", "floor_imu", "status"),
    "controller": ("suspension", "status"),
}


class PlantNode(ManagedNode):
    """The plant node; :meth:`run` is its whole life (it is a driver loop, not a spinning server).

    A managed node (nodes/_lifecycle.py): the constructor declares the parameters; configure builds the
    model, claims the namespace (one plant per namespace) and creates the endpoints, then publishes the
    resolved configuration and a latched 'configured' status; activate starts the run (:meth:`run` waits
    for it); deactivating it during the run puts the seat actuator in its fallback until it is activated
    again (lock-step: the ``fallback`` command without waiting for the controller; real time: zero force).
    """

    def __init__(self, plant: Any = None, **kwargs: Any) -> None:
        super().__init__("plant", **kwargs)
        v = declare(self, "plant")
        self.params = v
        self.autostart_param = declare_autostart(self)
        self.executor_kind = v["executor"]
        self.realtime = bool(v["realtime"])
        self._plant_arg = plant
        self._running = False  # activated for its run (until the process ends)
        self._stepping = False  # between the 'running' and the final status
        self._actuator_on = True  # False while deactivated during the run: the fallback (class docstring)
        self._controller_active = True  # lock-step: False while the controller says it is not active
        self._fallback_now = False  # either of the two: the fallback without waiting for a reply
        self._off_log: list[str] = []  # the deactivations, for the fallback reason
        self._off_steps = 0  # steps run with the actuator deactivated
        self._off_since: float | None = None
        self._k = 0
        self._t_created = time.monotonic()

    def _configure(self) -> None:
        v = self.params
        own = self._claim_namespace(v, self._plant_arg)
        self.g = float(self.cfg.gravity)
        self.lockstep = has_controller(self.cfg.run.seat)
        self._create_publishers(v)
        self._create_readers(v)
        # the resolved configuration, latched: nodes started without one take it (nodes/_scenario.py);
        # consumers can tell a real-time run (wall-clock stamps, no pacing) from a lock-step one
        self._config_pub = self.create_publisher(String, v["topics.config"], _qos.CONFIG_QOS)
        self._config_pub.publish(String(data=config_text(self.cfg, self.identity, realtime=self.realtime)))
        self._init_guards(own)
        self._init_pacing(v)
        # latched: a consumer that comes later tells a run not yet started from one under way
        self._status(time.time_ns() if self.realtime else 0, "configured", 0, 0.0)

    def _activate(self) -> None:
        if self._running and not self._actuator_on:
            self._actuator_on = True
            self._fallback_now = not self._controller_active
            t = self._k * self.timing.dt_ns / 1e9
            self.get_logger().warning(f"activated again at t = {t:.3f} s: the seat actuator applies the "
                                      "controller's command again")

    def _deactivate(self) -> None:
        if self._running and self._actuator_on:
            self._actuator_on = False
            self._fallback_now = True
            self._off_since = self._k * self.timing.dt_ns / 1e9
            self._off_log.append(f"the plant was deactivated at t = {self._off_since:.3f} s")
            what = "zero force" if self.realtime else f"the fallback ({self.params['fallback']})"
            self.get_logger().warning(f"deactivated at t = {self._off_since:.3f} s: the seat actuator "
                                      f"applies {what} until the plant is activated again")

    def _release(self) -> None:
        """cleanup / shutdown: every endpoint and timer of the run (a new configure starts over)."""
        if self._running:
            raise CompactorError("plant: cannot clean up during a run (deactivate it, or stop the process)")
        for pub in [*getattr(self, "pub", {}).values(), getattr(self, "_config_pub", None)]:
            if pub is not None:
                self.destroy_publisher(pub)
        for sub in (getattr(self, "_cmd_sub", None), getattr(self, "_ack_sub", None),
                    getattr(self, "_probe_sub", None)):
            if sub is not None:
                self.destroy_subscription(sub)
        for c in getattr(self, "_state_clients", {}).values():
            self.destroy_client(c)
        self.pub = {}
        self._cmd_sub = self._ack_sub = self._probe_sub = self._config_pub = None
        self._state_clients = {}

    def _claim_namespace(self, v: dict[str, Any], plant: Any) -> list[str]:
        """The run's identity, configuration and model; one plant per namespace: refuse before publishing
        anything if one is there (nodes/_identity.py). Returns the topics this plant writes."""
        # other plants' identities from their latched configurations (named in conflict lines)
        self.identity = RunIdentity.new(self.get_fully_qualified_name())
        self._known: dict[str, RunIdentity] = {}
        self._probe_sub = self.create_subscription(String, v["topics.config"], self._on_other_config,
                                                   _qos.CONFIG_QOS)
        self.cfg = load_node_config(v)
        self.timing = timing(self.cfg)
        if plant is None:
            from compactor_ros.bag.rig_samples import load_rig_samples
            from compactor_ros.model.plant import Plant

            plant = Plant(self.cfg, floor=load_rig_samples(self.cfg))
        self.plant = plant
        own = [self.resolve_topic_name(v[f"topics.{k}"])
               for k in ("config", "status", "suspension", "seat_imu", "floor_imu")]
        if int(v["step_batch"]) > 0 and not self.realtime:
            own.append(self.resolve_topic_name(v["topics.steps"]))
        # from the node's creation on: DDS discovery has run while the node waited to be configured
        spin = idle_spin(self, v["topics.config"], self._on_other_config) if self.in_executor else (
            lambda dt: spin_alone(self, dt))
        probe(self, own, what="a plant", since=self._t_created, spin=spin, known=lambda: self._known)
        n_w, n_r = getattr(plant, "n_warmup", None), getattr(plant, "n_record", None)
        if (n_w, n_r) != (None, None) and (n_w, n_r) != (self.timing.n_warmup, self.timing.n_record):
            raise CompactorError(f"plant: step counts {n_w}+{n_r} differ from the node's "
                                 f"{self.timing.n_warmup}+{self.timing.n_record}")
        return own

    def _create_publishers(self, v: dict[str, Any]) -> None:
        """The step topics (raw CDR through the feed, nodes/_lockstep.py), /clock and run/status."""
        rt = self.realtime

        def sensor_qos(key: str) -> Any:  # realtime: as a real driver, sensor-data QoS (best effort)
            return qos_profile_sensor_data if rt else _qos.topic_qos(key)

        self.pub = {
            "seat_imu": self.create_publisher(cv.MSG_CLASSES["sensor_msgs/msg/Imu"], v["topics.seat_imu"],
                                              sensor_qos("seat_imu")),
            "floor_imu": self.create_publisher(cv.MSG_CLASSES["sensor_msgs/msg/Imu"], v["topics.floor_imu"],
                                               sensor_qos("floor_imu")),
            "suspension": self.create_publisher(cv.MSG_CLASSES["sensor_msgs/msg/JointState"],
                                                v["topics.suspension"], sensor_qos("suspension")),
            # liveliness with a short lease: consumers notice a killed plant at once (nodes/_watch.py)
            "status": self.create_publisher(cv.MSG_CLASSES["diagnostic_msgs/msg/DiagnosticArray"],
                                            v["topics.status"], status_pub_qos()),
        }
        if not rt:  # a real-time plant publishes no clock (docs/hil.md): no publisher that never publishes
            self.pub["clock"] = self.create_publisher(cv.MSG_CLASSES["rosgraph_msgs/msg/Clock"],
                                                      v["topics.clock"], _qos.topic_qos("clock"))
        var = float(v["imu_noise_variance"])
        self._acc_cov = (var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var) if var > 0 else None
        # the per-step hot path: raw CDR step messages and the batched consumer feed (nodes/_lockstep.py)
        batch = int(v["step_batch"]) if not rt else 0
        self._feed = PlantFeed(self, self.pub, self.g, self._acc_cov, batch, v["topics.steps"],
                               cv.SUSPENSION_JOINTS)

    def _create_readers(self, v: dict[str, Any]) -> None:
        """The command (controlled seats; realtime: best effort, the latest few) and the readiness acks."""
        self._cmd_sub = None
        self._rt_u: float | None = None  # realtime: the latest command [N], its receive time [ns] and stamp
        self._rt_rx = 0
        self._rt_stamp = 0
        self._rt_received = 0
        if self.lockstep:
            self._cmd_sub = self.create_subscription(
                cv.MSG_CLASSES["sensor_msgs/msg/JointState"], v["topics.command"], self._on_command,
                _qos.RT_COMMAND_READER_QOS if self.realtime else _qos.topic_qos("command"), raw=True)
        self._ctrl_events = None
        if self.lockstep and not self.realtime:
            # the controller's lifecycle transitions: while it is not active the plant does not wait for
            # its replies but applies the fallback at once (counted, and named in the fallback reason)
            from lifecycle_msgs.msg import TransitionEvent

            self._ctrl_events = self.create_subscription(
                TransitionEvent, "controller/transition_event", self._on_controller_transition, 10)
        self.acks: dict[str, int] = {}
        self._ack_sub = self.create_subscription(cv.MSG_CLASSES["std_msgs/msg/Header"], v["topics.ack"],
                                                 self._on_ack, _qos.ACK_READER_QOS)
        self._ack_topic = self._ack_sub.topic_name

    def _init_guards(self, own: list[str]) -> None:
        """While running: nobody else writes our topics, at most one controller answers
        (nodes/_identity.py); a wrong -r remapping is one error line, exit 2 (nodes/_typecheck.py)."""
        checks = [(t, 1, 0, "plant") for t in own]
        if self._cmd_sub is not None:
            checks.append((self._cmd_sub.topic_name, 0, 1, "controller"))
        self._guard = OneWriterGuard(self, checks, self._on_conflict, known=lambda: self._known, timer=False)
        self._next_guard = 0.0
        guarded = [(self._ack_sub, "std_msgs/msg/Header")]
        if self._cmd_sub is not None:
            guarded.append((self._cmd_sub, "sensor_msgs/msg/JointState"))
        self._type_guard = TopicTypeGuard(self, guarded)

    def _init_pacing(self, v: dict[str, Any]) -> None:
        """Whom the plant waits for and paces on, the lock-step reply state, the run's outcome."""
        self._acks_by: dict[str, str] = {}  # node name -> token of the node that acked first
        self._states: dict[str, str] = {}  # wait_for node -> its lifecycle state (label), as last answered
        self._state_clients: dict[str, Any] = {}
        self._state_futures: dict[str, Any] = {}
        self._state_next: dict[str, float] = {}
        self._plain_since: dict[str, float] = {}
        self._answered = 0  # replies received in time
        self._first_timeout: float | None = None
        self._gone_at: float | None = None
        self._nonfinite = 0  # commands that were NaN or infinite: never applied
        self._nonfinite_at: float | None = None  # the stamp of the first [s]
        self.wait_for = list(v["wait_for"])
        self.pace = list(v["pace"])
        self._auto_wait, self._auto_pace = not self.wait_for, not self.pace
        if self._auto_wait and self.lockstep and not self.realtime:
            self.wait_for.append("controller")
        from lifecycle_msgs.srv import GetState

        for n in self.wait_for:  # their services are discovered while the others are being configured
            self._state_clients[n] = self.create_client(GetState, f"{n}/get_state")
        self.max_lead_ns = int(v["max_lead_steps"]) * self.timing.dt_ns
        self._reply_timeout = float(v["reply_timeout"])
        self._slowest = _NO_PACE  # the lowest ack among self.pace (see _slowest_ack)
        self.misses = 0
        self.dropped_pace: list[str] = []
        self._want = -1
        self._cmd: float | None = None
        self._last_warn = -1e9
        self.exit_code = 0
        self.done = False
        self._controller_gone = False

    # --- callbacks ---------------------------------------------------------------------------------
    def _on_other_config(self, msg: Any) -> None:
        ident = run_from_text(msg.data)
        if ident is not None and ident.run_id != self.identity.run_id:
            self._known[ident.node] = ident

    def _on_conflict(self, _reason: str) -> None:
        self.exit_code, self.done = CONFLICT_EXIT, True

    def _check_graph(self, now: float, period: float = GUARD_PERIOD_S) -> None:
        """Once a second: the one-writer check (a conflict ends the run at once)."""
        self._next_guard = now + period
        self._guard.check()
        if self.done:
            raise _Stopped()

    def _on_command(self, data: bytes) -> None:
        """A /seat/command reply. Lock-step: every reply as received goes into the batched feed (the
        recorder's copy), the one stamped with the step waited for is applied (stale ones, answered after
        a timeout, are dropped). realtime: the latest command (any stamp) and when it arrived."""
        rx = time.monotonic_ns()
        self._feed.command(data)
        got = cv.command_from_cdr(data)
        if got is None:
            return
        if not math.isfinite(got[1]):  # a controller's NaN/inf: never into the model (it would diverge)
            self._nonfinite += 1
            if self._nonfinite_at is None:
                self._nonfinite_at = got[0] / 1e9
                what = ("the safe state (zero force) until a finite command" if self.realtime else
                        f"the fallback ({self.params['fallback']}) for that step")
                self.get_logger().error(f"the controller sent a non-finite command ({got[1]!r} N) "
                                        f"{self._nonfinite_when()}: not applied, {what}; every such step "
                                        "counted")
            if self.realtime:
                return  # as if it never came: the command watch sees no fresh command
        if self.realtime:
            self._rt_stamp, self._rt_u, self._rt_rx = got[0], got[1], rx
            self._rt_received += 1
        elif got[0] == self._want:
            self._cmd = got[1]

    def _on_controller_transition(self, msg: Any) -> None:
        """Only a controller that *leaves* active counts (its start state is ``active``), and one that
        becomes active again: a second controller in the namespace, refused in its configure, goes from
        configuring to unconfigured and must not touch this run (the one-writer guard handles it)."""
        start, goal = msg.start_state.label, msg.goal_state.label
        if start == "active" and goal != "active":
            active = False
        elif goal == "active":
            active = True
        else:
            return
        if active == self._controller_active:
            return
        self._controller_active = active
        self._fallback_now = not (active and self._actuator_on)
        if self._stepping:
            t = self._k * self.timing.dt_ns / 1e9
            if not active:
                self._off_log.append(f"the controller was deactivated at t = {t:.3f} s")
            self.get_logger().warning(f"the controller is {'active' if active else 'not active'} at t = "
                                      f"{t:.3f} s: " + ("its replies are waited for again" if active else
                                                        f"the fallback ({self.params['fallback']}) applies, "
                                                        "not waited for"))

    def _on_ack(self, msg: Any) -> None:
        frame, t = cv.ack_ns(msg)
        name, token = split_ack(frame)
        first = self._acks_by.setdefault(name, token)
        if token != first:
            return  # another node of the same name (a late joiner: it stops itself on our status)
        if t > self.acks.get(name, cv.ACK_NONE_NS - 1):
            self.acks[name] = t
            if name in self.pace:
                self._slowest_ack()

    def _slowest_ack(self) -> None:
        """Cache the lowest ack of the paced nodes (the per-step check compares with it; recomputed when an
        ack arrives or the pace list changes)."""
        self._slowest = min((self.acks.get(n, cv.ACK_NONE_NS) for n in self.pace), default=_NO_PACE)

    # --- helpers -----------------------------------------------------------------------------------
    def _warn(self, text: str) -> None:
        now = time.monotonic()
        if now - self._last_warn >= float(self.params["warn_throttle"]):
            self._last_warn = now
            self.get_logger().warning(text)

    def _missing(self) -> list[str]:
        """What the first step still waits for: wait_for nodes not yet active (their lifecycle state,
        :meth:`_query_states`) and, in lock-step, the topic matches they need (graph queries)."""
        out = [f"node {n} ({self._states.get(n) or 'not found'})" for n in self.wait_for
               if self._states.get(n) != "active"]
        if not self.realtime:  # pacing needs each paced node's first progress ack (which instance)
            out += [f"node {n}'s first progress ack" for n in self.pace
                    if n not in self.acks and self._states.get(n) == "active"]
        if self.realtime:  # the nodes' states, and a command writer for a controlled seat (any node)
            if self._cmd_sub is not None and self._auto_wait and self._cmd_sub.get_publisher_count() < 1:
                out.append(f"{self._cmd_sub.topic_name} (no publisher)")
            return out
        need: dict[str, int] = {}
        for n in self.wait_for:
            for key in self._feed.listeners(n, LISTENERS.get(n, ())):
                need[key] = need.get(key, 0) + 1
        for key, count in need.items():
            pub = self.pub.get(key)
            have = pub.get_subscription_count() if pub is not None else count
            if have < count:
                out.append(f"{pub.topic_name} ({have}/{count} subscribers)")
        if self._cmd_sub is not None and "controller" in self.wait_for and \
                self._cmd_sub.get_publisher_count() < 1:
            out.append(f"{self._cmd_sub.topic_name} (no publisher)")
        return out

    def _query_states(self) -> None:
        """Ask every wait_for node that is not active yet for its lifecycle state (``<node>/get_state``,
        relative: in this namespace); the answers arrive while the plant spins."""
        from lifecycle_msgs.srv import GetState

        now = time.monotonic()
        for n in self.wait_for:
            if self._states.get(n) == "active":
                continue
            c = self._state_clients.get(n)
            if c is None:
                c = self._state_clients[n] = self.create_client(GetState, f"{n}/get_state")
            fut = self._state_futures.get(n)
            if fut is not None and not fut.done() and now < self._state_next.get(n, 0.0) + STATE_RETRY_S:
                continue  # asked; a request that reached only a vanished server is asked again
            if fut is not None and fut.done():
                res = fut.result()
                if res is not None:
                    self._states[n] = res.current_state.label
                self._state_futures[n] = None
                if self._states.get(n) == "active":
                    continue
            if now >= self._state_next.get(n, 0.0) and c.service_is_ready():
                self._state_next[n] = now + 0.02
                self._state_futures[n] = c.call_async(GetState.Request())
            elif not c.service_is_ready() and self._plain_node(n, now):
                self._states[n] = "active"  # a node without lifecycle services: ready once it is there

    def _plain_node(self, name: str, now: float) -> bool:
        """True once ``name`` has been in this namespace for PLAIN_NODE_S without a get_state service (a
        node of your own that is not managed: it is ready when it is there and its topics match)."""
        ns = self.get_namespace()
        try:
            here = (name, ns) in self.get_node_names_and_namespaces()
            services = dict(self.get_service_names_and_types_by_node(name, ns)) if here else {}
        except Exception:  # the node left meanwhile
            here, services = False, {}
        if not here or f"{ns.rstrip('/')}/{name}/get_state" in services:
            self._plain_since.pop(name, None)
            return False
        since = self._plain_since.setdefault(name, now)
        return now - since >= PLAIN_NODE_S

    def _discover(self) -> int:
        """Automatic wait_for/pace: the nodes publishing on the ack topic (their readiness/progress).

        Returns how many ack writers are known but not yet named (DDS has seen the participant, not yet its
        node info): the discovery window stays open for them (bounded), else such a node would be neither
        waited for nor paced on, and could fall behind and lose samples.
        """
        unnamed = 0
        for info in self.get_publishers_info_by_topic(self._ack_topic):
            n = info.node_name
            if n.startswith("_NODE_NAME_UNKNOWN_"):
                unnamed += 1  # the next look sees its name
                continue
            if self._auto_wait and n not in self.wait_for:
                self.wait_for.append(n)
                self.get_logger().info(f"found node {n}: waiting for it before the first step")
            if self._auto_pace and n != "controller" and n not in self.pace:
                self.pace.append(n)
        return unnamed

    def wait_ready(self, executor: Any) -> bool:
        """Wait (bounded by start_timeout) until every wait_for node is active and the topic matches are
        there; with automatic wait_for/pace first discover the nodes for ``discovery_s``."""
        t0 = time.monotonic()
        deadline = t0 + float(self.params["start_timeout"])
        auto = self._auto_wait or self._auto_pace
        discover_until = t0 + float(self.params["discovery_s"]) if auto else t0
        unnamed_until = min(deadline, discover_until + UNNAMED_GRACE_S)
        waiting_logged = False
        self._check_graph(t0, WAIT_GUARD_PERIOD_S)  # the namespace free of another plant since the probe
        while True:
            if stop_signal() or self.done:
                raise _Stopped()
            if time.monotonic() >= self._next_guard:
                self._check_graph(time.monotonic(), WAIT_GUARD_PERIOD_S)
            unnamed = self._discover() if auto else 0
            self._query_states()
            missing = self._missing()
            now = time.monotonic()
            if (not missing and now >= discover_until and (not unnamed or now >= unnamed_until)
                    and self._guard.clean >= 1):
                return True
            if missing and not waiting_logged and now >= t0 + 2.0:
                waiting_logged = True
                self.get_logger().info("waiting for " + ", ".join(missing) +
                                       f" (start_timeout {self.params['start_timeout']} s)")
            if now >= deadline and missing:
                self.get_logger().warning("start timeout; going on without: " + ", ".join(missing))
                # a node that never became active is not paced on either
                self.pace = [n for n in self.pace if self._states.get(n) == "active"]
                return False
            executor.spin_once(timeout_sec=0.005)

    def _wait_active(self, executor: Any) -> None:
        """Until this node is activated (by a lifecycle manager; autostart did it already)."""
        logged = False
        while not self.active:
            if stop_signal() or self.done:
                raise _Stopped()
            if not logged:
                logged = True
                self.get_logger().info(f"{self.state}: waiting to be "
                                       f"{'configured and ' if not self.configured else ''}activated "
                                       f"(lifecycle services of {self.get_fully_qualified_name()}; "
                                       "-p autostart:=true starts by itself)")
            executor.spin_once(timeout_sec=0.05)

    def _pace(self, executor: Any, t_ns: int) -> None:
        """Block (bounded) while a paced node lags more than max_lead_steps behind t_ns."""
        if not self.pace:
            return
        self._slowest_ack()
        if t_ns - self._slowest <= self.max_lead_ns // 2:
            return
        if not self.lockstep:  # lock-step: the acks came in while the plant waited for the last command
            executor.spin_once(timeout_sec=0.0)
        deadline = None
        while True:
            if stop_signal() or self.done:
                raise _Stopped()
            slow = [n for n in self.pace if t_ns - self.acks.get(n, cv.ACK_NONE_NS) > self.max_lead_ns]
            if not slow:
                return
            now = time.monotonic()
            if deadline is None:
                # about to block: the consumers can only catch up with what they have. Not earlier: a
                # flush per step while they lag would send one-step batches, i.e. a delivery per step
                self._feed.flush()
                deadline = now + float(self.params["ack_timeout"])
            elif now >= deadline:
                self.get_logger().error(f"no progress from {', '.join(slow)} for "
                                        f"{self.params['ack_timeout']} s; no longer pacing on them")
                for n in slow:
                    self.pace.remove(n)
                    self.dropped_pace.append(n)
                self._slowest_ack()
                return
            executor.spin_once(timeout_sec=0.005)

    def _wait_command(self, executor: Any, t_ns: int, last_u: float) -> float:
        deadline = None
        if self._fallback_now:  # deactivated (the plant's actuator, or the controller): not waited for
            executor.spin_once(timeout_sec=0.0)  # lifecycle requests, transition events
            if self._fallback_now:
                self.misses += 1
                self._off_steps += 1
                if self.done:
                    raise _Stopped()
                return last_u if self.params["fallback"] == "hold" else 0.0
        if self.misses and self._cmd_sub is not None and self._cmd_sub.get_publisher_count() == 0:
            # the controller is gone (unmatched): fall back at once instead of a timeout per step
            executor.spin_once(timeout_sec=0.0)
            if self._cmd is None:
                self.misses += 1
                u = last_u if self.params["fallback"] == "hold" else 0.0
                if not self._controller_gone:  # said once, not once per throttle period
                    self._controller_gone = True
                    self._gone_at = t_ns / 1e9
                    what = ("no controller ever answered" if not self._answered else
                            "the controller is gone")
                    self.get_logger().error(
                        f"{what} (no publisher on {self._cmd_sub.topic_name}); applying "
                        f"{self.params['fallback']} (u = {u:g} N) from t = {t_ns / 1e9:.3f} s to the end")
                return u
        while self._cmd is None:
            if stop_signal() or self.done:
                raise _Stopped()
            now = time.monotonic()
            if deadline is None:
                deadline = now + self._reply_timeout
            elif now >= deadline:
                self.misses += 1
                if self._first_timeout is None:
                    self._first_timeout = t_ns / 1e9
                u = last_u if self.params["fallback"] == "hold" else 0.0
                self._warn(f"Timeout ({self.params['reply_timeout']} s) while waiting for the seat command "
                           f"at t = {t_ns / 1e9:.3f} s; applying {self.params['fallback']} "
                           f"(u = {u:g} N), {self.misses} missed so far")
                return u
            executor.spin_once(timeout_sec=min(0.1, max(deadline - now, 0.0)))
            if now >= self._next_guard:
                self._check_graph(now)
            if self._fallback_now and self._cmd is None:  # deactivated meanwhile: not waited for
                self.misses += 1
                self._off_steps += 1
                return last_u if self.params["fallback"] == "hold" else 0.0
        self._answered += 1
        if not math.isfinite(self._cmd):  # refused in _on_command's terms: the fallback for this step
            self.misses += 1
            return last_u if self.params["fallback"] == "hold" else 0.0
        return self._cmd

    def _status(self, t_ns: int, state: str, k: int, wall: float, stamp_ns: int | None = None) -> None:
        """Publish run/status. realtime: stamped with the system time (``stamp_ns`` if given)."""
        tm = self.timing
        sim = k * tm.dt_ns / 1e9
        values = {
            "state": state, "step": k, "steps_total": tm.n_total, "n_warmup": tm.n_warmup,
            "n_record": tm.n_record, "dt_exchange_s": tm.dt_ns / 1e9, "misses": self.misses,
            "wall_s": wall, "real_time_factor": sim / wall if wall > 0 else 0.0,
            "model": str(self.cfg.run.model), "seat": str(self.cfg.run.seat), "seed": int(self.cfg.run.seed),
            "config_digest": self.cfg.digest(), "dropped_pace": ",".join(self.dropped_pace),
            "run_id": self.identity.run_id, "run_node": self.identity.node, "run_host": self.identity.host,
            "run_pid": self.identity.pid,
            # the instances the run paces on (their first progress ack's token): another node of the same
            # name, or one that came later, joined late (nodes/_identity.py)
            "ready": ",".join(self._acks_by.get(n, "") for n in self.pace),
        }
        if self.realtime:  # wall-clock stamp; k counts recorded steps; the loop's timing (sensing.timing)
            t_ns = time.time_ns() if stamp_ns is None else stamp_ns
            sim = max(k - tm.n_warmup, 0) * tm.dt_ns / 1e9
            values["real_time_factor"] = sim / wall if wall > 0 else 0.0
            values["realtime"] = True
            values.update({key: x for key, x in self._rt_stats(None).items() if not isinstance(x, list)})
        self._stepping = state == "running"
        self.pub["status"].publish(cv.diagnostic_array(t_ns, "plant", values, message=state))

    def _rt_stats(self, end_ns: int | None) -> dict[str, Any]:
        """realtime: the timing summary so far (period jitter, overruns, command age, freshness, latency,
        stale steps; sensing.timing)."""
        ps, watch = getattr(self, "_period_stats", None), getattr(self, "_cmd_watch", None)
        if ps is None or watch is None:
            return {}
        out = {f"period_{k}" if k.startswith("jitter") else k: x for k, x in ps.summary(end_ns).items()}
        out.update(watch.summary())
        out["commands_received"] = self._rt_received
        return out

    # --- the run -----------------------------------------------------------------------------------
    def run(self, executor: Any) -> int:
        """Simulate the whole run (warm-up + recorded interval); returns the process exit code.

        A stop signal (SIGINT/SIGTERM/SIGHUP) ends it at the next step with an 'interrupted' status
        and exit code 128 + signal number.
        """
        self._k = 0
        self._t0 = time.monotonic()
        try:
            self._wait_active(executor)
            self._running = True
            return self._run_realtime(executor) if self.realtime else self._run(executor)
        except _Stopped:
            sig = stop_signal()
            if not self.configured:  # stopped, or a failed configure (its line is printed), before any run
                return int(self.exit_code) if self.done else signal_exit_code(sig)
            tm = self.timing
            if self.done and self.exit_code == CONFLICT_EXIT:
                return CONFLICT_EXIT  # nothing more on topics another graph shares (its line is printed)
            self._feed.flush()  # everything stepped so far reaches the batch consumers
            if self.done:  # the topic-type guard: its error line is printed
                self._status(self._k * tm.dt_ns, "interrupted", self._k, time.monotonic() - self._t0)
                return int(self.exit_code)
            self._status(self._k * tm.dt_ns, "interrupted", self._k, time.monotonic() - self._t0)
            self.get_logger().warning(f"interrupted by signal {sig} at t = {self._k * tm.dt_ns / 1e9:.3f} s "
                                      f"(step {self._k} of {tm.n_total}); {self.misses} missed replies")
            code = signal_exit_code(sig)
            self._interrupted_summary(sig, code)
            self.flush()
            return code

    def _interrupted_summary(self, sig: int, code: int) -> None:
        """The summary of an interrupted run (log, JSON): what ran, where it stopped (RUN_INTERRUPTED with
        the stop time and the planned end, on the run's clock), and the findings so far."""
        tm = self.timing
        dt = tm.dt_ns / 1e9
        try:
            how = f"stopped by {signal.Signals(sig).name}"
        except ValueError:
            how = f"stopped by signal {sig}"
        wall = time.monotonic() - self._t0
        if self.realtime:  # the recorded interval's own time: step 0 at t = 0
            k = max(self._k - tm.n_warmup, 0)
            stop = interrupted_finding(how, k * dt, 0.0, (tm.n_record - 1) * dt, "plant", signal=sig)
            code_rt, reason, found = self._rt_outcome()
            summary = self._rt_summary(k, wall, self._rt_stats(None), math.inf, -math.inf, code, reason,
                                       [*found, stop])
            summary["fallback_steps"] = summary.get("stale_steps", 0) if code_rt else 0
        else:
            k = self._k
            stop = interrupted_finding(how, k * dt, tm.first_ns / 1e9, tm.last_ns / 1e9, "plant", signal=sig)
            found = [*self._lockstep_findings(k), stop]
            summary = {"steps": k, "sim_s": k * dt, "wall_s": wall,
                       "real_time_factor": k * dt / wall if wall > 0 else 0.0, "misses": self.misses,
                       "fallback_steps": self.misses, "fallback_reason": self.fallback_reason(),
                       "dropped_pace": self.dropped_pace, "warnings": [f.to_dict() for f in found],
                       "valid": not any(f.severity == "invalid" for f in found),
                       "run_id": self.identity.run_id, "namespace": self.get_namespace(), "exit_code": code}
        summary.update({"interrupted": True, "signal": sig, "stopped_at_s": stop.extra["stopped_at_s"],
                        "planned_end_s": stop.extra["planned_end_s"]})
        self.get_logger().info("interrupted: " + json.dumps(summary))
        self._write_summary(summary)

    def _lockstep_findings(self, steps: int) -> list[Finding]:
        """Lock-step: FALLBACK_STEPS when replies were missed (of ``steps`` run)."""
        if not self.misses:
            return []
        topic = self._cmd_sub.topic_name if self._cmd_sub is not None else "seat/command"
        return [finding("FALLBACK_STEPS", f"{self.misses} of {steps} steps ran on the fallback command "
                        f"({self.params['fallback']}) instead of the controller's reply: "
                        f"{self.fallback_reason()}", value=float(self.misses), limit=0.0, unit="steps",
                        source=topic, clause="docs/graph.md, lock-step timing")]

    def _run_realtime(self, executor: Any) -> int:
        """realtime: the recorded interval on the wall clock (module docstring, docs/hil.md)."""
        m = self._rt_prepare(executor)
        manual_gc = apply_measures(self.get_logger(), self.params)  # opt-in (nodes/_rt.py), after start-up
        slack = int(self.params["timer_slack_ns"])
        if slack > 0:  # the sleep before each deadline wakes within this, not the kernel's 50 µs default
            why = set_timer_slack(slack)
            if why:
                self.get_logger().warning(f"timer_slack_ns {slack}: not set ({why})")
        try:
            t0, u_lo, u_hi = self._rt_loop(executor, m, manual_gc)
        finally:
            manual_gc.release()
        return self._rt_finish(t0, u_lo, u_hi)

    def _rt_prepare(self, executor: Any) -> Any:
        """Readiness, the warm-up off-line (unpublished, zero command), the timing statistics' buffers; the
        measurement of the first recorded step."""
        tm = self.timing
        self.wait_ready(executor)
        self.pace = []  # nobody is paced on: a real seat does not wait
        m = self.plant.reset()
        for _ in range(tm.n_warmup):
            m = self.plant.step(0.0)
        self._cmd_watch = CommandWatch(round(float(self.params["command_timeout_ms"]) * 1e6), tm.dt_ns,
                                       max(1, min(tm.n_record, DEFAULT_CAPACITY)))
        self._feed.refresh()
        controlled = self._cmd_sub is not None
        self.get_logger().info(
            f"real time: {self.cfg.run.model} / {self.cfg.run.seat}: {tm.n_record} steps of "
            f"{tm.dt_ns / 1e6:g} ms on the wall clock ({tm.n_warmup} warm-up steps simulated before, "
            "unpublished); " + (f"applying the latest command on {self._cmd_sub.topic_name}, zero force "
                                "when none is fresher than command_timeout_ms "
                                f"{self.params['command_timeout_ms']:g} ms" if controlled
                                else "passive seat, no command"))
        return m

    def _rt_loop(self, executor: Any, m: Any, manual_gc: Any) -> tuple[int, float, float]:
        """The absolute schedule t0 + k·dt: publish, apply the latest command, step; commands are taken while
        waiting for each deadline. Returns t0 [ns] and the range of the commands applied."""
        tm = self.timing
        n, dt_ns = tm.n_record, tm.dt_ns
        last = n - 1
        plant, watch, publish = self.plant, self._cmd_watch, self._feed.publish
        mono, wall_ns, sleep = time.monotonic_ns, time.time_ns, time.sleep
        spin = executor.spin_once
        stop = stop_signal
        controlled = self._cmd_sub is not None
        stats_period = int(float(self.params["realtime_stats_period"]) * 1e9)
        guard_ns = int(GUARD_PERIOD_S * 1e9)
        t0 = mono() + RT_LEAD_NS
        ps = self._period_stats = PeriodStats(dt_ns, max(1, min(n, DEFAULT_CAPACITY)), t0_ns=t0)
        self._t0 = t0 / 1e9
        # 'running', stamped with the system time of step 0's deadline: the start of the run on its clock
        # (a real-time recorder records from this stamp on, nodes/recorder_node.py)
        self._status(0, "running", tm.n_warmup, 0.0, stamp_ns=wall_ns() + (t0 - mono()))
        next_stats = t0 + stats_period if stats_period > 0 else 1 << 62
        next_guard = t0 + guard_ns
        u = 0.0
        u_lo, u_hi = math.inf, -math.inf  # the commands applied
        for k in range(n):
            self._k = tm.n_warmup + k
            deadline = t0 + k * dt_ns
            while True:  # until the absolute deadline; commands are taken meanwhile
                rem = deadline - mono()
                if rem <= 0:
                    break
                if rem > RT_SPIN_MARGIN_NS:
                    spin(timeout_sec=(rem - RT_SPIN_MARGIN_NS) / 1e9)
                else:
                    sleep(rem / 1e9)
            start = mono()
            ps.add(start)
            w = wall_ns()
            publish(w, m, False)  # stamped as a driver does: the system time at acquisition
            if controlled:
                # the latest command unless none arrived within command_timeout_ms: then the safe state
                if watch.step(start, self._rt_received, self._rt_rx, self._rt_stamp, w) and self._actuator_on:
                    u = self._rt_u  # type: ignore[assignment]
                    if u < u_lo:
                        u_lo = u
                    if u > u_hi:
                        u_hi = u
                else:
                    u = 0.0
                if watch.changed:
                    self._log_stale(k, w)
            if k < last:
                m = plant.step(u)  # [t_k, t_k+1) with the latest command held
            if stop():  # a stop signal ends the run at the next step
                raise _Stopped()
            if start >= next_guard:
                next_guard = start + guard_ns
                manual_gc.tick()
                if self.done:
                    raise _Stopped()
                self._guard.check()
                if self.done:
                    raise _Stopped()
            if start >= next_stats:
                next_stats = start + stats_period
                self._status(wall_ns(), "running", self._k, (start - t0) / 1e9)
        return t0, u_lo, u_hi

    def _log_stale(self, k: int, w: int) -> None:
        """realtime: the step ``k`` (system time ``w``) entered or left the stale state: one line each, for
        the first RT_STALE_LOGGED episodes (all are counted)."""
        watch = self._cmd_watch
        ep = watch.stale_episodes
        if ep > RT_STALE_LOGGED:
            return
        dt = self.timing.dt_ns / 1e9
        at = f"t = {k * dt:.3f} s of the recorded interval (step {k}, system time {w / 1e9:.6f} s)"
        topic = self._cmd_sub.topic_name  # type: ignore[union-attr]
        log = self.get_logger()
        if watch.stale:
            log.error(f"command stale at {at}: none arrived on {topic} for {watch.last_age_ns / 1e6:.1f} ms "
                      f"(command_timeout_ms {self.params['command_timeout_ms']:g}); applying the safe state, "
                      "zero force, until one arrives"
                      + ("; further stale episodes are counted, not logged" if ep == RT_STALE_LOGGED else ""))
        else:
            log.warning(f"command back at {at} after {watch.ended_steps * dt * 1e3:g} ms stale; applying it "
                        "again")

    def _rt_outcome(self) -> tuple[int, str, list[Finding]]:
        """realtime: the exit code (FALLBACK_EXIT when the seat is controlled and no command ever arrived,
        or any step ran stale), its reason and the command findings (COMMAND_STALE, COMMAND_FRESH_LOW)."""
        watch = getattr(self, "_cmd_watch", None)
        if self._cmd_sub is None or watch is None:
            return 0, "", []
        found = watch.findings(self._cmd_sub.topic_name)
        stale = [f for f in found if f.code == "COMMAND_STALE"]
        why = (f"; the controller sent {self._nonfinite} non-finite command(s), never applied, the first "
               f"{self._nonfinite_when()}" if self._nonfinite else "")
        return (FALLBACK_EXIT, stale[0].message + why, found) if stale else (0, "", found)

    def _rt_finish(self, t0: int, u_lo: float, u_hi: float) -> int:
        """The end of the last step's period, the final status and the summary (log, JSON); the exit code
        (FALLBACK_EXIT when the seat is controlled and no command ever arrived, or a step ran stale)."""
        tm = self.timing
        n, dt_ns = tm.n_record, tm.dt_ns
        log = self.get_logger()
        end = t0 + n * dt_ns  # the last step's period ends here (its deadline + one period)
        while time.monotonic_ns() < end:
            time.sleep(max(end - time.monotonic_ns(), 0) / 1e9)
        end = max(end, time.monotonic_ns())
        wall = (end - t0) / 1e9
        self._k = tm.n_total
        timing_values = self._rt_stats(end)
        self._status(time.time_ns(), "finished", tm.n_total, wall)
        code, reason, found = self._rt_outcome()
        summary = self._rt_summary(n, wall, timing_values, u_lo, u_hi, code, reason, found)
        log.info("finished (real time): " + json.dumps(summary))
        self._write_summary(summary)
        for f in found:
            if f.code != "COMMAND_STALE":
                log.warning(f.line())
        if code:
            log.error(f"{reason}; exit code {code}")
        self.done = True
        return code

    def _rt_summary(self, n: int, wall: float, timing_values: dict[str, Any], u_lo: float, u_hi: float,
                    code: int, reason: str, found: list[Finding]) -> dict[str, Any]:
        """realtime: the summary JSON of ``n`` recorded steps run in ``wall`` seconds."""
        tm = self.timing
        sim = n * tm.dt_ns / 1e9
        return {"realtime": True, "steps": n, "n_warmup": tm.n_warmup, "n_record": tm.n_record, "sim_s": sim,
                "wall_s": wall, "real_time_factor": sim / wall if wall > 0 else 0.0, **timing_values,
                "applied_command_min_n": u_lo if u_lo <= u_hi else None,
                "applied_command_max_n": u_hi if u_lo <= u_hi else None,
                "applied_command_last_n": self._rt_u, "fallback_reason": reason,
                "nonfinite_commands": self._nonfinite,
                "fallback_steps": timing_values.get("stale_steps", 0) if code else 0,
                "warnings": [f.to_dict() for f in found],
                "valid": not any(f.severity == "invalid" for f in found),
                "run_id": self.identity.run_id, "namespace": self.get_namespace(), "exit_code": code}

    def _write_summary(self, summary: dict[str, Any]) -> None:
        if self.params["summary_path"]:
            Path(self.params["summary_path"]).write_text(json.dumps(summary) + "\n")

    def flush(self, timeout_s: float = 2.0) -> None:
        """Wait (bounded) until every reliable reader has acknowledged what was published: samples not yet
        acknowledged would die with this writer, and a lagging recorder would miss the last steps."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        for pub in self.pub.values():
            left = deadline - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                self.get_logger().warning(f"not every reader acknowledged {pub.topic_name} within "
                                          f"{timeout_s:g} s")
                return

    def _run(self, executor: Any) -> int:
        tm = self.timing
        log = self.get_logger()
        self.wait_ready(executor)
        self._feed.refresh()  # the step topics' readers as matched now (then every refresh_every steps)
        plant = self.plant
        m = plant.reset()
        self._status(0, "running", 0, 0.0)
        t0 = self._t0 = time.monotonic()
        cpu0 = time.process_time()
        period = float(self.params["progress_period"])
        next_log = t0 + period if period > 0 else float("inf")
        u = 0.0
        stop = stop_signal
        clock_every = int(self.params["clock_every"])
        log.info(f"running {self.cfg.run.model} / {self.cfg.run.seat}: {tm.n_total} steps of "
                 f"{tm.dt_ns / 1e6:g} ms ({tm.n_warmup} warm-up), "
                 f"{'lock-step with the controller' if self.lockstep else 'free-running'}")
        # the loop's per-step work with as few Python calls as it takes (docs/graph.md, "Throughput")
        self._slowest_ack()
        half_lead = self.max_lead_ns // 2
        lockstep = self.lockstep
        publish = self._feed.publish
        step = self._feed.step
        dt_ns, last = tm.dt_ns, tm.n_total - 1
        monotonic = time.monotonic
        for k in range(tm.n_total):
            self._k = k
            t_ns = k * dt_ns
            if t_ns - self._slowest > half_lead:
                self._pace(executor, t_ns)
            if lockstep:
                self._want, self._cmd = t_ns, None
            # /clock first, then the stamped sensors (docs/graph.md, lock-step timing)
            publish(t_ns, m, k % clock_every == 0 or k == last)
            if lockstep:
                u = self._wait_command(executor, t_ns, u)
            elif (k & 127) == 0 and (stop() or self.done):
                raise _Stopped()
            step()  # one exchange done: a batch goes out every step_batch steps
            if k < last:
                m = plant.step(u)  # [t_k, t_k+1) with u_k held (zero-order hold)
            now = monotonic()
            if now >= self._next_guard:
                self._check_graph(now)
            if now >= next_log:
                next_log = now + period
                sim = t_ns / 1e9
                log.info(f"t = {sim:.1f} / {tm.n_total * tm.dt_ns / 1e9:.1f} s sim, "
                         f"RTF {sim / (now - t0):.2f}x, misses {self.misses}")
        wall = time.monotonic() - t0
        cpu = time.process_time() - cpu0
        self._feed.flush()
        self._status(tm.final_ns, "finished", tm.n_total, wall)
        # let paced consumers finish (bounded); they ack the final stamp once everything is in
        deadline = time.monotonic() + float(self.params["ack_timeout"])
        while any(self.acks.get(n, cv.ACK_NONE_NS) < tm.final_ns for n in self.pace):
            if stop_signal():
                break  # the run itself is complete: exit 0 with what the consumers have
            if time.monotonic() >= deadline:
                late = [n for n in self.pace if self.acks.get(n, cv.ACK_NONE_NS) < tm.final_ns]
                log.warning("final ack missing from " + ", ".join(late))
                break
            executor.spin_once(timeout_sec=0.02)
        sim = tm.n_total * tm.dt_ns / 1e9
        reason = self.fallback_reason()
        code = FALLBACK_EXIT if self.misses else 0
        found = self._lockstep_findings(tm.n_total)
        summary = {"steps": tm.n_total, "sim_s": sim, "wall_s": wall, "real_time_factor": sim / wall,
                   "misses": self.misses, "fallback_steps": self.misses, "fallback_reason": reason,
                   "dropped_pace": self.dropped_pace, "nonfinite_commands": self._nonfinite,
                   "cpu_s": cpu, "cpu_us_per_step": 1e6 * cpu / tm.n_total,
                   "warnings": [f.to_dict() for f in found],
                   "valid": not any(f.severity == "invalid" for f in found),
                   "run_id": self.identity.run_id, "namespace": self.get_namespace(), "exit_code": code}
        log.info("finished: " + json.dumps(summary))
        self._write_summary(summary)
        if reason:
            log.error(f"{self.misses} of {tm.n_total} steps ran on the fallback "
                      f"({self.params['fallback']}): {reason}; exit code {code}")
        self.done = True
        return code

    def _nonfinite_when(self) -> str:
        """When the first non-finite command was for: the run's time, or (real time) its system-time stamp."""
        t = self._nonfinite_at or 0.0
        return f"stamped {t:.3f} s (system time)" if self.realtime else f"for t = {t:.3f} s"

    def fallback_reason(self) -> str:
        """Why steps ran on the fallback command ('' when none did)."""
        if not self.misses:
            return ""
        if not self._answered and not self._off_log:
            return "no controller ever answered"
        parts = list(self._off_log)
        if self._nonfinite:
            parts.append(f"the controller sent {self._nonfinite} non-finite command(s), the first "
                         f"{self._nonfinite_when()}")
        if self._gone_at is not None:
            parts.append(f"the controller went away at t = {self._gone_at:.3f} s")
        if self._first_timeout is not None:
            parts.append(f"replies timed out ({self.params['reply_timeout']} s), the first at "
                         f"t = {self._first_timeout:.3f} s")
        return "; ".join(parts)


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``plant``: run the simulation once and exit (0 done, 2 bad config, 128 + signal
    number when stopped by SIGINT/SIGTERM/SIGHUP: 130/143/129)."""
    return spin_main(PlantNode, args, "plant", interrupted_code=signal_exit_code)


if __name__ == "__main__":
    sys.exit(main())

"""controller: the seat controller (``control.make_controller``) answering every suspension sample.

t comes from ``header.stamp`` of the message it answers, never from ``now()`` (spec/ros2.md §6: the /clock
and data writers are not ordered). The command (sensor_msgs/JointState 'seat_actuator', effort [u_c] N)
echoes that stamp; the fired fuzzy rules go out on /controller/rules every ``rules_decimation`` steps.
Readiness is acked on /run/ack only once the command publisher is matched, so the plant's first step is
never answered into the void.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from compactor_ros.bag.simbag import cdr_joint_state
from compactor_ros.errors import ConfigError
from compactor_ros.nodes import CpuMeter, _qos, spin_main
from compactor_ros.nodes import _convert as cv
from compactor_ros.nodes._params import declare, load_node_config, timing
from compactor_ros.nodes._typecheck import TopicTypeGuard

__all__ = ["ControllerNode", "main"]


class ControllerNode(Node):
    """Wraps one seat controller; see the module docstring."""

    def __init__(self, controller: Any = None, **kwargs: Any) -> None:
        super().__init__("controller", **kwargs)
        v = declare(self, "controller")
        self.executor_kind = v["executor"]
        self.cfg = load_node_config(v)
        self.timing = timing(self.cfg)
        if controller is None:
            from compactor_ros.control import make_controller

            controller = make_controller(self.cfg)
        if controller is None:
            raise ConfigError(f"controller: run.seat '{self.cfg.run.seat}' has no controller "
                              "(only sac and sac+nss)")
        self.ctrl = controller
        # prime lazy compilation (numba, caches) so the first lock-step reply is not late, then start over
        self.ctrl.update(0.0, 0.0, 0.0, 0.0)
        self.ctrl.reset()
        self._need_subs = int(v["command_subscribers"])
        self._decim = int(v["rules_decimation"])
        self._n = 0
        self._t_last = -1
        self.cmd_pub = self.create_publisher(cv.MSG_CLASSES["sensor_msgs/msg/JointState"],
                                             v["topics.command"], _qos.topic_qos("command"))
        self.rules_pub = self.create_publisher(cv.MSG_CLASSES["diagnostic_msgs/msg/DiagnosticArray"],
                                               v["topics.rules"], _qos.topic_qos("rules"))
        self.fast = bool(v["fast_cdr"])
        js, da = "sensor_msgs/msg/JointState", "diagnostic_msgs/msg/DiagnosticArray"
        susp = self.create_subscription(cv.MSG_CLASSES[js], v["topics.suspension"],
                                        self._on_suspension_raw if self.fast else self._on_suspension,
                                        _qos.topic_qos("suspension"), raw=self.fast)
        status = self.create_subscription(cv.MSG_CLASSES[da], v["topics.status"], self._on_status,
                                          _qos.topic_qos("status"))
        subs = [(susp, js), (status, da)]
        self.exit_code = 0
        self._type_guard = TopicTypeGuard(self, subs)  # a wrong -r remapping: one error line, exit 2
        self._ack_pub = self.create_publisher(cv.MSG_CLASSES["std_msgs/msg/Header"], v["topics.ack"],
                                              _qos.ACK_QOS)
        self._ready = False
        # steady clock: with use_sim_time a ROS-clock timer would not fire before the first /clock
        self._ready_timer = self.create_timer(0.02, self._check_ready,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.finished = False
        self.cpu = CpuMeter()

    def _check_ready(self) -> None:
        if self.cmd_pub.get_subscription_count() >= self._need_subs:
            self._ready = True
            self._ack_pub.publish(cv.ack_msg(self.get_name(), cv.ACK_NONE_NS))
            self._ready_timer.cancel()

    def _on_suspension(self, msg: Any) -> None:
        e, ec, seat_vel, _force = cv.suspension_values(msg)
        self._answer(cv.stamp_ns(msg.header.stamp), e, ec, seat_vel)

    def _on_suspension_raw(self, data: bytes) -> None:
        t_ns, names, pos, vel, _eff = cv.joint_state_from_cdr(data)
        if names[:2] == cv.SUSPENSION_JOINTS:  # the plant's order
            self._answer(t_ns, pos[0], vel[0], vel[1])
            return
        i = names.index("seat_suspension") if "seat_suspension" in names else 0  # by name otherwise
        j = names.index("seat_heave") if "seat_heave" in names else None
        self._answer(t_ns, pos[i], vel[i], vel[j] if j is not None else float("nan"))

    def _answer(self, t_ns: int, e: float, ec: float, seat_vel: float) -> None:
        if t_ns <= self._t_last:
            return  # repeated or out-of-order sample: already answered
        self._t_last = t_ns
        # t from the stamp of the sample answered, never now() (ros2.md §6)
        u = self.ctrl.update(t_ns / 1e9, e, ec, seat_vel)
        if self.fast:
            self.cmd_pub.publish(cdr_joint_state(t_ns, cv.ACTUATOR_JOINTS, (), (), (u,)))
        else:
            self.cmd_pub.publish(cv.command_msg(t_ns, u))
        self._n += 1
        if self._n % self._decim == 0:
            self._publish_rules(t_ns, u)

    def _publish_rules(self, t_ns: int, u: float) -> None:
        rules = self.ctrl.last_rules() if hasattr(self.ctrl, "last_rules") else []
        values: dict[str, Any] = {"u_c [N]": u, "n_fired": len(rules)}
        for r in rules:
            idx, e_set, ec_set, strength = r
            values[f"rule {idx}: e {e_set}, ec {ec_set}"] = float(strength)
        self.rules_pub.publish(cv.diagnostic_array(t_ns, "controller/rules", values,
                                                   message=f"{len(rules)} rules fired"))

    def _on_status(self, msg: Any) -> None:
        _name, state, _values = cv.diagnostic_values(msg)
        if state == "running":
            self.cpu.start()
        if state == "finished" and not self.finished:
            self.finished = True
            stats = self.ctrl.stats() if hasattr(self.ctrl, "stats") else {}
            self.get_logger().info("controller stats: " + json.dumps(stats, default=str))
            self.get_logger().info(self.cpu.report(self.timing.n_total))


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``controller``."""
    return spin_main(ControllerNode, args, "controller")


if __name__ == "__main__":
    sys.exit(main())

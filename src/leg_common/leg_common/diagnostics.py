"""Publish ``StatusReport``s on ``/diagnostics`` at a fixed rate."""
from __future__ import annotations

from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from .health import StatusReport
from .qos import stream_qos

DIAGNOSTICS_TOPIC = '/diagnostics'


def to_message(report: StatusReport, node_name: str, hardware_id: str) -> DiagnosticStatus:
    return DiagnosticStatus(
        level=bytes([report.level]), name=f'{node_name}: {report.name}', message=report.message,
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=f'{v:.6g}' if isinstance(v, float) else str(v))
                for k, v in report.values.items()])


class DiagnosticsPublisher:
    """Calls ``collect()`` every ``period`` seconds (steady clock) and publishes the reports."""

    def __init__(self, node: Node, collect: Callable[[], list[StatusReport]], period: float = 1.0,
                 hardware_id: str = ''):
        self._node = node
        self._collect = collect
        self._hardware_id = hardware_id or node.get_name()
        self._publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, stream_qos())
        # A steady-clock timer: under use_sim_time a node timer would stop with the simulation, and
        # then so would the diagnostics that should report the silence.
        self._timer = node.create_timer(period, self.publish_now,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish_now(self) -> None:
        message = DiagnosticArray()
        message.header.stamp = self._node.get_clock().now().to_msg()
        message.status = [to_message(r, self._node.get_name(), self._hardware_id)
                          for r in self._collect()]
        self._publisher.publish(message)

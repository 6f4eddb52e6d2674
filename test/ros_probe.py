"""The test's own ROS node, shared by every test that talks to node processes (``ros_probe`` fixture in
conftest.py): collects what arrives on topics, publishes, calls Trigger services, reads diagnostics."""
from __future__ import annotations

import time

from leg_common.testing import wait_until


class RosProbe:
    def __init__(self, context, name: str = 'test_probe'):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.node = rclpy.create_node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.diagnostics: list = []
        self._clients = {}

    # -- topics ---------------------------------------------------------------------------------
    def collect(self, topic: str, msg_type, qos=100, into: list | None = None) -> list:
        """Every message on ``topic`` appended to the returned list."""
        received = [] if into is None else into
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def publisher(self, topic: str, msg_type, qos=10):
        return self.node.create_publisher(msg_type, topic, qos)

    def collect_diagnostics(self, qos=100) -> list:
        from diagnostic_msgs.msg import DiagnosticArray
        return self.collect('/diagnostics', DiagnosticArray, qos, into=self.diagnostics)

    def statuses(self, name_part: str) -> list:
        """Every status received whose name contains ``name_part``, oldest first."""
        return [s for array in self.diagnostics for s in array.status if name_part in s.name]

    # -- spinning -------------------------------------------------------------------------------
    def spin(self, duration: float = 0.01) -> None:
        self.executor.spin_once(timeout_sec=duration)

    def spin_until(self, predicate, timeout: float) -> bool:
        return wait_until(predicate, timeout, spin=self.spin)

    def spin_for(self, duration: float) -> None:
        end = time.monotonic() + duration
        while time.monotonic() < end:
            self.spin()

    # -- services -------------------------------------------------------------------------------
    def call(self, service: str, timeout: float = 20.0):
        """Call a std_srvs/Trigger service; the response."""
        from std_srvs.srv import Trigger
        client = self._clients.get(service)
        if client is None:
            client = self._clients[service] = self.node.create_client(Trigger, service)
        assert client.wait_for_service(timeout_sec=timeout), f'{service} not available'
        future = client.call_async(Trigger.Request())
        assert self.spin_until(future.done, timeout), f'{service} did not answer'
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()

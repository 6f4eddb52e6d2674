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
    def call(self, service: str, timeout: float = 20.0, retry_after: float | None = None):
        """Call a std_srvs/Trigger service; the response. ``retry_after``: for an idempotent service, send
        the request again when no answer came within that many seconds -- wait_for_service only says the
        request can reach the server, and a response sent before the server matched this client's
        response reader is lost (seen once in a full run: the CAN driver logged the enable, the call
        never answered)."""
        from std_srvs.srv import Trigger
        client = self._clients.get(service)
        if client is None:
            client = self._clients[service] = self.node.create_client(Trigger, service)
        assert client.wait_for_service(timeout_sec=timeout), f'{service} not available'
        deadline = time.monotonic() + timeout
        futures = [client.call_async(Trigger.Request())]
        while True:
            wait = deadline - time.monotonic() if retry_after is None else \
                min(retry_after, deadline - time.monotonic())
            if self.spin_until(lambda: any(f.done() for f in futures), max(wait, 0.0)):
                return next(f for f in futures if f.done()).result()
            assert time.monotonic() < deadline, f'{service} did not answer'
            futures.append(client.call_async(Trigger.Request()))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()

"""run_node: a SIGTERM shutdown that lands between two executor waits is a clean exit."""
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

import leg_common.node_main as node_main


class Recorderish(Node):
    closed = False

    def __init__(self):
        super().__init__('recorderish')
        self.create_timer(0.001, lambda: None)

    def on_shutdown(self):
        Recorderish.closed = True


class ShutdownBetweenWaits(SingleThreadedExecutor):
    """rclpy's SIGTERM handler shuts the context down asynchronously; when that happens after
    spin()'s ok() check and before the next wait set is made, the wait set creation fails."""

    calls = 0

    def spin_once(self, timeout_sec=None):
        ShutdownBetweenWaits.calls += 1
        if ShutdownBetweenWaits.calls == 5:
            rclpy.shutdown()
        super().spin_once(timeout_sec)


def test_shutdown_between_waits_exits_0_and_runs_on_shutdown(tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setattr(node_main, 'SingleThreadedExecutor', ShutdownBetweenWaits)
    assert node_main.run_node(Recorderish, ['test']) == 0
    assert Recorderish.closed and ShutdownBetweenWaits.calls == 5

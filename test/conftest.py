"""Fixtures for tests that run real node processes (see leg_common.processes)."""
from __future__ import annotations

import os
import signal
import sys

import pytest

from leg_common.processes import NodeProcess, clean_shared_memory, ros_env
from leg_common.testing import next_domain_id


@pytest.fixture
def ros_domain() -> int:
    """A ROS_DOMAIN_ID of this test's own."""
    return next_domain_id()


@pytest.fixture
def node_env(ros_domain, tmp_path) -> dict:
    """Environment for node processes of this test: its domain, loopback discovery, its log folder."""
    log_dir = tmp_path / 'ros_log'
    log_dir.mkdir()
    return ros_env(ros_domain, log_dir)


@pytest.fixture
def ros_context(ros_domain, tmp_path):
    """An rclpy context in this test's domain; shut down after the test."""
    import rclpy

    os.environ.setdefault('ROS_LOG_DIR', str(tmp_path))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    yield context
    context.try_shutdown()


@pytest.fixture
def ros_probe(ros_context):
    """The test's own node in the test's domain (ros_probe.RosProbe); closed after the test."""
    sys.path.insert(0, os.path.dirname(__file__))   # --import-mode=importlib: the helper next door
    from ros_probe import RosProbe

    probe = RosProbe(ros_context)
    yield probe
    probe.close()


@pytest.fixture
def start_node(node_env, tmp_path):
    """``start_node('force_sensor_driver', '--ros-args', ...)`` starts a console script as a process.

    Every process still running at the end of the test gets SIGINT, then SIGKILL after 10 s.
    """
    processes: list[NodeProcess] = []

    def start(executable: str, *args: str, env: dict | None = None) -> NodeProcess:
        log = tmp_path / f'{executable}-{len(processes)}.log'
        process = NodeProcess([executable, *args], env or node_env, log)
        processes.append(process)
        return process

    yield start
    for process in processes:
        process.stop(signal.SIGINT)
    clean_shared_memory()

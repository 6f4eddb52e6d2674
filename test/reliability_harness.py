"""A drop trial through the real node processes with a fault relay in the loop.

The sim bridge runs in realtime mode (it steps on the wall clock whatever the other nodes do, as a
real leg would), slowed down by ``realtime_factor`` (default 0.1: 100 steps per wall second): at 1 kHz
the five processes and the probe (some 25,000 rclpy callbacks/s) cannot keep up on two cores and the
bridge would fall far behind its own clock. Every other node runs on the bridge's /clock, so the
controller's staleness timer and the bridge's command watchdog act in sim time; fault durations and
delays here are sim time too. (Wall-clock reaction times: bench/fault_injection.py.) Two relays in the probe process sit in the loop:

    leg_sim_bridge --/fi/voltage--> relay --/foot_load_cell/voltage--> force_sensor_driver
    force_sensor_driver --/fi/foot_force--> relay --/foot_force--> buffer_controller, trial_recorder

so a ``leg_drop_trials.faults.Fault`` can garble the load-cell input or the force stream. The probe
also records every command, phase, joint state and /diagnostics status with the wall time (and the
sim time) it arrived. Used by test/test_reliability_*.py and bench/fault_injection.py.
"""
from __future__ import annotations

import os
import signal
import threading
import time
from dataclasses import dataclass, field

from leg_common.processes import NodeProcess, clean_shared_memory, ros_env

from leg_drop_trials.faults import FORCE, VOLTAGE, Fault

RAW_VOLTAGE = '/fi/voltage'
RAW_FORCE = '/fi/foot_force'
NODES = ('leg_sim_bridge', 'force_sensor_driver', 'buffer_controller', 'trial_recorder')


@dataclass
class Record:
    commands: list = field(default_factory=list)     # (wall, sim, [hip, knee], mode)
    phases: list = field(default_factory=list)       # (wall, sim, phase)
    joints: list = field(default_factory=list)       # (stamp, [v_hip, v_knee])
    forces: list = field(default_factory=list)       # (wall, stamp_ns, force) on /foot_force
    diagnostics: list = field(default_factory=list)  # (wall, name, level, message)
    sim_time: float | None = None


class FaultTrial:
    """Start the node set, wire the probe, drop, inject; ``record`` holds what the probe saw."""

    def __init__(self, log_dir, domain_id: int, strategy: str = 'velocity_planning',
                 fault: Fault | None = None, bag_path=None, extra: dict | None = None,
                 env_extra: dict | None = None, realtime_factor: float = 0.1):
        self.log_dir = str(log_dir)
        os.makedirs(self.log_dir, exist_ok=True)
        self.domain_id = domain_id
        self.strategy = strategy
        self.fault = fault
        self.bag_path = str(bag_path) if bag_path else os.path.join(self.log_dir, 'bag')
        self.extra = extra or {}
        self.realtime_factor = realtime_factor
        self.env = ros_env(domain_id, os.path.join(self.log_dir, 'ros'), env_extra)
        self.processes: dict[str, NodeProcess] = {}
        self.record = Record()
        self._lock = threading.Lock()
        self._fault_delay: float | None = None
        self._fault_armed_at: float | None = None
        self.buffering_at: float | None = None      # wall time BUFFERING arrived
        self.buffering_sim: float | None = None     # sim time then
        self.events: dict[str, float] = {}

    # -- processes --------------------------------------------------------------------------------
    def command(self, name: str) -> list[str]:
        extra = [a for value in self.extra.get(name, ()) for a in ('-p', value)]
        if name == 'leg_sim_bridge':
            # The ideal motor: these tests time the fault reactions down to a standstill; the datasheet
            # actuator's zero-velocity hold (MIT kp = 0) creeps under the leg's weight instead
            # (test_leg_sim_bridge_realism.py), which no fault reaction can change.
            return ['leg_sim_bridge', '--ros-args', '-p', 'mode:=realtime', '-p', 'diagnostics_period:=0.1',
                    '-p', 'actuator.model:=ideal',
                    '-p', f'realtime_factor:={float(self.realtime_factor)!r}',
                    '-r', f'/foot_load_cell/voltage:={RAW_VOLTAGE}', *extra]
        if name == 'force_sensor_driver':
            return ['force_sensor_driver', '--ros-args', '-p', 'use_sim_time:=true',
                    '-r', f'/foot_force:={RAW_FORCE}', *extra]
        if name == 'buffer_controller':
            return ['buffer_controller', '--ros-args', '-p', 'use_sim_time:=true',
                    '-p', f'strategy:={self.strategy}', *extra]
        return ['trial_recorder', '--ros-args', '-p', 'use_sim_time:=true', '-p', f'bag_path:={self.bag_path}',
                '-p', f'trial.strategy:={self.strategy}', '-p', 'checkpoint_period:=0.1', *extra]

    def start_process(self, name: str) -> NodeProcess:
        process = NodeProcess(self.command(name), self.env, os.path.join(self.log_dir, f'{name}.log'))
        self.processes[name] = process
        return process

    # -- probe ------------------------------------------------------------------------------------
    def __enter__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from geometry_msgs.msg import Vector3Stamped
        from std_msgs.msg import Float64MultiArray, String
        from std_srvs.srv import Trigger

        from leg_common.qos import LATCHED_QOS, stream_qos

        self._Trigger = Trigger
        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context, domain_id=self.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = node = rclpy.create_node('fault_probe', context=self.context)
        qos = stream_qos()
        self._voltage_out = node.create_publisher(Vector3Stamped, '/foot_load_cell/voltage', qos)
        self._force_out = node.create_publisher(WrenchStamped, '/foot_force', qos)
        record = self.record

        def on_clock(m):
            record.sim_time = m.clock.sec + m.clock.nanosec * 1e-9

        def on_voltage(m):
            self._relay(VOLTAGE, m, self._voltage_out, _replace_voltage)

        def on_raw_force(m):
            self._relay(FORCE, m, self._force_out, None)

        def on_force(m):
            stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            record.forces.append((time.monotonic(), stamp, m.wrench.force.z))

        def on_command(mode):
            def callback(m):
                record.commands.append((time.monotonic(), record.sim_time, list(m.data), mode))
            return callback

        def on_phase(m):
            now = time.monotonic()
            record.phases.append((now, record.sim_time, m.data))
            if m.data == 'BUFFERING' and self.buffering_at is None:
                self.buffering_at = now
                self.buffering_sim = record.sim_time

        def on_joints(m):
            stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            record.joints.append((stamp, list(m.velocity[:2])))

        def on_diagnostics(m):
            now = time.monotonic()
            for s in m.status:
                record.diagnostics.append((now, s.name, s.level, s.message))

        node.create_subscription(Clock, '/clock', on_clock,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        node.create_subscription(Vector3Stamped, RAW_VOLTAGE, on_voltage, qos)
        node.create_subscription(WrenchStamped, RAW_FORCE, on_raw_force, qos)
        node.create_subscription(WrenchStamped, '/foot_force', on_force, qos)
        node.create_subscription(Float64MultiArray, '/leg_velocity_controller/commands',
                                 on_command('velocity'), qos)
        node.create_subscription(Float64MultiArray, '/leg_effort_controller/commands',
                                 on_command('effort'), qos)
        node.create_subscription(String, '/buffer_controller/phase', on_phase, LATCHED_QOS)
        node.create_subscription(JointState, '/joint_states', on_joints, qos)
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 100)
        self._drop = node.create_client(Trigger, '/leg_sim_bridge/drop')
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(node)
        self._spinning = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        return self

    def _spin(self):
        while self._spinning and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:               # shutting down
                if self._spinning:
                    raise

    def _relay(self, stage, message, publisher, replace):
        fault = self.fault if (self.fault is not None and self.fault.spec.stage == stage) else None
        if fault is None:
            publisher.publish(message)
            return
        now = self.record.sim_time        # fault durations are sim time
        if now is None:
            publisher.publish(message)
            return
        if self._fault_armed_at is not None and now >= self._fault_armed_at and fault.started_at is None:
            fault.start(now)
            self.events['fault_start'] = time.monotonic()
            self.events['fault_start_sim'] = now
        was_active = fault.active
        for item in fault.process(now, message, replace):
            publisher.publish(item)
        if was_active and not fault.active:
            self.events['fault_end'] = time.monotonic()
            self.events['fault_end_sim'] = now

    def __exit__(self, *exc):
        self.stop()
        self._spinning = False
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        self.context.try_shutdown()
        clean_shared_memory()

    def stop(self):
        """The loop first, the recorder last (it drains what it was sent)."""
        for name in ('leg_sim_bridge', 'force_sensor_driver', 'buffer_controller'):
            if name in self.processes:
                self.processes[name].send(signal.SIGINT)
        for name in ('leg_sim_bridge', 'force_sensor_driver', 'buffer_controller', 'trial_recorder'):
            if name in self.processes:
                self.processes[name].stop(signal.SIGINT, timeout=30.0)

    # -- the trial --------------------------------------------------------------------------------
    def wait(self, predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return
            for name, process in self.processes.items():
                if process.poll() is not None and name not in self.events.get('killed', ()):
                    raise RuntimeError(f'{name} exited ({process.poll()}):\n{process.output()[-2000:]}')
            time.sleep(0.01)
        raise TimeoutError(f'timed out after {timeout:g} s waiting for {what}')

    def start(self, timeout: float = 60.0) -> None:
        for name in ('trial_recorder', 'force_sensor_driver', 'buffer_controller', 'leg_sim_bridge'):
            self.start_process(name)
        self.wait(lambda: self._wired() and self._drop.service_is_ready(), timeout, 'the nodes to connect')
        self.events['wired'] = time.monotonic() + 0.5      # matched; a little later, surely delivered
        # The loop runs: commands come back for the sensor samples.
        self.wait(lambda: len(self.record.commands) > 100 and len(self.record.forces) > 100, timeout,
                  'commands from the loop')

    def _wired(self) -> bool:
        wanted = (('/foot_load_cell/voltage', 'force_sensor_driver'), (RAW_VOLTAGE, 'fault_probe'),
                  ('/foot_force', 'buffer_controller'), ('/foot_force', 'trial_recorder'),
                  (RAW_FORCE, 'fault_probe'), ('/joint_states', 'buffer_controller'),
                  ('/leg_velocity_controller/commands', 'leg_sim_bridge'),
                  ('/leg_velocity_controller/commands', 'trial_recorder'))
        for topic, subscriber in wanted:
            if not any(i.node_name == subscriber for i in self.node.get_subscriptions_info_by_topic(topic)):
                return False
        return True

    def drop(self, fault_delay: float | None = 0.05) -> None:
        """Release the leg; the fault (if any) starts ``fault_delay`` s (sim) after BUFFERING."""
        self._fault_delay = fault_delay
        deadline = time.monotonic() + 30.0
        while True:
            future = self._drop.call_async(self._Trigger.Request())
            self.wait(future.done, 30.0, 'the drop service')
            # The bridge refuses a drop until its loop is in lockstep (e.g. while it re-syncs after
            # a free-running start): ask again until it is.
            if future.result().success or 'not in lockstep' not in future.result().message \
                    or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        assert future.result().success, future.result().message
        self.events['dropped'] = time.monotonic()
        self.wait(lambda: self.buffering_at is not None, 30.0, 'BUFFERING')
        if fault_delay is not None:
            self._fault_armed_at = self.buffering_sim + fault_delay

    def kill(self, name: str, sig: int = signal.SIGKILL) -> float:
        """Signal a node now; returns the wall time (events: 'kill', 'kill_sim')."""
        self.events.setdefault('killed', []).append(name)
        now = time.monotonic()
        self.events['kill'] = now
        self.events['kill_sim'] = self.record.sim_time
        self.processes[name].send(sig)
        return now

    def wait_sim(self, seconds: float, timeout: float = 120.0) -> None:
        start = self.record.sim_time
        self.wait(lambda: self.record.sim_time >= start + seconds, timeout, f'{seconds} s of sim time')

    # -- views ------------------------------------------------------------------------------------
    # Views on sim time (the probe's latest /clock when a message arrived).
    def phases_after(self, t: float, until: float = float('inf')) -> list[tuple[float, str]]:
        return [(s, p) for _, s, p in list(self.record.phases) if s is not None and t <= s <= until]

    def commands_between(self, t0: float, t1: float = float('inf')) -> list[list[float]]:
        return [c for _, s, c, _ in list(self.record.commands) if s is not None and t0 <= s <= t1]

    def finish(self) -> None:
        """Mark the end of the trial (views stop here, before the harness stops the nodes)."""
        self.events['end'] = time.monotonic()
        self.events['end_sim'] = self.record.sim_time


def _replace_voltage(message, value):
    from geometry_msgs.msg import Vector3, Vector3Stamped
    return Vector3Stamped(header=message.header, vector=Vector3(z=float(value)))

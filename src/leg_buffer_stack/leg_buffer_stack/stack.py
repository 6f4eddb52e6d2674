"""``leg_buffer_stack``: the landing-buffer loop in ONE process, each sample handled to its command in
the sample's own callback.

It composes the project's nodes, unchanged in what they compute and publish: ``force_sensor_driver``
(voltage topic or CAN ADC frames), ``buffer_controller`` and, with ``motor_driver:=true`` (the robot),
``can_motor_driver``. Their parameters come from their own params-file sections as when they run alone.
The hot path is direct calls, no DDS hop inside the loop::

    voltage / ADC frame -> ForceSensorDriver.process_sample -> force_sink
        -> BufferControllerNode.take_pending_inputs (the step's joint states and IMU)
        -> BufferControllerNode.on_force_message -> BufferController.on_force (the core)
        -> command_sink (robot: CanMotorDriver.apply_command -> CAN frames) -> command topic
        -> then, for observers: /foot_force, ~/plan, ~/phase

In the sim the command topic is the loop's output to the bridge; on the robot it is published for
observers only, after the frames went out.

With ``sim_bridge:=true`` (lockstep simulation) ``leg_sim_bridge`` is composed too: the rig that stands
in for the leg, on the wall clock, in the same process and loop. Samples and commands still travel on
their topics -- Fast DDS delivers them inside the process, without a wake-up of another process -- so the
nodes and their contract are those of the separate processes; one wait set serves the bridge's command
topics (each command steps the rig) and the loop's inputs. A lockstep step then costs the physics, the
publishes and the controller, not two cross-process hand-overs (docs/architecture.md: 3.2 x real time
standing against 1.9 x with the bridge in a process of its own). Refused in realtime mode: the rig would
step in the loop's thread, so a late answer could never be seen. With ``trial_recorder:=true`` too (a
drop_trial) the trial's recorder is a node of the process as well: one process a trial, its callbacks at
the loop's executor turns.

The loop is not rclpy's executor: with three nodes (each with its parameter services, timers and
service servers) one ``spin_once`` rebuilds a wait set of ~40 entities in Python per callback, and at
four callbacks per 1 kHz step that alone took a core. ``spin`` waits on the hot entities only (/clock,
joint states, IMU, the voltage subscription or the CAN source's guard condition), takes everything
they hold in that order as raw CDR, decodes only the fields the callbacks read (``leg_common.cdr_view``:
building rclpy's Python messages was the next largest cost) and runs the nodes' own callbacks, then the
controller's stale-input check (its timer's job, here after every wake-up); every ``SERVICE_PERIOD``
(one executor turn costs about a millisecond here) it gives the
executor a non-blocking turn for the rest (timers, services, diagnostics). One thread, so the cores
never see two callbacks at once.

On the robot (``source: can`` on a socket interface, ``motor_driver:=true``) there is no reader thread
either: the loop waits in ``select`` on the ADC board's and the motors' CAN sockets and reads both
itself; the motor driver's joint states go to the controller in-process (no /joint_states hop), the
IMU is taken from DDS before each sample. With a reader thread per bus (the first design) the three
Python threads traded the GIL on every frame: the loop answered 1 kHz ADC frames p50 1.2 ms after
they arrived and lost a third of them, and under SCHED_FIFO nine in ten (bench/results/robot_path.md). Real-time options (``leg_common.realtime``) are applied after start-up,
when every thread exists. ``/diagnostics`` reports the sample-to-command time and the
collections that ran while the leg was falling or buffering.
"""
from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.parameter import Parameter

from leg_common.diagnostics import DiagnosticsPublisher
from leg_common.health import OK, WARN, StatusReport
from leg_common.hot_loop import SERVICE_PERIOD, spin_hot   # the executor's turn for services and timers
from leg_common.node_main import make_main
from leg_common.param_spec import ParameterValidationError
from leg_common.ros_params import compose_parameter_names, declare_parameters
from leg_common.stop_signals import install_stop_signals

from leg_buffer_control.controller import Phase

from .parameters import CONFIG_FILES, NODE_NAME, STACK_PARAMS
from leg_common.realtime import CollectorGate, LatencyRing, lock_memory, set_affinity, set_fifo_priority


CRITICAL_PHASES = ('FALLING', 'BUFFERING')
# The phases a touchdown starts the buffer from (a FAULT resuming BUFFERING is not a touchdown).
TOUCHDOWN_FROM = (Phase.ARMED, Phase.FALLING)
# The socket loop's sections (diagnostics ``loop_time_<section>_ms_per_s``): waiting in select, taking the
# DDS inputs, the ADC samples to their command frames, the motor replies to joint states, the staleness
# check and the motor watchdog, the executor's turn.
LOOP_SECTIONS = ('wait', 'dds_inputs', 'adc_samples', 'motor_replies', 'checks_watchdog', 'executor')
HOT_WAIT = 0.001            # [s] longest wait on the hot entities before checking the executor's turn


class LegBufferStack:
    """The composed nodes and the glue between them (not a node itself; ``node`` is its own). Run by
    ``leg_common.node_main`` as a composition: ``nodes``, ``spin``, ``on_shutdown``, ``destroy_node``."""

    NODE_NAME = NODE_NAME

    def __init__(self):
        from can_motor_driver.parameters import ALL_DRIVER_PARAMS
        from force_sensor_driver.driver_node import ForceSensorDriver
        from force_sensor_driver.parameters import DRIVER_PARAMS
        from leg_buffer_control.buffer_controller_node import BufferControllerNode
        from leg_buffer_control.parameters import BUFFER_CONTROLLER_PARAMS

        try:    # the simulation's packages (exec_depends; a robot install without them still runs the loop)
            from leg_sim_bridge.parameters import BRIDGE_PARAMS, SIM_PARAMS
        except ImportError:
            BRIDGE_PARAMS = SIM_PARAMS = ()
        try:
            from leg_drop_trials.parameters import RECORDER_PARAMS
        except ImportError:
            RECORDER_PARAMS = ()

        # A -p given to this process reaches every composed node: each knows the others' names.
        compose_parameter_names([spec.name for specs in (STACK_PARAMS, BUFFER_CONTROLLER_PARAMS, DRIVER_PARAMS,
                                                         ALL_DRIVER_PARAMS, BRIDGE_PARAMS, SIM_PARAMS, RECORDER_PARAMS)
                                 for spec in specs])

        # Only the controller runs on the node clock (sim time: its staleness check); the driver copies
        # its samples' stamps and this node reports on the steady clock: no /clock subscription for them.
        wall = [Parameter('use_sim_time', value=False)]
        self.node = Node(NODE_NAME, parameter_overrides=wall)
        self.params = p = declare_parameters(self.node, STACK_PARAMS, CONFIG_FILES)
        if p['motor_driver'] and p['sim_bridge']:
            self.node.destroy_node()
            raise ParameterValidationError(
                "parameters 'motor_driver' and 'sim_bridge' are both true: the commands go to the CAN motors "
                '(robot) or to the simulated leg, not both')
        if p['trial_recorder'] and not p['sim_bridge']:
            self.node.destroy_node()
            raise ParameterValidationError(
                "parameter 'trial_recorder' = true needs 'sim_bridge' = true: the recorder is composed only with "
                'the simulated leg, whose lockstep waits for it (on the robot it runs as a process of its own)')
        self.nodes: list[Node] = []
        self.bridge = self.recorder = None
        try:
            # The controller first: the executor serves its joint-state and IMU subscriptions before
            # the driver's voltage one when a step's samples are ready together.
            # With the CAN motor driver composed, its joint states go to the controller in-process.
            self.controller = BufferControllerNode(force_subscription=False,
                                                   joint_state_subscription=not p['motor_driver'])
            self.nodes.append(self.controller)
            self.driver = ForceSensorDriver(polled_can=True, parameter_overrides=wall)
            self.nodes.append(self.driver)
            self.motor = None
            if p['motor_driver']:
                from can_motor_driver.driver_node import CanMotorDriver
                self.motor = CanMotorDriver(command_subscriptions=False, polled_bus=True)
                self.nodes.append(self.motor)
                self.motor.joint_state_sink = self.controller.on_joint_state_message
            if p['sim_bridge']:
                self.bridge = self._compose_bridge(wall)
                self.nodes.append(self.bridge)
                self._record_loop_outputs()
            if p['trial_recorder']:
                self.recorder = self._compose_recorder(self.controller, self.bridge)
                self.nodes.append(self.recorder)
        except Exception:
            if self.recorder is not None:
                self.recorder.on_shutdown()       # a complete (empty) bag, not a folder without metadata
            self.destroy_node()
            raise
        self.nodes.append(self.node)
        if self.recorder is not None:
            # Last, in the executor's order too: its /clock subscription is ready at every turn, and an
            # executor turn serves one callback -- the others' timers and services come first. Last at
            # shutdown as well: it drains what the others sent, then closes the bag.
            self.nodes.remove(self.recorder)
            self.nodes.append(self.recorder)
            self.recorder.capture_parameters_of(self.nodes)
        self._phase = self.controller.core.phase
        self._sample_to_command = LatencyRing()
        self._touchdown_to_command_ns: int | None = None    # the last touchdown sample's, in the process
        self._entered = 0
        self._next_watchdog = 0.0
        self._take_inputs_per_sample = True    # the socket loop takes them itself, just before
        self._wakeups = [0, 0, 0]
        self._executor_turns = LatencyRing(1000)
        self._loop_time: dict[str, int] = {}
        self._loop_time_reported: tuple[float, dict[str, int]] = (time.monotonic(), {})
        self.driver.force_sink = self._on_force
        self.controller.command_sink = self._on_command
        self.gate = CollectorGate(CRITICAL_PHASES, p['gc_hold_while_buffering'])
        self.problems: dict[str, str] = {}
        install_stop_signals(self.node)
        DiagnosticsPublisher(self.node, self._health, p['diagnostics_period'])

    @staticmethod
    def _compose_bridge(wall):
        try:
            from leg_sim_bridge.bridge_node import LegSimBridge
            from leg_sim_bridge.lockstep import LOCKSTEP
        except ImportError as error:
            raise ParameterValidationError(f"parameter 'sim_bridge' = true needs the leg_sim_bridge package "
                                           f'({error})') from error

        # After the loop's nodes: its first samples (the reset pose, the primed steps) go out when the
        # loop's subscriptions exist, so the loop answers them at its first wait.
        bridge = LegSimBridge(parameter_overrides=wall)
        if bridge.mode != LOCKSTEP:
            bridge.on_shutdown()
            bridge.destroy_node()
            raise ParameterValidationError(
                f"parameter 'sim_bridge' = true needs leg_sim_bridge's mode lockstep (it is {bridge.mode!r}): "
                'composed, the rig would step in the loop\'s own thread and a late answer could never show; '
                'run leg_sim_bridge as a process of its own for realtime')
        return bridge

    @staticmethod
    def _compose_recorder(controller, bridge):
        try:
            from leg_drop_trials.recorder_node import TrialRecorder
        except ImportError as error:
            raise ParameterValidationError(f"parameter 'trial_recorder' = true needs the leg_drop_trials package "
                                           f'({error})') from error
        # On sim time as given (its log times); no pause after a take: its callbacks run in the loop's
        # thread, at the executor turns (every SERVICE_PERIOD), each draining all it has.
        return TrialRecorder(parameter_overrides=[Parameter('batch_period', value=0.0)],
                             trial_of_nodes=lambda: (controller.params['strategy'], bridge.sim.drop_height))

    def _record_loop_outputs(self) -> None:
        """With the bridge writing a part bag (``record.bag_path``, a drop_trial): the loop's outputs --
        /foot_force, the commands, the plan, the phase -- go into it as well, at the sim time of the step
        they answer, so the recorder takes none of them at 1 kHz through DDS (its largest cost in a
        lockstep trial after start-up)."""
        outputs = (*self.driver.output_publishers, *self.controller.output_publishers)
        if all([self.bridge.record_alongside(publisher, msgtype) for publisher, msgtype in outputs]):
            self.controller.republish_phase()     # latched: published at start-up, before the bag took it

    def apply_realtime_options(self) -> None:
        """After start-up, when the executor's and DDS's threads exist."""
        p = self.params
        if p['cpu'] >= 0:
            self._note('cpu', set_affinity([p['cpu']]))
        if p['realtime_priority']:
            self._note('realtime_priority', set_fifo_priority(p['realtime_priority']))
        if p['lock_memory']:
            self._note('lock_memory', lock_memory())
        if p['gc_freeze']:
            self.gate.freeze()
        applied = [k for k in ('cpu', 'realtime_priority', 'lock_memory', 'gc_freeze')
                   if (p[k] if k != 'cpu' else p[k] >= 0) and k not in self.problems]
        self.node.get_logger().info(
            f"one process: force_sensor_driver -> buffer_controller{' -> can_motor_driver' if self.motor else ''}"
            f"{' <-> leg_sim_bridge (lockstep)' if self.bridge else ''}{', trial_recorder' if self.recorder else ''}"
            f"; real-time options applied: {', '.join(applied) or 'none'}"
            + ''.join(f'; {k} NOT applied: {v}' for k, v in self.problems.items()))

    def _note(self, option: str, problem: str | None) -> None:
        if problem:
            self.problems[option] = problem
            self.node.get_logger().warning(f'{option} not applied: {problem}')

    # -- the hot path ----------------------------------------------------------------------------
    def hot_entities(self):
        """(subscriptions, guard conditions) of the loop, in the order a step's samples are served."""
        clock = getattr(self.controller._time_source, '_clock_sub', None)
        subscriptions = [s for s in (clock, *self.controller.input_subscriptions,
                                     self.driver.voltage_subscription) if s is not None]
        guards = [g for g in (self.driver.can_guard,) if g is not None]
        return subscriptions, guards

    def spin(self, executor) -> None:
        """``leg_common.node_main`` runs this instead of ``executor.spin()``."""
        from contextlib import ExitStack

        from leg_common import cdr_view
        from leg_common.take import kept_from_executor

        self.apply_realtime_options()      # now every thread (executor, DDS) exists
        subscriptions, guards = self.hot_entities()
        if self.bridge is not None:
            # The bridge's command topics first: a command steps the rig, whose samples are then ready
            # for the loop at the next wait.
            commands, timers = self.bridge.lockstep_hot_entities()
            self.bridge.loop_starts()
            spin_hot(self.nodes, executor, [*commands, *subscriptions], guards, timers=timers,
                     service_period=SERVICE_PERIOD, after_pass=self.controller.check_inputs, max_wait=HOT_WAIT)
            return
        if not self.driver.can_polled:
            # The sim (voltage topic) or a CAN interface without a socket: wait on the DDS entities and
            # the CAN reader thread's guard condition, the staleness check and the motor watchdog after
            # each wake-up.
            check_inputs = self.controller.check_inputs

            def after_pass():
                check_inputs()
                self._motor_watchdog(time.monotonic())
            spin_hot(self.nodes, executor, subscriptions, guards, service_period=SERVICE_PERIOD,
                     after_pass=after_pass, max_wait=HOT_WAIT)
            return
        decoders = []
        for subscription in subscriptions:
            kind = subscription.msg_type
            name = f"{kind.__module__.split('.')[0]}/msg/{kind.__name__}"
            decoders.append(cdr_view.DECODERS[name])
        with ExitStack() as held:
            for subscription in subscriptions:  # nothing is destroyed under the loop
                held.enter_context(subscription.handle)
            for node in self.nodes:
                held.enter_context(kept_from_executor(
                    node, [s for s in subscriptions if s in node._subscriptions]))
            self._spin_on_sockets(executor, list(zip(subscriptions, decoders)))

    def _spin_on_sockets(self, executor, subscriptions) -> None:
        """The robot: the ADC board's and the motors' CAN sockets, read in this one thread (select). The
        DDS inputs left (IMU; /clock under sim time; joint states when no motor driver is composed) are
        taken without waiting: before each ADC sample and at least every HOT_WAIT."""
        import select

        from leg_common.take import take_pending
        context = self.node.context
        driver, motor = self.driver, self.motor
        self._take_inputs_per_sample = False
        check_inputs = self.controller.check_inputs
        next_turn = last_sample = 0.0
        wakeups = self._wakeups = [0, 0, 0]     # timeouts, socket wake-ups, of which the motors' bus

        def take_dds_inputs():
            for subscription, decode in subscriptions:
                for data, _ in take_pending(subscription, raw=True):
                    subscription.callback(decode(data))

        # Where the loop's time goes, per section [ns], for /diagnostics (``loop_time_*_ms_per_s``).
        spent = self._loop_time = dict.fromkeys(LOOP_SECTIONS, 0)
        clock = time.perf_counter_ns
        while context.ok():
            adc = driver.can_fileno()
            motor_fd = motor.bus.fileno() if motor is not None else -1
            t0 = clock()
            readable = select.select([adc] if motor_fd < 0 else [adc, motor_fd], [], [], HOT_WAIT)[0]
            t1 = clock()
            wakeups[bool(readable)] += 1
            take_dds_inputs()
            t2 = clock()
            if adc in readable:
                driver.poll_can()               # each sample -> _on_force -> its command frames
            t3 = clock()
            if motor_fd >= 0 and motor_fd in readable:
                wakeups[2] += 1
                motor.poll_bus()                # replies -> /joint_states -> the controller
            t4 = clock()
            check_inputs()
            now = time.monotonic()
            self._motor_watchdog(now)
            t5 = clock()
            if adc in readable:
                last_sample = now
            # The executor's turn (services, timers, diagnostics: up to a millisecond) right after a
            # sample was answered, so it overlaps no ADC frame's answer; without samples at its period.
            if now >= next_turn and (adc in readable or now - last_sample > SERVICE_PERIOD):
                next_turn = now + SERVICE_PERIOD
                if motor is not None:
                    motor.bus.service(now)      # a broken motor bus closed and reopened
                executor.spin_once(timeout_sec=0.0)
                self._executor_turns.add(clock() - t5)
            t6 = clock()
            spent['wait'] += t1 - t0
            spent['dds_inputs'] += t2 - t1
            spent['adc_samples'] += t3 - t2
            spent['motor_replies'] += t4 - t3
            spent['checks_watchdog'] += t5 - t4
            spent['executor'] += t6 - t5

    def _motor_watchdog(self, now: float) -> None:
        # The CAN driver's watchdog (command timeout -> hold, keepalives that keep the motors in motor
        # mode) at its own period: one executor callback per SERVICE_PERIOD is far too few.
        if self.motor is not None and now >= self._next_watchdog:
            self._next_watchdog = now + self.motor.safety.tick_period
            self.motor.watchdog()

    def _on_force(self, message) -> None:
        self._entered = time.perf_counter_ns()
        controller = self.controller
        if self._take_inputs_per_sample:
            controller.take_pending_inputs()
        controller.on_force_message(message)
        phase = controller.core.phase
        if phase is not self._phase:
            self._phase = phase
            self.gate.update(phase.value)

    def _on_command(self, command) -> None:
        if self.motor is not None:
            self.motor.apply_command(command.mode, command.values)
        if self._entered:       # a sample's command (not the staleness check's FAULT hold)
            spent = time.perf_counter_ns() - self._entered
            self._sample_to_command.add(spent)
            if command.phase is Phase.BUFFERING and self._phase in TOUCHDOWN_FROM:
                self._touchdown_to_command_ns = spent     # the sample that started the buffer
            self._entered = 0

    # -- health ----------------------------------------------------------------------------------
    def _health(self) -> list[StatusReport]:
        values = {'samples': self._sample_to_command.count, 'gc_collections': self.gate.collections,
                  'gc_collections_falling_or_buffering': self.gate.collections_critical,
                  'motor_driver': self.motor is not None, 'sim_bridge': self.bridge is not None,
                  'trial_recorder': self.recorder is not None,
                  'wakeups_timeout': self._wakeups[0], 'wakeups_socket': self._wakeups[1],
                  'wakeups_motor_bus': self._wakeups[2],
                  **{f'{k}_problem': v for k, v in self.problems.items()}}
        now = time.monotonic()
        since, before = self._loop_time_reported
        spent = dict(self._loop_time)
        if now > since and spent:
            for section, total in spent.items():
                values[f'loop_time_{section}_ms_per_s'] = (total - before.get(section, 0)) / 1e6 / (now - since)
        self._loop_time_reported = (now, spent)
        turns = self._executor_turns.quantiles(0.5, 1.0)
        if turns:
            values['executor_turn_p50_us'], values['executor_turn_max_us'] = (v / 1e3 for v in turns)
        if self._touchdown_to_command_ns is not None:
            values['touchdown_sample_to_command_us'] = self._touchdown_to_command_ns / 1e3
        latencies = self._sample_to_command.quantiles(0.5, 0.99, 1.0)
        if latencies:
            for name, value in zip(('p50', 'p99', 'max'), latencies):
                values[f'sample_to_command_{name}_us'] = value / 1e3
        level = WARN if self.problems else OK
        text = 'real-time options not applied: ' + ', '.join(self.problems) if self.problems else 'running'
        return [StatusReport('loop', level, text, values)]

    def on_shutdown(self) -> None:
        self.gate.close()
        for node in self.nodes:
            hook = getattr(node, 'on_shutdown', None)
            if hook is not None:
                hook()

    def destroy_node(self) -> None:
        for node in self.nodes:
            node.destroy_node()
        self.nodes = []


main = make_main(LegBufferStack)

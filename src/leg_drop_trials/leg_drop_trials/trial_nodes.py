"""The node set of a trial, once: which executables, in which order, with which parameters, and what
"ready" means for each. Read by drop_trial's supervisor (processes and command lines), by the launch
files (``sim_trial.launch.py``, ``robot.launch.py``) and by the in-process path (``inprocess.load_cores``
takes the same trial parameters), so the three cannot drift apart. No rclpy here.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

from leg_common import interfaces

# Contract names: the interface table (leg_common.interfaces, docs/interfaces.md).
CLOCK = interfaces.CLOCK.name
VOLTAGE = interfaces.VOLTAGE.name
FOOT_FORCE = interfaces.FOOT_FORCE.name
JOINT_STATES = interfaces.JOINT_STATES.name
IMU = interfaces.IMU.name
VELOCITY_COMMANDS = interfaces.VELOCITY_COMMANDS.name
EFFORT_COMMANDS = interfaces.EFFORT_COMMANDS.name
PHASE = interfaces.PHASE.name
PLAN = interfaces.PLAN.name
CONTACT_WRENCH = interfaces.CONTACT_WRENCH.name
HIP_ODOMETRY = interfaces.HIP_ODOMETRY.name
DIAGNOSTICS = interfaces.DIAGNOSTICS.name
BRIDGE_STATE = interfaces.BRIDGE_STATE.name  # sensor_msgs/TimeReference, latched
DROP_SERVICE = '/leg_sim_bridge/drop'
CONTROLLER_RESET_SERVICE = '/buffer_controller/reset'

# What a simulated trial records (the bag) and what the robot's recorder records (no /sim ground truth).
SIM_RECORDED = (CLOCK, VOLTAGE, FOOT_FORCE, JOINT_STATES, IMU, VELOCITY_COMMANDS, EFFORT_COMMANDS, PHASE,
                PLAN, CONTACT_WRENCH, HIP_ODOMETRY)
ROBOT_RECORDED = (VOLTAGE, FOOT_FORCE, JOINT_STATES, IMU, VELOCITY_COMMANDS, EFFORT_COMMANDS, PHASE, PLAN,
                  DIAGNOSTICS)

# The bridge's own streams: in a supervised trial the bridge writes them into a part bag in-process
# (``record.bag_path``) and the recorder takes only the rest from DDS (leg_drop_trials.bag_merge).
BRIDGE_STREAMS = (CLOCK, JOINT_STATES, IMU, VOLTAGE, CONTACT_WRENCH, HIP_ODOMETRY)

# drop_trial only: how the supervisor runs the bridge (not part of what defines the trial).
RESYNC_QUIET = 0.25        # [s wall] bridge: quiet before (re-)entering lockstep (see TrialSupervisor)
# [s wall] bridge: no command for this long -> free-run. config/sim.yaml's 0.5 s is for a loop run by hand
# (a stopped controller must not freeze the sim); in a supervised trial a loop stalled that long by a CPU
# load is not gone: 1 of 100 trials of 20 default runs under a busy loop per core lost lockstep after a
# >0.5 s stall (load 11; caught by the lockstep check, run again). The supervisor's own timeouts and
# process checks find a loop that is really gone.
SUPERVISED_LOCKSTEP_TIMEOUT = 5.0


def _no_parameters(strategy, drop_height) -> dict:
    return {}


@dataclass(frozen=True)
class TrialNode:
    """One node of the set.

    ``trial(strategy, drop_height)`` gives the parameters that make the trial (the launch files pass
    substitutions, drop_trial and the in-process path numbers); ``supervised`` what drop_trial adds.
    Ready: the node subscribes every topic of ``listens`` (as soon as it runs) and of ``records`` (once
    their publishers exist) and offers ``services``. ``publishes``: the contract topics on which it is
    the one and only publisher during a trial.
    """
    package: str
    executable: str
    wave: int                         # started once every node of the waves before it is ready
    sim_time: bool
    listens: tuple[str, ...] = ()
    records: tuple[str, ...] = ()
    publishes: tuple[str, ...] = ()
    services: tuple[str, ...] = ()
    trial: Callable[[Any, Any], dict] = _no_parameters
    supervised: dict = field(default_factory=dict)
    takes_params_files: bool = True
    # A process that composes several nodes (leg_buffer_stack): the ROS node names it holds, and which
    # of them publishes each topic of ``publishes`` (default: the node named like the executable).
    members: tuple[str, ...] = ()
    publisher_of: dict = field(default_factory=dict)
    # The ROS node name when it is not the executable's (``-r __node:=``): leg_drop's own recorder
    # beside a user's trial_recorder.
    node_name: str = ''
    # The topics it writes into a part bag of its own in a supervised trial (``record.bag_path``): the
    # recorder does not take them from DDS (leg_drop_trials.bag_merge joins the bags).
    writes: tuple[str, ...] = ()

    @property
    def node_names(self) -> tuple[str, ...]:
        return (self.node_name or self.executable, *self.members)

    def parameters(self, strategy, drop_height, extra: dict | None = None) -> dict:
        values = {'use_sim_time': True} if self.sim_time else {}
        values.update(self.trial(strategy, drop_height))
        values.update(extra or {})
        return values

    def command(self, strategy: str, drop_height: float, params_files: Sequence[str] = (),
                extra: dict | None = None) -> list[str]:
        """The console-script command line drop_trial runs (``--ros-args --params-file … -p …``)."""
        files = [a for path in params_files for a in ('--params-file', path)] if self.takes_params_files \
            else []
        values = self.parameters(strategy, float(drop_height), {**self.supervised, **(extra or {})})
        rename = ['-r', f'__node:={self.node_name}'] if self.node_name else []
        return [self.executable, '--ros-args', *rename, *files,
                *(a for name, value in values.items() for a in ('-p', f'{name}:={_ros_arg(value)}'))]


def _ros_arg(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)          # a double must look like one: 9.0, not 9
    return str(value)


# touchdown.drop_height's lower bound: a drop from 0 mm (leg set down) has no fall to derive a speed from;
# the fallback then is the smallest height, whose speed touchdown.min_speed clamps anyway.
MIN_TOUCHDOWN_HEIGHT = 0.001      # [m]


def controller_trial_parameters(strategy, drop_height) -> dict:
    """buffer_controller: the strategy; the fallback touchdown speed sqrt(2 g h) when no fall was seen."""
    if isinstance(drop_height, (int, float)):          # a launch substitution passes through
        drop_height = max(float(drop_height), MIN_TOUCHDOWN_HEIGHT)
    return {'strategy': strategy, 'touchdown.drop_height': drop_height}


def sim_trial_parameters(strategy, drop_height) -> dict:
    return {'drop.height': drop_height}


def recorder_trial_parameters(strategy, drop_height) -> dict:
    return {'trial.strategy': strategy, 'trial.drop_height': drop_height}


RECORDER = TrialNode('leg_drop_trials', 'trial_recorder', wave=0, sim_time=True, listens=(CLOCK,),
                     records=SIM_RECORDED, trial=recorder_trial_parameters, takes_params_files=False)
FORCE_SENSOR_DRIVER = TrialNode('force_sensor_driver', 'force_sensor_driver', wave=0, sim_time=True,
                                listens=(VOLTAGE,), publishes=(FOOT_FORCE,))
BUFFER_CONTROLLER = TrialNode('leg_buffer_control', 'buffer_controller', wave=0, sim_time=True,
                              listens=(FOOT_FORCE, JOINT_STATES, IMU),
                              publishes=(VELOCITY_COMMANDS, EFFORT_COMMANDS, PHASE, PLAN),
                              services=(CONTROLLER_RESET_SERVICE,), trial=controller_trial_parameters)
# The bridge last: it free-runs until the loop answers, and every free-run sample still queued in the
# driver/controller after it re-enters lockstep would leave one more command in flight for the rest of
# the run (commands applied steps late). Started once the others listen, that phase stays short.
# Its diagnostics at 5 Hz in a trial (1 Hz is the default): the loop figures (step jitter and rate, over
# the drop) come from its last report in the bag, which must fall after the end of a 1 s trial.
SIM_BRIDGE = TrialNode('leg_sim_bridge', 'leg_sim_bridge', wave=1, sim_time=False,
                       listens=(VELOCITY_COMMANDS, EFFORT_COMMANDS),
                       publishes=(CLOCK, JOINT_STATES, IMU, VOLTAGE, CONTACT_WRENCH, HIP_ODOMETRY, BRIDGE_STATE),
                       services=(DROP_SERVICE,), trial=sim_trial_parameters, writes=BRIDGE_STREAMS,
                       supervised={'lockstep.resync_quiet': RESYNC_QUIET, 'lockstep.timeout': SUPERVISED_LOCKSTEP_TIMEOUT,
                                   'diagnostics_period': 0.2})

SIM_TRIAL_NODES = (RECORDER, FORCE_SENSOR_DRIVER, BUFFER_CONTROLLER, SIM_BRIDGE)

# leg_drop on a node set started by hand: the loop nodes run already (the user's), leg_drop starts only a
# recorder of its own, named apart from a trial_recorder the user may run for the whole session.
ATTACHED_RECORDER = replace(RECORDER, node_name='leg_drop_recorder')
ATTACHED_TRIAL_NODES = (ATTACHED_RECORDER, FORCE_SENSOR_DRIVER, BUFFER_CONTROLLER, SIM_BRIDGE)

# The same loop in one process (drop_trial --loop stack): the driver's and the controller's nodes inside
# leg_buffer_stack, the force sample handed over in-process (so nobody subscribes /foot_force but the
# recorder).
LEG_BUFFER_STACK = TrialNode('leg_buffer_stack', 'leg_buffer_stack', wave=0, sim_time=True,
                             listens=(VOLTAGE, JOINT_STATES, IMU),
                             publishes=(FOOT_FORCE, VELOCITY_COMMANDS, EFFORT_COMMANDS, PHASE, PLAN),
                             services=(CONTROLLER_RESET_SERVICE,), trial=controller_trial_parameters,
                             members=('force_sensor_driver', 'buffer_controller'),
                             publisher_of={FOOT_FORCE: 'force_sensor_driver', VELOCITY_COMMANDS: 'buffer_controller',
                                           EFFORT_COMMANDS: 'buffer_controller', PHASE: 'buffer_controller',
                                           PLAN: 'buffer_controller'})
STACK_TRIAL_NODES = (RECORDER, LEG_BUFFER_STACK, SIM_BRIDGE)
# leg_drop on a leg_buffer_stack started by hand (the bridge a process of its own, or composed into it
# with sim_bridge:=true: the same node names either way).
ATTACHED_STACK_NODES = (ATTACHED_RECORDER, LEG_BUFFER_STACK, SIM_BRIDGE)


def for_node(node_name: str, values: dict) -> dict:
    """``-p node:name:=value`` (rcl): a parameter for one node of a composed process only."""
    return {f'{node_name}:{name}': value for name, value in values.items()}


def composed_trial_parameters(strategy, drop_height) -> dict:
    return {**controller_trial_parameters(strategy, drop_height),
            **for_node(SIM_BRIDGE.executable, SIM_BRIDGE.trial(strategy, drop_height)),
            **for_node(RECORDER.executable, RECORDER.trial(strategy, drop_height))}


# The loop, the rig and the recorder in one process (drop_trial --loop composed, lockstep only):
# leg_buffer_stack with sim_bridge:=true and trial_recorder:=true, the samples and the commands on their
# topics inside the process, the loop's outputs written into the bridge's part bag beside its streams (the
# recorder takes the rest). Parameters for one composed node are addressed to it (``leg_sim_bridge:name``,
# ``trial_recorder:name``): the stack's own node and the controller declare ``diagnostics_period`` too.
# Wired once the recorder subscribed /diagnostics too: every other topic it would wait for is written
# in-process, and /clock is the controller's subscription as well (without it the trial was "wired"
# before the recorder existed: a stranger found then stopped the process before any bag was opened).
COMPOSED_LOOP = replace(
    LEG_BUFFER_STACK, listens=RECORDER.listens, records=RECORDER.records + (DIAGNOSTICS,),
    publishes=LEG_BUFFER_STACK.publishes + SIM_BRIDGE.publishes,
    services=LEG_BUFFER_STACK.services + SIM_BRIDGE.services, trial=composed_trial_parameters,
    supervised={'sim_bridge': True, 'trial_recorder': True,
                **for_node(SIM_BRIDGE.executable, SIM_BRIDGE.supervised)},
    members=LEG_BUFFER_STACK.members + (SIM_BRIDGE.executable, RECORDER.executable),
    publisher_of={**LEG_BUFFER_STACK.publisher_of, **{t: SIM_BRIDGE.executable for t in SIM_BRIDGE.publishes}},
    writes=BRIDGE_STREAMS + LEG_BUFFER_STACK.publishes)      # the loop's outputs too (stack.py)
COMPOSED_TRIAL_NODES = (COMPOSED_LOOP,)
TRIAL_NODES_OF_LOOP = {'nodes': SIM_TRIAL_NODES, 'stack': STACK_TRIAL_NODES, 'composed': COMPOSED_TRIAL_NODES}


def _robot(node: TrialNode, **changes) -> TrialNode:
    return replace(node, sim_time=False, **changes)


def _robot_recorder_parameters(strategy, drop_height) -> dict:
    return {'topics': list(ROBOT_RECORDED), **recorder_trial_parameters(strategy, drop_height)}


# On the robot (robot.launch.py): the wall clock, the CAN motor driver instead of the bridge.
ROBOT_NODES = (
    _robot(RECORDER, records=ROBOT_RECORDED, listens=(), trial=_robot_recorder_parameters),
    _robot(FORCE_SENSOR_DRIVER),
    _robot(BUFFER_CONTROLLER),
    TrialNode('can_motor_driver', 'can_motor_driver', wave=1, sim_time=False,
              listens=(VELOCITY_COMMANDS, EFFORT_COMMANDS), publishes=(JOINT_STATES,)),
)
ROBOT_EMULATOR = TrialNode('can_motor_driver', 'can_motor_emulator', wave=0, sim_time=False)


def node(executable: str, nodes: Sequence[TrialNode] = SIM_TRIAL_NODES) -> TrialNode:
    for entry in nodes:
        if entry.executable == executable:
            return entry
    raise KeyError(executable)


def expected_publishers(nodes: Sequence[TrialNode] = SIM_TRIAL_NODES) -> dict[str, str]:
    """{contract topic: the one node that publishes it}."""
    return {topic: entry.publisher_of.get(topic, entry.executable) for entry in nodes for topic in entry.publishes}

"""Parameters of leg_buffer_stack's own node (the composed nodes keep theirs, from their own files)."""
from __future__ import annotations

from leg_common.param_spec import ParamSpec

NODE_NAME = 'leg_buffer_stack'
CONFIG_FILES = ('leg_buffer_stack.yaml',)

STACK_PARAMS = (
    ParamSpec('motor_driver', 'bool', 'compose can_motor_driver too (robot); false: commands go out on the '
              'command topics (sim bridge)'),
    ParamSpec('sim_bridge', 'bool', 'compose leg_sim_bridge too (simulation, lockstep only): the rig steps in '
              'this process, samples and commands on the same topics through DDS inside the process'),
    ParamSpec('trial_recorder', 'bool', "compose trial_recorder too (with sim_bridge: a drop trial's bag written "
              "in this process; its batch_period 0, it drains at the loop's executor turns)"),
    ParamSpec('realtime_priority', 'integer', 'SCHED_FIFO priority of every thread (0 = normal scheduling)',
              0, 98),
    ParamSpec('lock_memory', 'bool', 'mlockall(MCL_CURRENT | MCL_FUTURE) after start-up'),
    ParamSpec('cpu', 'integer', 'pin every thread to this CPU (-1 = no pinning)', -1, 1023),
    ParamSpec('gc_freeze', 'bool', 'gc.freeze() after start-up: start-up objects never scanned again'),
    ParamSpec('gc_hold_while_buffering', 'bool', 'no garbage collection while FALLING and BUFFERING'),
    ParamSpec('diagnostics_period', 'double', 'period of the loop report on /diagnostics', 0.05, 60.0, unit='s'),
)

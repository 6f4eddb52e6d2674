"""Parameters of the trial_recorder node (values in config/trial_recorder.yaml), without rclpy.

All read-only: the bag's name, topics and metadata are fixed when the recording starts.
"""
from __future__ import annotations

from leg_common.param_spec import ParameterSet, ParamSpec

RECORDER_PARAMS = ParameterSet((
    ParamSpec('topics', 'string_array',
              "topics to record: '*' (every topic of the interface table, leg_common.interfaces), "
              "'/topic' (type from the contract or the graph) or '/topic pkg/msg/Type'"),
    ParamSpec('output_dir', 'string', 'folder that receives one bag folder per trial'),
    ParamSpec('bag_path', 'string', "explicit bag folder; '' = <output_dir>/<UTC>_<strategy>_<height>mm"),
    ParamSpec('trial.strategy', 'string', 'strategy under test (bag name and metadata)'),
    ParamSpec('trial.drop_height', 'double', 'drop height of the trial (bag name and metadata)', 0.0, 10.0,
              unit='m'),
    ParamSpec('trial.description', 'string', 'free text stored in the metadata'),
    ParamSpec('trial.metadata_file', 'string',
              "JSON file with more metadata (resolved rig/sensor/controller parameters); '' = none"),
    ParamSpec('batch_period', 'double', 'after taking what DDS holds, wait this long before the next take '
              '(each wake-up is an executor turn of about a millisecond; the queues hold the messages)',
              0.0, 1.0, unit='s'),
    ParamSpec('queue_depth', 'integer', 'subscription history depth (the recorder is not in the loop: '
              'a deep queue rides out bursts)', 10, 1000000),
    ParamSpec('checkpoint_period', 'double', 'write pending data to disk this often (bounds the loss on '
              'SIGKILL)', 0.05, 60.0, unit='s'),
    ParamSpec('discovery_period', 'double', 'look for publishers of configured topics this often', 0.02,
              10.0, unit='s'),
    ParamSpec('sensor_data_qos', 'bool', 'subscribe best effort (matches best-effort publishers too)'),
    ParamSpec('diagnostics_period', 'double', 'diagnostics publish period', 0.1, 60.0, unit='s'),
    ParamSpec('realtime_priority', 'integer', 'SCHED_FIFO priority of the recorder\'s DDS threads (its Python thread stays normal; 0 = normal; '
              'realtime trials: below the loop, above the rest of the machine)', 0, 98),
))

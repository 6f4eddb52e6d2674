"""Drop trials of the leg buffer node set.

Pure modules (no rclpy, no ROS messages): ``topics``, ``cdr``, ``clock_map``, ``naming``, ``bag``,
``recovery``, ``bag_reader``, ``analysis``, ``figures``, ``report``, ``inprocess``, ``paper``.
Nodes / processes: ``recorder_node`` (trial_recorder), ``drop_trial`` (the main job), ``report_cli``.
"""

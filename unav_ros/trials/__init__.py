"""
Closed-loop trials: a simulated traveller who follows the spoken prompts.

:mod:`~unav_ros.trials.grammar` (what the traveller understands),
:mod:`~unav_ros.trials.traveller` (how they move and err),
:mod:`~unav_ros.trials.judge` (every prompt against the true pose),
:mod:`~unav_ros.trials.scenario` (seeded starts, destinations and mistakes) and
:mod:`~unav_ros.trials.metrics` (the batch table) are ROS-free;
:mod:`~unav_ros.trials.runner` closes the loop through the real nodes in simulated
time and :mod:`~unav_ros.trials.cli` is ``unav trial``.
"""

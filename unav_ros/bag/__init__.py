"""
Recording and replay in rosbag2 (ROS 2 Jazzy) format, without the ROS 2 CLI.

* :func:`read_bag` / :func:`read_bag_raw` / :func:`bag_info` / :func:`write_bag`
  / :class:`BagWriter` (:mod:`unav_ros.bag.bagfile`): bags through ``rosbags``.
* :func:`iter_frames` / :func:`read_ground_truth` (:mod:`unav_ros.bag.frames`):
  a bag's camera frames and ground-truth poses for in-process evaluation.
* :func:`images_to_bag` (:mod:`unav_ros.bag.from_images`): image folder + CSV -> bag.
* :func:`play_bag` / :class:`BagPlayer` (:mod:`unav_ros.bag.play`, optionally
  publishing the bag's time on ``/clock``) and :func:`record_bag` /
  :class:`BagRecorder` (:mod:`unav_ros.bag.record`): rclpy.

New bags are MCAP (Jazzy's default storage) unless ``storage='sqlite3'``.
"""

from unav_ros.bag.bagfile import (bag_info, BagError, BagMessage, BagWriter, RawBagMessage,
                                  read_bag, read_bag_raw, write_bag)
from unav_ros.bag.frames import (Frame, ground_truth_at, ground_truth_msg, GroundTruthPose,
                                 iter_frames, read_ground_truth)
from unav_ros.bag.from_images import images_to_bag, InputError
from unav_ros.bag.msgtypes import BagTypeError, GROUND_TRUTH_TOPIC, IMAGE_TOPIC
from unav_ros.bag.play import BagPlayer, play_bag, PlayStats
from unav_ros.bag.record import BagRecorder, record_bag, RecordStats

__all__ = ['bag_info', 'BagError', 'BagMessage', 'BagPlayer', 'BagRecorder', 'BagTypeError',
           'BagWriter', 'Frame', 'GROUND_TRUTH_TOPIC', 'ground_truth_at', 'ground_truth_msg',
           'GroundTruthPose', 'images_to_bag', 'IMAGE_TOPIC', 'InputError', 'iter_frames',
           'play_bag', 'PlayStats', 'RawBagMessage', 'read_bag', 'read_bag_raw',
           'read_ground_truth', 'record_bag', 'RecordStats', 'write_bag']

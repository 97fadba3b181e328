# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""MCAP rosbag2 tooling: read, write (atomically), play, record, and pack videos/images into bags.

Reading and writing use no ROS runtime (rosbags + mcap); only :mod:`.play` and :mod:`.record` need
rclpy.
"""

from .reader import BagReader, TopicInfo
from .typestore import get_typestore
from .writer import BagWriter

__all__ = ["BagReader", "BagWriter", "TopicInfo", "get_typestore"]

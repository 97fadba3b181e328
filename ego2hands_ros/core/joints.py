# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The project's 21-keypoint order and skeleton, and MANO's native joint order.

Output order everywhere (OpenPose / FreiHAND / MediaPipe): 0 wrist; 1-4 thumb (CMC, MCP, IP, tip);
5-8 index (MCP, PIP, DIP, tip); 9-12 middle; 13-16 ring; 17-20 pinky.  MANO's native 16 joints are
0 wrist; 1-3 index; 4-6 middle; 7-9 pinky; 10-12 ring; 13-15 thumb; its fingertips are mesh
vertices.
"""

from __future__ import annotations

NUM_KEYPOINTS = 21

KEYPOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "thumb_cmc",
    "thumb_mcp",
    "thumb_ip",
    "thumb_tip",
    "index_mcp",
    "index_pip",
    "index_dip",
    "index_tip",
    "middle_mcp",
    "middle_pip",
    "middle_dip",
    "middle_tip",
    "ring_mcp",
    "ring_pip",
    "ring_dip",
    "ring_tip",
    "pinky_mcp",
    "pinky_pip",
    "pinky_dip",
    "pinky_tip",
)

#: Parent of each keypoint in the 21-point skeleton (-1 for the wrist).
PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 0, 13, 14, 15, 0, 17, 18, 19)

#: (parent, child) bones of the 21-point skeleton, 20 of them.
BONES: tuple[tuple[int, int], ...] = tuple((p, c) for c, p in enumerate(PARENTS) if p >= 0)

#: Finger chains in the 21 order, thumb..pinky, each from its base joint to its tip.
FINGERS: tuple[tuple[int, int, int, int], ...] = (
    (1, 2, 3, 4),
    (5, 6, 7, 8),
    (9, 10, 11, 12),
    (13, 14, 15, 16),
    (17, 18, 19, 20),
)

WRIST = 0
MIDDLE_MCP = 9
#: The "key bone" that fixes scale in canonical poses: wrist -> middle MCP.
KEY_BONE = (WRIST, MIDDLE_MCP)

#: MANO native order (16 joints + 5 tips appended as 16..20, thumb..pinky) -> the project's 21
# order.
MANO_TO_OPENPOSE: tuple[int, ...] = (
    0,
    13,
    14,
    15,
    16,
    1,
    2,
    3,
    17,
    4,
    5,
    6,
    18,
    10,
    11,
    12,
    19,
    7,
    8,
    9,
    20,
)

#: MANO fingertip vertex ids of the right-hand mesh, thumb..pinky.
MANO_TIP_VERTICES: tuple[int, ...] = (745, 317, 444, 556, 673)

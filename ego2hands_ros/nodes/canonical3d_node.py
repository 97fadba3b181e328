"""Stage 3 node: HandPoses2D -> HandPoses3DCanonical (root-relative, key-bone-normalised joints).

Subscribes ``hands/poses2d``; publishes ``hands/canonical3d``. The network input is re-rendered from the
2D keypoints mapped into each hand's 56x56 heatmap frame (as the authors' code does); heatmaps in the
message are validated but not needed. Parameters: fields of
:class:`~ego2hands_ros.core.canonical3d.Canonical3DConfig`.
"""

from __future__ import annotations

import numpy as np
from ego2hands_msgs.msg import HandPoses2D, HandPoses3DCanonical

from .. import msgconv
from ..core.canonical3d import Canonical3DConfig, Canonical3DEstimator
from ..core.errors import InputError
from ..core.pose2d import HEATMAP_SIZE, heatmap_crop
from ..core.types import HandPose3DCanonical, HandSide
from .base import STAGE_QOS, StageNode, header_stamp, run_node
from .params import declare_config


def keypoints_to_heatmap_frame(pose) -> np.ndarray:
    """(21, 2) image keypoints -> the 56x56 heatmap frame of the hand crop (mirrored for left hands)."""
    if pose.crop_to_image is not None:
        a = np.vstack([np.asarray(pose.crop_to_image, float).reshape(2, 3), [0, 0, 1]])
        if abs(np.linalg.det(a)) < 1e-12:
            raise InputError("crop_to_image is singular")
        inv = np.linalg.inv(a)[:2]
        return pose.keypoints @ inv[:, :2].T + inv[:, 2]
    valid = pose.confidence > 0
    if valid.sum() < 2:
        raise InputError("fewer than 2 valid keypoints and no crop transform")
    kp = pose.keypoints[valid]
    box = np.array([kp[:, 0].min(), kp[:, 1].min(), kp[:, 0].max() + 1, kp[:, 1].max() + 1])
    return heatmap_crop(box, pose.side, 1.25).to_crop(pose.keypoints)


class Canonical3DNode(StageNode):
    def __init__(self, **kwargs):
        super().__init__("canonical3d_node", **kwargs)
        self.cfg = declare_config(self, Canonical3DConfig)
        self.estimator = Canonical3DEstimator(self.cfg)
        self.pub = self.create_publisher(HandPoses3DCanonical, "hands/canonical3d", STAGE_QOS)
        self.create_subscription(HandPoses2D, "hands/poses2d", self.on_poses, STAGE_QOS)
        self.get_logger().info(f"canonical3d ready ({self.estimator.weights_path})")

    def on_poses(self, msg: HandPoses2D) -> None:
        if self.check_stamp(header_stamp(msg)):
            self.submit(msg)

    def process(self, msg: HandPoses2D) -> None:
        poses = msgconv.poses2d_from_msg(msg, expect_heatmap_size=HEATMAP_SIZE)
        hands = []
        if poses:
            uv = np.stack([keypoints_to_heatmap_frame(p) for p in poses])
            conf = np.stack([p.confidence for p in poses])
            is_left = np.array([p.side == HandSide.LEFT for p in poses])
            joints = self.estimator.predict_from_keypoints(uv, conf, is_left)
            hands = [HandPose3DCanonical(p.side, j, p.confidence) for p, j in zip(poses, joints)]
        self.pub.publish(msgconv.canonical_msg(self.f, msgconv.copy_header(self.f, msg.header), hands))
        self.published(header_stamp(msg))


def main(args=None) -> None:
    run_node(Canonical3DNode, args)


if __name__ == "__main__":
    main()

# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 2 node: Image + HandSegmentation -> HandPoses2D (21 keypoints + 56x56 heatmaps per hand).

Subscribes ``camera/image_raw`` (sensor-data QoS) and ``hands/segmentation``, matched by stamp;
publishes ``hands/poses2d``. Parameters: the fields of
:class:`~ego2hands_ros.core.pose2d.Pose2DConfig` plus ``publish_heatmaps``.
"""

from __future__ import annotations

from ego2hands_msgs.msg import HandPoses2D, HandSegmentation
from sensor_msgs.msg import Image

from .. import msgconv
from ..msgconv import stamp_ns
from ..core.pose2d import Pose2DConfig, create_pose_estimator
from .base import STAGE_QOS, StageNode, StampSync, run_node
from .params import declare_config


class Pose2DNode(StageNode):
    image_input = True

    def __init__(self, **kwargs):
        super().__init__("pose2d_node", **kwargs)
        self.cfg = declare_config(self, Pose2DConfig, apply=self.apply_config)
        self.publish_heatmaps = self.declare_extra(
            "publish_heatmaps",
            False,
            "include the 21x56x56 heatmaps in hands/poses2d (264 KB per hand; a debug output: "
            "stage 3 "
            "uses them only with input:=heatmaps)",
            read_only=False,
            apply=lambda v: setattr(self, "publish_heatmaps", bool(v)),
        )
        self.estimator = None
        self.sync = StampSync(2, lambda stamp, img, seg: self.submit(img, seg))
        self.pub = self.create_publisher(HandPoses2D, "hands/poses2d", STAGE_QOS)
        self.start()

    def build(self) -> None:
        self.estimator = create_pose_estimator(self.cfg)
        self.get_logger().info(f"pose2d backend {self.cfg.backend!r} ready")

    def teardown(self) -> None:
        self.estimator = None

    def create_inputs(self) -> list:
        return [
            self.create_image_subscription(self.on_image),
            self.create_subscription(
                HandSegmentation, "hands/segmentation", self.on_seg, STAGE_QOS
            ),
        ]

    def apply_config(self, cfg: Pose2DConfig) -> None:
        """Apply a run-time parameter change: a new estimator from the new config."""
        self.cfg = cfg
        if self.built:
            self.build()

    def on_image(self, msg: Image) -> None:
        self.sync.add(0, stamp_ns(msg.header), msg)

    def on_seg(self, msg: HandSegmentation) -> None:
        stamp = stamp_ns(msg.header)
        if self.check_stamp(stamp):
            self.sync.add(1, stamp, msg)

    def process(self, img_msg: Image, seg: HandSegmentation) -> None:
        img = msgconv.any_image_to_array(img_msg)
        dets = msgconv.segmentation_from_msg(seg, with_masks=self.cfg.backend != "mediapipe")
        self.estimator.render_heatmaps = self.publish_heatmaps  # nobody else reads them
        poses = self.estimator(img, dets) if dets else []
        hdr = msgconv.copy_header(self.f, seg.header)
        out = msgconv.poses2d_msg(
            self.f, hdr, poses, img.shape[1], img.shape[0], include_heatmaps=self.publish_heatmaps
        )
        self.pub.publish(out)
        self.published(stamp_ns(seg.header))


def main(args: list[str] | None = None) -> None:
    run_node(Pose2DNode, args)


if __name__ == "__main__":
    main()

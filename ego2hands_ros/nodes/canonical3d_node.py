# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 3 node: HandPoses2D -> HandPoses3DCanonical (root-relative, key-bone-normalised joints).

Subscribes ``hands/poses2d`` and ``camera/camera_info`` (newest; for the crops' viewing rays);
publishes ``hands/canonical3d``. ``source`` picks the joints: MediaPipe's world landmarks carried
on the 2D poses (``mediapipe``, the default), the paper's network, whose input is re-rendered from
the 2D keypoints mapped into each hand's 56x56 heatmap frame as the authors' code does
(``network``; also every hand without world landmarks), or a blend (``fused``); each output hand's
``source`` says which it got. Heatmaps in the message are validated but not needed. Parameters:
fields of :class:`~ego2hands_ros.core.canonical3d.Canonical3DConfig`.
"""

from __future__ import annotations

from ego2hands_msgs.msg import HandPoses2D, HandPoses3DCanonical

from .. import msgconv
from ..msgconv import stamp_ns
from ..core.canonical3d import Canonical3DConfig, Canonical3DEstimator
from ..core.canonical3d.poses import predict_canonical
from ..core.geometry import HEATMAP_SIZE
from .base import STAGE_QOS, StageNode, run_node
from .params import declare_config


class Canonical3DNode(StageNode):
    def __init__(self, **kwargs):
        super().__init__("canonical3d_node", **kwargs)
        self.cfg = declare_config(self, Canonical3DConfig, apply=self.apply_config)
        self.estimator = None
        self.pub = self.create_publisher(HandPoses3DCanonical, "hands/canonical3d", STAGE_QOS)
        # K gives each crop's viewing ray (the network predicts in the crop's frame); without it
        # the crops are taken as centred on the optical axis.
        self.subscribe_camera_info()
        self.start()

    def build(self) -> None:
        self.estimator = Canonical3DEstimator(self.cfg)
        self.get_logger().info(f"canonical3d ready ({self.estimator.weights_path})")

    def teardown(self) -> None:
        self.estimator = None

    def create_inputs(self) -> list:
        return [self.create_subscription(HandPoses2D, "hands/poses2d", self.on_poses, STAGE_QOS)]

    def apply_config(self, cfg: Canonical3DConfig) -> None:
        """Apply a run-time parameter change (min_confidence, source): a new estimator."""
        self.cfg = cfg
        if self.built:
            self.build()

    def on_poses(self, msg: HandPoses2D) -> None:
        if self.check_stamp(stamp_ns(msg.header)):
            self.submit(msg)

    def process(self, msg: HandPoses2D) -> None:
        K = self.intrinsics_for(msg.image_width, msg.image_height)
        # decoding 21x56x56 floats per hand costs: only if used
        heatmaps = self.cfg.input == "heatmaps"
        poses = msgconv.poses2d_from_msg(
            msg, expect_heatmap_size=HEATMAP_SIZE, with_heatmaps=heatmaps
        )
        hands = predict_canonical(self.estimator, self.undistorted(poses), K)
        hdr = msgconv.copy_header(self.f, msg.header)
        self.pub.publish(msgconv.canonical_msg(self.f, hdr, hands))
        self.published(stamp_ns(msg.header))


def main(args: list[str] | None = None) -> None:
    run_node(Canonical3DNode, args)


if __name__ == "__main__":
    main()

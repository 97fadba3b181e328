# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 1 node: Image -> HandSegmentation (masks, energy, boxes, side).

Subscribes ``camera/image_raw`` (sensor-data QoS); publishes ``hands/segmentation``.
Parameters: the fields of :class:`~ego2hands_ros.core.segmentation.SegmentationConfig`.
"""

from __future__ import annotations

from ego2hands_msgs.msg import HandSegmentation
from sensor_msgs.msg import Image

from .. import msgconv
from ..msgconv import stamp_ns
from ..core.segmentation import SegmentationConfig, create_segmenter
from .base import STAGE_QOS, StageNode, run_node
from .params import declare_config


class SegmentationNode(StageNode):
    image_input = True

    def __init__(self, **kwargs):
        super().__init__("segmentation_node", **kwargs)
        self.cfg = declare_config(self, SegmentationConfig, apply=self.apply_config)
        self.segmenter = None
        self.pub = self.create_publisher(HandSegmentation, "hands/segmentation", STAGE_QOS)
        self.start()

    def build(self) -> None:
        self.segmenter = create_segmenter(self.cfg)
        self.get_logger().info(f"segmentation backend {self.cfg.backend!r} ready")

    def teardown(self) -> None:
        self.segmenter = None

    def create_inputs(self) -> list:
        return [self.create_image_subscription(self.on_image)]

    def apply_config(self, cfg: SegmentationConfig) -> None:
        """Apply a run-time parameter change: a new segmenter from the new config."""
        self.cfg = cfg
        if self.built:
            self.build()

    def on_image(self, msg: Image) -> None:
        if self.check_stamp(stamp_ns(msg.header)):
            self.submit(msg)

    def on_reset(self) -> None:
        # MediaPipe's video mode needs increasing timestamps: start a new stream.
        if self.built:
            self.build()

    def process(self, msg: Image) -> None:
        img = msgconv.any_image_to_array(msg)
        stamp = stamp_ns(msg.header)
        dets = self.segmenter(img, stamp)
        hdr = msgconv.copy_header(self.f, msg.header)
        out = msgconv.segmentation_msg(self.f, hdr, dets, img.shape[1], img.shape[0])
        self.pub.publish(out)
        self.published(stamp)


def main(args: list[str] | None = None) -> None:
    run_node(SegmentationNode, args)


if __name__ == "__main__":
    main()

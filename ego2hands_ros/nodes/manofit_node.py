# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 4 node: HandPoses2D + HandPoses3DCanonical + CameraInfo -> HandTracks and markers.

It also publishes the annotated image.

Subscribes ``hands/poses2d`` and ``hands/canonical3d`` (matched by stamp), ``camera/camera_info``
(the newest is used) and, when ``publish_annotated`` is true and ``hands/annotated`` has a
subscriber, ``camera/image_raw``; with ``depth_topic`` set, that aligned depth image (16UC1 mm or
32FC1 m, registered to the colour image; matched by stamp; a missing, malformed or misregistered
one is dropped with a warning and the frame is fitted from colour alone). Publishes
``hands/tracks`` (MANO parameters and 21 joints in metres, camera optical frame), ``hands/markers``
(MarkerArray) and ``hands/annotated`` (Image). Parameters: fields of ManoFitConfig, plus
``mano_path``, ``publish_annotated``, ``publish_markers``, ``depth_topic``; ``publish_tf``,
``tf_joints`` and ``tf_prefix`` for the hand frames on ``/tf`` (wrist frames under the image's
frame_id, optionally the 21 keypoints under them). ``/tf`` and ``hands/markers`` are built only
while they have a subscriber.
"""

from __future__ import annotations

import threading

import numpy as np
from ego2hands_msgs.msg import HandPoses2D, HandPoses3DCanonical, HandTracks
from sensor_msgs.msg import Image
from visualization_msgs.msg import MarkerArray

from .. import msgconv
from ..msgconv import stamp_ns
from ..core.draw import draw_skeleton
from ..core.errors import InputError
from ..core.manofit import HandObservation, HandTracker, ManoFitConfig
from ..core.manofit.depth import sample_depth
from ..core.types import HandSide
from .base import SENSOR_QOS, STAGE_QOS, StageNode, StampSync, run_node
from .markers import hand_markers
from .params import declare_config


class ManoFitNode(StageNode):
    image_input = True

    def __init__(self, **kwargs):
        super().__init__("manofit_node", **kwargs)
        self.cfg = declare_config(self, ManoFitConfig, apply=self.apply_config)
        self.mano_path = self.declare_extra(
            "mano_path",
            "",
            "MANO_RIGHT.pkl (or its folder) to fit the MANO mesh; " "'' = the open model",
        )
        self.publish_annotated = self.declare_extra(
            "publish_annotated", True, "publish hands/annotated (image with the fitted skeletons)"
        )
        self.publish_markers = self.declare_extra(
            "publish_markers", True, "publish hands/markers (MarkerArray)"
        )
        self.tf_pub = self._tf_publisher(
            self.declare_extra(
                "publish_tf",
                True,
                "publish each tracked hand's wrist frame on /tf under the image's frame_id",
            )
        )
        self.tf_joints = self.declare_extra(
            "tf_joints",
            False,
            "also publish the 21 keypoints as frames under each wrist frame",
            read_only=False,
            apply=lambda v: setattr(self, "tf_joints", bool(v)),
        )
        self.tf_prefix = self.declare_extra(
            "tf_prefix",
            "",
            "prefix of the hand frame names (<prefix>left_hand, <prefix>left_hand_index_tip)",
            read_only=False,
            apply=lambda v: setattr(self, "tf_prefix", str(v)),
        )
        self.depth_topic = self.declare_extra(
            "depth_topic",
            "",
            "aligned depth image (sensor_msgs/Image 16UC1 mm or 32FC1 m, "
            "registered to the colour image: same size and K) for the root depth and hand size; "
            "'' = none",
        )
        self.model_name = "mano" if self.mano_path else "open"
        self.tracker = None
        self._images: dict[int, Image] = {}
        self.sync = StampSync(2, lambda stamp, p2d, can: self.submit(p2d, can))
        self.pub = self.create_publisher(HandTracks, "hands/tracks", STAGE_QOS)
        self.marker_pub = (
            self.create_publisher(MarkerArray, "hands/markers", STAGE_QOS)
            if self.publish_markers
            else None
        )
        self.image_pub = (
            self.create_publisher(Image, "hands/annotated", SENSOR_QOS)
            if self.publish_annotated
            else None
        )
        self.subscribe_camera_info()
        self._depths: dict[int, Image] = {}
        self._depth_lock = threading.Lock()
        # The annotated image needs every camera frame: subscribe to them only while someone
        # listens.
        self._image_sub = None
        if self.publish_annotated:
            self.create_timer(1.0, self._update_image_subscription)
        self.start()

    def build(self) -> None:
        # None: the open model, which the tracker moves to the keypoints' convention
        # (joint_offsets) on every (re)configuration; a MANO model is fitted as it is
        self._model = None
        if self.mano_path:
            from ..core.handmodel import load_mano_model

            self._model = load_mano_model(self.mano_path)
        self.tracker = HandTracker(self._model, self.cfg)
        self.get_logger().info(
            f"manofit ready (solver {self.cfg.solver!r}, model {self.model_name!r})"
        )

    def teardown(self) -> None:
        self.tracker = None

    def create_inputs(self) -> list:
        subs = [
            self.create_subscription(HandPoses2D, "hands/poses2d", self.on_poses2d, STAGE_QOS),
            self.create_subscription(
                HandPoses3DCanonical, "hands/canonical3d", self.on_canonical, STAGE_QOS
            ),
        ]
        if self.depth_topic:
            subs.append(
                self.create_subscription(Image, self.depth_topic, self.on_depth, SENSOR_QOS)
            )
        if self.publish_annotated:
            self._update_image_subscription(active=True)
        return subs

    def _tf_publisher(self, wanted: bool):
        """Create the /tf publisher (tf2_ros's QoS: reliable, depth 100), or None.

        None when off or when tf2_msgs is missing.
        """
        if not wanted:
            return None
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            self.get_logger().warning(
                "publish_tf: tf2_msgs is not installed (reinstall with `make setup`, "
                "which builds it); no hand frames on /tf"
            )
            return None
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        return self.create_publisher(
            TFMessage, "/tf", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        )

    def apply_config(self, cfg: ManoFitConfig) -> None:
        """Apply a run-time parameter change: a tracker with the new config (same hand model).

        The tracks restart.
        """
        self.cfg = cfg
        if self.tracker is not None:
            self.tracker = HandTracker(self._model, cfg)

    def _update_image_subscription(self, active: bool | None = None) -> None:
        active = self.active if active is None else active
        wanted = active and self.image_pub.get_subscription_count() > 0
        if wanted and self._image_sub is None:
            self._image_sub = self.create_image_subscription(self.on_image)
        elif not wanted and self._image_sub is not None:
            self.destroy_subscription(self._image_sub)
            self._image_sub = None
            self._images.clear()

    def on_image(self, msg: Image) -> None:
        self._images[stamp_ns(msg.header)] = msg
        while len(self._images) > 10:
            self._images.pop(next(iter(self._images)))

    def on_depth(self, msg: Image) -> None:
        with self._depth_lock:
            self._depths[stamp_ns(msg.header)] = msg
            while len(self._depths) > 10:
                self._depths.pop(next(iter(self._depths)))

    def _depth_for(self, stamp: int, width: int, height: int) -> np.ndarray | None:
        """Return the depth image (metres) with this stamp, or None with a warning.

        Never raises.
        """
        with self._depth_lock:
            msg = self._depths.pop(stamp, None)
            for s in [s for s in self._depths if s < stamp]:
                del self._depths[s]
        if msg is None:
            self.warn(
                "no_depth",
                f"no depth image on {self.depth_topic} with the frame's stamp: "
                "fitted without depth",
            )
            return None
        try:
            d = msgconv.depth_image_to_metres(msg)
        except InputError as err:
            self.warn("bad_depth", f"depth image dropped: {err}")
            return None
        if width and height and d.shape != (height, width):
            self.warn(
                "depth_size",
                f"depth image dropped: {d.shape[1]}x{d.shape[0]} is not the "
                f"colour image's {width}x{height} (depth must be registered to colour)",
            )
            return None
        return d

    def on_poses2d(self, msg: HandPoses2D) -> None:
        stamp = stamp_ns(msg.header)
        if self.check_stamp(stamp):
            self.sync.add(0, stamp, msg)

    def on_canonical(self, msg: HandPoses3DCanonical) -> None:
        self.sync.add(1, stamp_ns(msg.header), msg)

    def _meshes(self, results) -> dict[int, tuple[np.ndarray, np.ndarray]] | None:
        """Return the MANO mesh vertices of the fitted hands.

        Only with a MANO file: the open model has no mesh.
        """
        model = self.tracker.model
        if getattr(model, "faces", None) is None or not results:
            return None
        import torch

        def t(name: str) -> torch.Tensor:
            return torch.as_tensor(
                np.stack([getattr(r, name) for r in results]), dtype=torch.float32
            )

        with torch.no_grad():
            out = model(
                t("shape"),
                t("pose"),
                t("global_orient"),
                t("transl"),
                is_left=torch.as_tensor([HandSide(r.side) == HandSide.LEFT for r in results]),
            )
        if out.vertices is None:
            return None
        # hand_scale: the mesh grows about the wrist like the fitted joints
        s = torch.as_tensor([float(r.hand_scale) for r in results], dtype=torch.float32)
        s = s[:, None, None]
        wrist = out.joints[:, :1]
        verts = wrist + s * (out.vertices - wrist)
        return {
            k: (verts[k].numpy(), model.faces_for(HandSide(r.side) == HandSide.LEFT).numpy())
            for k, r in enumerate(results)
        }

    def on_reset(self) -> None:
        if self.tracker is not None:
            self.tracker.reset()

    def process(self, p2d: HandPoses2D, can: HandPoses3DCanonical) -> None:
        stamp = stamp_ns(p2d.header)
        K = self.intrinsics_for(p2d.image_width, p2d.image_height)
        if K is None:
            self.warn("no_camera_info", "no CameraInfo received yet on camera/camera_info")
            return
        poses = msgconv.poses2d_from_msg(p2d, with_heatmaps=False)
        canon = {h.side: h for h in msgconv.canonical_from_msg(can)}
        depth = (
            self._depth_for(stamp, int(p2d.image_width), int(p2d.image_height))
            if self.depth_topic
            else None
        )
        win = self.cfg.depth_window_px
        # raw-image keypoints -> the ideal pinhole image of K (CameraInfo's D; none without
        # one); depth is registered to the raw colour image: sampled at the raw keypoints
        obs = [
            HandObservation.from_pose2d(
                u,
                canon.get(p.side),
                None if depth is None else sample_depth(depth, p.keypoints, p.confidence > 0, win),
            )
            for p, u in zip(poses, self.undistorted(poses))
        ]
        results = self.tracker.update(obs, K, stamp)
        hdr = msgconv.copy_header(self.f, p2d.header)
        tracks = msgconv.tracks_msg(self.f, hdr, results, model=self.model_name)
        self.pub.publish(tracks)
        self.published(stamp)
        # /tf and the markers are built only while someone subscribes (nothing is lost: a late
        # subscriber gets the next frame's; a frame's work is ~0.4 ms of Python otherwise)
        if self.tf_pub is not None and self.tf_pub.get_subscription_count() > 0:
            tf = msgconv.tf_message(self.f, tracks, self.tf_prefix, joints=self.tf_joints)
            if tf.transforms:
                self.tf_pub.publish(tf)
        for r in results:
            if not r.ok and r.state == "failed":
                self.warn("fit_failed", f"{HandSide(r.side).name.lower()} hand: {r.message}")
        if self.marker_pub is not None and self.marker_pub.get_subscription_count() > 0:
            shown = [r for r in results if r.ok]
            self.marker_pub.publish(hand_markers(hdr, shown, self._meshes(shown)))
        if self.image_pub is not None:
            img_msg = self._images.pop(stamp, None)
            if img_msg is not None:
                img = msgconv.any_image_to_array(img_msg)
                img = np.ascontiguousarray(
                    np.repeat(img[..., None], 3, 2) if img.ndim == 2 else img.copy()
                )
                for p in poses:
                    draw_skeleton(img, p.keypoints, p.side, valid=p.confidence > 0, thickness=1)
                for r in results:
                    if r.ok and np.all(r.joints[:, 2] > 1e-3):
                        uv = K.project(r.joints)
                        if self.distortion is not None:  # drawn on the raw image
                            uv = self.distortion.distort(uv)
                        draw_skeleton(img, uv, r.side, thickness=2, label=_label(r))
                self.image_pub.publish(msgconv.image_msg(self.f, img, hdr, "rgb8"))


def _label(r) -> str:
    """Annotation text of a track: side, id, and 'predicted' when not measured this frame."""
    text = f"{HandSide(r.side).name.lower()} #{r.track_id}"
    return text + " (predicted)" if r.state == "predicted" else text


def main(args: list[str] | None = None) -> None:
    run_node(ManoFitNode, args)


if __name__ == "__main__":
    main()

# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""What every stage node shares: newest-frame worker, drop counters, warnings, diagnostics.

Callbacks only hand the newest input to a worker thread and return, so the executor is never
blocked by inference; an input that arrives while the previous one still waits is dropped and
counted. Each bad message is dropped with one warning per reason every few seconds, and the node
keeps running.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import TYPE_CHECKING, Any, Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from .. import msgconv
from ..core.errors import CalibrationError, Ego2HandsError, InputError
from ..msgconv import RclpyFactory
from .diagnostics import Status, WindowStats

if TYPE_CHECKING:
    from rclpy.subscription import Subscription

    from ..core.camera import CameraIntrinsics
    from .params import ConfigBinding

#: Reliable, small queue: stage-to-stage topics (the consumer decides drops, not the transport).
STAGE_QOS = QoSProfile(
    depth=5, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)
SENSOR_QOS = qos_profile_sensor_data

#: values of the ``image_transport`` parameter (image_transport's plugin names)
IMAGE_TRANSPORTS = ("raw", "compressed")

#: Consecutive backwards stamps after which a node assumes the source restarted (a looping bag)
#: and resets.
BACKWARDS_RESET_COUNT = 3


class StageNode(LifecycleNode):
    """Base class of the four stage nodes: a lifecycle (managed) node when ``managed:=true``.

    Subclasses declare their parameters and publishers in ``__init__`` and end it with
    ``self.start()``; :meth:`build` loads the models (lifecycle *configure*), :meth:`create_inputs`
    creates the input subscriptions (*activate*; *deactivate* destroys them) and :meth:`teardown`
    drops the models (*cleanup*). Unmanaged (the default), the node configures and activates itself
    at start.
    """

    #: the node reads camera images (and so has the ``image_transport`` parameter)
    image_input = False

    def __init__(self, name: str, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.f = RclpyFactory()
        self._lock = threading.Condition()
        self._pending: "tuple | None" = None
        self._stop = False
        self.stats = WindowStats()
        self.counts = self.stats.totals  # totals since start (the window is in self.stats)
        self._stats_lock = threading.Lock()
        self._t_in: "float | None" = None  # monotonic receipt time of the item being processed
        self._warned: dict[str, float] = {}
        self._last_stamp: "int | None" = None
        self._backwards = 0
        self._bindings: list = []  # params.ConfigBinding of each declared config
        # writable non-config parameters -> setter
        self._extras: dict[str, Callable[[Any], None]] = {}
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.stats.window_s = self.declare_extra(
            "diagnostics_window_s",
            10.0,
            "rates, drops and timings in /diagnostics cover this many seconds",
            read_only=False,
            apply=lambda v: setattr(self.stats, "window_s", float(v)),
            min_max=(0.5, 3600.0),
        )
        self.stats.stale_s = self.declare_extra(
            "diagnostics_stale_s",
            3.0,
            "/diagnostics level STALE when no input came for this many seconds",
            read_only=False,
            apply=lambda v: setattr(self.stats, "stale_s", float(v)),
            min_max=(0.1, 3600.0),
        )
        self.managed = self.declare_extra(
            "managed",
            False,
            "lifecycle node: configure loads the models, activate starts the subscriptions "
            "(ros2 lifecycle set); false: both at start",
        )
        self.built = False
        self.active = False
        self._subs: list = []
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics)
        self._worker = threading.Thread(target=self._work_loop, name=f"{name}_worker", daemon=True)
        self._worker.start()

    # ------------------------------------------------------------------ lifecycle
    def build(self) -> None:
        """Load the models from ``self.cfg`` (configure; again after a parameter change)."""

    def teardown(self) -> None:
        """Drop what :meth:`build` made (cleanup)."""

    def create_inputs(self) -> list:
        """Create the input subscriptions (activate); returned ones are destroyed on deactivate."""
        return []

    def start(self) -> None:
        """Finish a subclass's ``__init__``: configure and activate, unless managed.

        An unmanaged node configures and activates itself (a model that does not load raises its
        error); a managed one waits in *unconfigured* for its manager.
        """
        if self.image_input:
            self.declare_image_transport()  # a bad value stops the node here, in either mode
        if self.managed:
            self.get_logger().info(
                "managed: waiting for configure " "(ros2 lifecycle set <node> configure)"
            )
            return
        self._configure_error = None
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            raise self._configure_error or Ego2HandsError(f"{self.get_name()}: configure failed")
        if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
            raise Ego2HandsError(f"{self.get_name()}: activate failed (see the log above)")

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.build()
        except Ego2HandsError as err:  # e.g. ModelLoadError: the transition fails, the node lives
            self._configure_error = err
            self.get_logger().error(f"configure failed: {err}")
            return TransitionCallbackReturn.FAILURE
        self.built = True
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._subs = [s for s in self.create_inputs() if s is not None]
        self.active = True
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._drop_subscriptions()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.teardown()
        self.built = False
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._drop_subscriptions()
        return TransitionCallbackReturn.SUCCESS

    def _drop_subscriptions(self) -> None:
        self.active = False
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs = []

    # ------------------------------------------------------------------ parameters
    def bind_config(self, binding: ConfigBinding) -> None:
        """Apply later changes of a config (called by ``params.declare_config``)."""
        self._bindings.append(binding)

    def declare_extra(
        self,
        name: str,
        default: Any,
        description: str,
        read_only: bool = True,
        apply: Callable[[Any], None] | None = None,
        min_max: tuple[float, float] | None = None,
    ) -> Any:
        """Declare a parameter that is not a config field (e.g. ``publish_heatmaps``).

        Writable ones call ``apply(value)`` when changed; ``min_max`` is a double parameter's
        inclusive range.
        """
        from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor

        desc = ParameterDescriptor(description=description, read_only=read_only)
        if min_max is not None:
            desc.floating_point_range = [
                FloatingPointRange(from_value=min_max[0], to_value=min_max[1], step=0.0)
            ]
        value = self.declare_parameter(name, default, desc).value
        if not read_only and apply is not None:
            self._extras[name] = apply
        return value

    def _on_set_parameters(self, params):
        """Validate and apply run-time changes: all or none (a refusal names the reason)."""
        from rcl_interfaces.msg import SetParametersResult

        try:
            plans = []
            for b in self._bindings:
                changes = b.changed(params)
                if changes:
                    plans.append((b, b.rebuilt(changes)))
            for b, cfg in plans:
                if b.apply is None:
                    raise InputError(f"{b.cls.__name__} cannot change at run time")
                b.apply(cfg)
                b.current = cfg
                self.get_logger().info(
                    f"parameters changed: {b.cls.__name__} now " f"{self._diff(b, params)}"
                )
        except Ego2HandsError as err:
            return SetParametersResult(successful=False, reason=str(err))
        for p in params:
            if p.name in self._extras:
                self._extras[p.name](p.value)
        return SetParametersResult(successful=True)

    @staticmethod
    def _diff(binding, params) -> str:
        return ", ".join(f"{p.name}={p.value!r}" for p in params if p.name in binding.specs)

    # ------------------------------------------------------------------ input handling
    def warn(self, reason: str, text: str, period_s: float = 5.0) -> None:
        """One warning per reason per period; every occurrence is counted in diagnostics."""
        self._event(f"dropped_{reason}")
        now = time.monotonic()
        if now - self._warned.get(reason, -1e9) >= period_s:
            self._warned[reason] = now
            self.get_logger().warning(f"dropping message: {text}")

    def check_stamp(self, stamp: int) -> bool:
        """Return False (and warn) when stamps go backwards; a few in a row reset the node."""
        last = self._last_stamp
        if last is not None and stamp < last:
            self._backwards += 1
            if self._backwards >= BACKWARDS_RESET_COUNT:
                self.get_logger().warning(
                    "stamps went backwards repeatedly: assuming a restarted " "source, resetting"
                )
                self._backwards = 0
                self._last_stamp = stamp
                self.on_reset()
                return True
            self.warn("stamp_backwards", f"stamp {stamp} is older than the previous {last}")
            return False
        self._backwards = 0
        self._last_stamp = stamp
        return True

    def on_reset(self) -> None:
        """Reset after the input stream restarted; stateful stages override it."""

    def declare_image_transport(self) -> str:
        """Declare (once) and check the ``image_transport`` parameter (Ego2HandsError if bad)."""
        if not self.has_parameter("image_transport"):
            from rcl_interfaces.msg import ParameterDescriptor

            desc = ParameterDescriptor(
                description="camera image transport: raw (sensor_msgs/Image on camera/image_raw) "
                "or compressed (sensor_msgs/CompressedImage on "
                "camera/image_raw/compressed)",
                additional_constraints="one of: raw, compressed",
                read_only=True,
            )
            value = self.declare_parameter("image_transport", "raw", desc).value
            if value not in IMAGE_TRANSPORTS:
                choices = ", ".join(IMAGE_TRANSPORTS)
                raise Ego2HandsError(
                    f"image_transport must be one of {choices}, " f"got {value!r}"
                )
        return self.get_parameter("image_transport").value

    def create_image_subscription(self, callback: Callable[[Any], None]) -> Subscription:
        """Subscribe the camera images as ``image_transport`` says.

        'raw' = sensor_msgs/Image on ``camera/image_raw``; 'compressed' =
        sensor_msgs/CompressedImage on ``<camera/image_raw>/compressed`` (the resolved, remapped
        name plus ``/compressed``, image_transport's convention). Decode the message with
        :func:`~ego2hands_ros.msgconv.any_image_to_array` (on the worker thread).
        """
        from sensor_msgs.msg import CompressedImage, Image

        if self.declare_image_transport() == "compressed":
            topic = self.resolve_topic_name("camera/image_raw") + "/compressed"
            return self.create_subscription(CompressedImage, topic, callback, SENSOR_QOS)
        return self.create_subscription(Image, "camera/image_raw", callback, SENSOR_QOS)

    def subscribe_camera_info(self) -> None:
        """Keep the newest valid CameraInfo of ``camera/camera_info``.

        ``self.intrinsics`` (K; None before) and ``self.distortion`` (D, None when zero). With
        ``image_rectified:=true`` the images are taken as rectified: P is the camera, D is ignored.
        """
        from sensor_msgs.msg import CameraInfo

        self.intrinsics = None
        self.distortion = None
        self.image_rectified = self.declare_extra(
            "image_rectified",
            False,
            "the images are rectified (image_rect): use CameraInfo's P, ignore D; "
            "false: raw images, keypoints are undistorted with D before the geometry",
        )
        self.create_subscription(
            CameraInfo, "camera/camera_info", self._on_camera_info, SENSOR_QOS
        )

    def _on_camera_info(self, msg) -> None:
        try:
            if self.image_rectified:
                self.intrinsics = msgconv.camera_info_rectified_intrinsics(msg)
                self.distortion = None
            else:
                dist = msgconv.camera_info_distortion(msg)
                self.intrinsics, self.distortion = msgconv.camera_info_to_intrinsics(msg), dist
        except CalibrationError as err:
            self.warn("camera_info", f"bad CameraInfo: {err}")

    def undistorted(self, poses: list) -> list:
        """Move HandPose2D keypoints from the raw image to the ideal pinhole image of K."""
        dist = self.distortion
        if dist is None:
            return poses
        import dataclasses

        return [dataclasses.replace(p, keypoints=dist.undistort(p.keypoints)) for p in poses]

    def intrinsics_for(self, width: int, height: int) -> CameraIntrinsics | None:
        """Return the newest CameraInfo's intrinsics (None before any), checked for the image size.

        ``width`` x ``height`` is the size the input was computed on (0 x 0: unknown, not checked);
        CalibrationError when they differ.
        """
        K = self.intrinsics
        if K is not None and width and (K.width, K.height) != (int(width), int(height)):
            raise CalibrationError(
                f"CameraInfo is for {K.width}x{K.height} but the image is "
                f"{width}x{height}: publish the CameraInfo of this camera"
            )
        return K

    def submit(self, *item: Any) -> None:
        """Hand the newest input to the worker; a still-waiting older one is dropped (counted)."""
        with self._lock:
            if self._pending is not None:
                self._event("dropped_stale")
            self._pending = (time.monotonic(), item)
            self._event("received")
            self._lock.notify()

    def _work_loop(self) -> None:
        while True:
            with self._lock:
                while self._pending is None and not self._stop:
                    self._lock.wait(0.5)
                if self._stop:
                    return
                t_in, item = self._pending
                self._pending = None
            t0 = time.monotonic()
            self._t_in = t_in
            try:
                self.process(*item)
            except Ego2HandsError as err:
                self.warn("invalid", str(err))
            except Exception as err:  # noqa: BLE001 - a bad frame must never kill the node
                if not self.context.ok():
                    return  # shutting down (Ctrl-C): the publish failed because the context ended
                self.warn("error", f"{type(err).__name__}: {err}")
                self.get_logger().debug("processing failed", throttle_duration_sec=5.0)
            self._sample("process_ms", (time.monotonic() - t0) * 1e3)

    def process(self, *item: Any) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def published(self, source_stamp_ns: int) -> None:
        """Record an output: its rate, in-node time and latency.

        ``in_node_ms`` is the time since its input arrived here; ``latency_ms`` the node's clock
        minus the source image's stamp (see diagnostics.py).
        """
        now = self.get_clock().now().nanoseconds
        with self._stats_lock:
            self.stats.event("published", now)
            self.stats.sample("latency_ms", now, (now - source_stamp_ns) / 1e6)
            if self._t_in is not None:
                self.stats.sample("in_node_ms", now, (time.monotonic() - self._t_in) * 1e3)

    def _event(self, kind: str) -> None:
        now = self.get_clock().now().nanoseconds
        with self._stats_lock:
            self.stats.event(kind, now)

    def _sample(self, name: str, value_ms: float) -> None:
        now = self.get_clock().now().nanoseconds
        with self._stats_lock:
            self.stats.sample(name, now, value_ms)

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> Status:
        """Return this node's status now (level, message, values) over the diagnostics window."""
        with self._stats_lock:
            return self.stats.status(self.get_clock().now().nanoseconds)

    def diagnostic_name(self) -> str:
        """``ego2hands`` + the node's fully qualified name (``ego2hands/ns/segmentation_node``)."""
        return f"ego2hands{self.get_fully_qualified_name()}"

    def _publish_diagnostics(self) -> None:
        st = self.diagnostics()
        values = [KeyValue(key=k, value=v) for k, v in st.values.items()]
        msg = DiagnosticStatus(
            level=bytes([st.level]),
            name=self.diagnostic_name(),
            hardware_id="ego2hands",
            message=st.message,
            values=values,
        )
        arr = DiagnosticArray(status=[msg])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(arr)

    def destroy_node(self) -> None:
        if self.built or any(self.counts.values()):  # not for a node that failed to start
            self.get_logger().info(f"counts at shutdown: {dict(sorted(self.counts.items()))}")
        with self._lock:
            self._stop = True
            self._lock.notify()
        self._worker.join(timeout=2.0)
        super().destroy_node()


class StampSync:
    """Exact-stamp matcher for several inputs (stages publish with the source image's stamp).

    ``add(i, stamp, msg)`` stores input ``i``; when every input has a message with the same stamp
    the callback gets them in input order. Older unmatched entries are discarded (bounded memory).
    """

    def __init__(self, n_inputs: int, callback: Callable[..., None], max_pending: int = 30):
        self.n = n_inputs
        self.callback = callback
        self.max_pending = max_pending
        self.buf: "collections.OrderedDict[int, list]" = collections.OrderedDict()
        self.discarded = 0
        self._lock = threading.Lock()

    def add(self, i: int, stamp: int, msg: Any) -> None:
        with self._lock:
            slot = self.buf.get(stamp)
            if slot is None:
                slot = self.buf[stamp] = [None] * self.n
                while len(self.buf) > self.max_pending:
                    self.buf.popitem(last=False)
                    self.discarded += 1
            slot[i] = msg
            if any(m is None for m in slot):
                return
            del self.buf[stamp]
            # everything older can never complete now (inputs arrive in stamp order)
            for s in [s for s in self.buf if s < stamp]:
                del self.buf[s]
                self.discarded += 1
        self.callback(stamp, *slot)


def _construct(node_cls: type[StageNode]) -> StageNode:
    """Build a node; if its ``__init__`` fails, release what the half-built node already holds.

    By the time a subclass checks its parameters, StageNode has created the rclpy node, a timer, a
    publisher and the worker thread. Left to the interpreter's exit, they are torn down after
    ``rclpy.shutdown()`` in no defined order (a node refusing a bad parameter once died of a
    segmentation fault instead of exiting with status 1, in a test run under load; this is the
    likely cause); destroying them here, while the context is alive, keeps the exit orderly.
    """
    node = node_cls.__new__(node_cls)
    try:
        node.__init__()
    except BaseException:
        try:
            if hasattr(node, "_worker"):
                node.destroy_node()
            elif hasattr(node, "handle"):  # rclpy's Node.__init__ finished, ours did not
                Node.destroy_node(node)
        except Exception:  # noqa: S110 - best effort on a path that already raises its error
            pass
        raise
    return node


def run_node(node_cls: type[StageNode], args: list[str] | None = None) -> None:
    """Spin one node until shutdown (console-script main; inference runs on its worker thread).

    A node that cannot start (a bad parameter value, weights that do not load) logs one ``error:``
    line and exits with status 1 instead of a traceback.
    """
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    rclpy.init(args=args)
    node = None
    try:
        try:
            node = _construct(node_cls)
        except Ego2HandsError as err:
            from rclpy.logging import get_logger

            get_logger(node_cls.__name__).error(f"error: cannot start: {err}")
            raise SystemExit(1) from err
        # Callbacks only hand work to the node's worker thread, so one executor thread is enough,
        # and rclpy's MultiThreadedExecutor costs noticeably more CPU per message.
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()

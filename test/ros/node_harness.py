# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""In-process harness for stage-node tests: a private rclpy context, an executor, a feeder node.

The feeder node publishes test messages and collects the node's outputs.

    with NodeHarness(ManoFitNode, params={"publish_annotated": False}) as h:
        h.publish("hands/poses2d", HandPoses2D, msg)
        h.wait_for("hands/tracks", 1)
"""

from __future__ import annotations

import collections
import threading
import time
from typing import TYPE_CHECKING, Any, Callable

import rclpy
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter

from ego2hands_ros.nodes.base import SENSOR_QOS, STAGE_QOS

if TYPE_CHECKING:
    from rclpy.node import Node
    from rclpy.publisher import Publisher
    from rclpy.qos import QoSProfile

#: topics the stage nodes subscribe with sensor-data QoS (the others are reliable stage topics)
SENSOR_TOPICS = ("camera/image_raw", "camera/camera_info", "hands/annotated")


def qos_for(topic: str) -> QoSProfile:
    return SENSOR_QOS if topic in SENSOR_TOPICS else STAGE_QOS


class NodeHarness:
    """One stage node + a feeder/collector node on their own context and executor thread."""

    def __init__(
        self,
        node_cls: type[Node],
        params: dict[str, Any] | None = None,
        outputs: dict[str, type] | None = None,
        namespace: str = "",
    ) -> None:
        """Start the node; ``namespace`` keeps its (relative) topics apart from other harnesses."""
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        overrides = [Parameter(k, value=v) for k, v in (params or {}).items()]
        self.node = node_cls(context=self.ctx, parameter_overrides=overrides, namespace=namespace)
        self.feeder = rclpy.create_node("test_feeder", context=self.ctx, namespace=namespace)
        self.received: dict[str, list] = collections.defaultdict(list)
        self._cond = threading.Condition()
        self._pubs: dict[str, Any] = {}
        for topic, cls in (outputs or {}).items():
            self.feeder.create_subscription(
                cls, topic, lambda m, t=topic: self._on(t, m), qos_for(topic)
            )
        self.ex = MultiThreadedExecutor(num_threads=3, context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.feeder)
        self._thread = threading.Thread(target=self.ex.spin, daemon=True)
        self._thread.start()

    def _on(self, topic: str, msg) -> None:
        with self._cond:
            self.received[topic].append(msg)
            self._cond.notify_all()

    def publisher(self, topic: str, cls: type) -> Publisher:
        if topic not in self._pubs:
            self._pubs[topic] = self.feeder.create_publisher(cls, topic, qos_for(topic))
        return self._pubs[topic]

    def wait_connected(self, topics: dict[str, type], timeout: float = 10.0) -> None:
        """Wait until every topic is connected.

        An input has the node as subscriber; an output is subscribed by us and matched.
        """
        deadline = time.monotonic() + timeout
        for topic, cls in topics.items():
            pub = self.publisher(topic, cls)
            while pub.get_subscription_count() < 1:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no subscriber on {topic}")
                time.sleep(0.02)

    def wait_matched(self, publisher: object, timeout: float = 30.0) -> None:
        """Wait until the node's ``publisher`` sees a subscriber.

        The node builds some outputs (/tf, markers) only while one listens.
        """
        deadline = time.monotonic() + timeout
        while publisher.get_subscription_count() < 1:
            if time.monotonic() > deadline:
                raise TimeoutError(f"no subscriber matched on {publisher.topic_name}")
            time.sleep(0.02)

    def publish(self, topic: str, cls: type, msg: object) -> None:
        self.publisher(topic, cls).publish(msg)

    def count(self, topic: str) -> int:
        with self._cond:
            return len(self.received[topic])

    def wait_for(self, topic: str, n: int, timeout: float = 10.0) -> bool:
        """Wait until ``topic`` has at least n messages in total; True if it did."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while len(self.received[topic]) < n:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
        return True

    def wait_counts(self, key: str, n: int, timeout: float = 10.0) -> bool:
        """Wait until ``node.counts[key]`` reaches n; True if it did."""
        deadline = time.monotonic() + timeout
        while self.node.counts[key] < n:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.feeder.destroy_node()
        rclpy.try_shutdown(context=self.ctx)
        self._thread.join(timeout=2.0)

    def __enter__(self) -> NodeHarness:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class TopicCollector:
    """Subscribes topics in this (test) process; keeps (arrival monotonic time, msg) per topic."""

    def __init__(self, topics: dict[str, type]) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("test_collector", context=self.ctx)
        self.received: dict[str, list] = collections.defaultdict(list)
        self._lock = threading.Lock()
        for topic, cls in topics.items():
            self.node.create_subscription(
                cls, topic, lambda m, t=topic: self._on(t, m), qos_for(topic.lstrip("/"))
            )
        self.ex = MultiThreadedExecutor(num_threads=2, context=self.ctx)
        self.ex.add_node(self.node)
        self._thread = threading.Thread(target=self.ex.spin, daemon=True)
        self._thread.start()

    def _on(self, topic: str, msg) -> None:
        with self._lock:
            self.received[topic].append((time.monotonic(), msg))

    def since(self, topic: str, t0: float) -> list:
        with self._lock:
            return [m for t, m in self.received[topic] if t >= t0]

    def wait_since(
        self,
        topic: str,
        t0: float,
        n: int,
        timeout: float,
        alive: Callable[[], bool] | None = None,
    ) -> bool:
        """Wait for ``n`` messages on ``topic`` after monotonic time t0; True if they came.

        ``alive()`` returning False aborts the wait.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if len(self.since(topic, t0)) >= n:
                return True
            if alive is not None and not alive():
                return False
            time.sleep(0.1)
        return False

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)
        self._thread.join(timeout=2.0)

# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Child process: publish every sample message (reliable, transient local) until killed or 30 s."""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from sample_messages import build_all  # noqa: E402


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("e2h_test_publisher")
    qos = QoSProfile(
        depth=10,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    msgs = build_all()
    pubs = {t: node.create_publisher(type(m), t, qos) for t, m in msgs.items()}
    end = time.monotonic() + 30
    while time.monotonic() < end:
        for t, m in msgs.items():
            pubs[t].publish(m)
        print("published", flush=True)
        time.sleep(0.2)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()

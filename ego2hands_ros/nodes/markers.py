# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""visualization_msgs/MarkerArray for tracked hands: skeleton lines, joint spheres, mesh.

The mesh is optional.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from ..core.draw import SIDE_COLOURS
from ..core.joints import BONES
from ..core.types import HandSide


def _colour(side: HandSide, a: float = 1.0) -> ColorRGBA:
    r, g, b = SIDE_COLOURS[HandSide(side)]
    return ColorRGBA(r=r / 255.0, g=g / 255.0, b=b / 255.0, a=a)


def hand_markers(
    header: Header,
    tracks: Sequence,
    meshes: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
    lifetime_s: float = 0.5,
) -> MarkerArray:
    """Markers for each track (objects with side, track_id, joints (21,3) m, state).

    ``meshes`` maps a track index to (vertices (V,3) m, faces (F,3)) when a mesh model is in use.
    """
    arr = MarkerArray()
    life = Duration(sec=int(lifetime_s), nanosec=int((lifetime_s % 1) * 1e9))
    clear = Marker(header=header, action=Marker.DELETEALL)
    arr.markers.append(clear)
    for k, t in enumerate(tracks):
        if getattr(t, "state", "tracking") in ("failed",) or not np.all(np.isfinite(t.joints)):
            continue
        j = np.asarray(t.joints, float)
        side = HandSide(t.side)
        ns = f"hand_{side.name.lower()}"
        lines = Marker(
            header=header, ns=ns, id=0, type=Marker.LINE_LIST, action=Marker.ADD, lifetime=life
        )
        lines.scale.x = 0.004
        lines.color = _colour(side)
        lines.pose.orientation.w = 1.0
        pts = [Point(x=x, y=y, z=z) for x, y, z in j.tolist()]
        lines.points = [pts[i] for a, b in BONES for i in (a, b)]
        spheres = Marker(
            header=header, ns=ns, id=1, type=Marker.SPHERE_LIST, action=Marker.ADD, lifetime=life
        )
        spheres.scale.x = spheres.scale.y = spheres.scale.z = 0.008
        spheres.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        spheres.pose.orientation.w = 1.0
        spheres.points = pts
        arr.markers += [lines, spheres]
        if meshes and k in meshes:
            v, f = meshes[k]
            mesh = Marker(
                header=header,
                ns=ns,
                id=2,
                type=Marker.TRIANGLE_LIST,
                action=Marker.ADD,
                lifetime=life,
            )
            mesh.scale.x = mesh.scale.y = mesh.scale.z = 1.0
            mesh.color = _colour(side, 0.6)
            mesh.pose.orientation.w = 1.0
            tri = np.asarray(v, float)[np.asarray(f, int).reshape(-1)]
            mesh.points = [Point(x=x, y=y, z=z) for x, y, z in tri.tolist()]
            arr.markers.append(mesh)
    return arr

"""The wrist frame published with every track."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ego2hands_ros.core.geometry import wrist_frame
from ego2hands_ros.core.types import HandSide


def _hand(side: HandSide) -> np.ndarray:
    """A flat hand in the x-y plane, fingers along -y (up in the image), palm facing the camera (-z)."""
    j = np.zeros((21, 3))
    sign = 1.0 if side == HandSide.RIGHT else -1.0
    # a right hand held up with its palm towards the camera has its thumb on the image's right (+x)
    for k, x in zip((5, 9, 13, 17), (0.02, 0.0, -0.02, -0.04)):
        j[k] = [sign * x, -0.09, 0.5]
    j[:, 2] = 0.5
    return j


def test_wrist_frame_axes_both_sides() -> None:
    for side in (HandSide.RIGHT, HandSide.LEFT):
        j = _hand(side)
        pos, q = wrist_frame(j, side)
        np.testing.assert_allclose(pos, j[0])
        R = Rotation.from_quat(q).as_matrix()
        np.testing.assert_allclose(R @ [1, 0, 0], [0, -1, 0], atol=1e-9)  # x: towards the middle MCP
        # palm faces the camera, so the outward palm normal points at it (-z), for both sides
        np.testing.assert_allclose(R @ [0, 0, 1], [0, 0, -1], atol=1e-9)
        assert np.isclose(np.linalg.det(R), 1.0)


def test_wrist_frame_degenerate_is_identity() -> None:
    pos, q = wrist_frame(np.full((21, 3), np.nan), HandSide.LEFT)
    np.testing.assert_allclose(q, [0, 0, 0, 1])
    _, q = wrist_frame(np.zeros((21, 3)), HandSide.RIGHT)
    np.testing.assert_allclose(q, [0, 0, 0, 1])

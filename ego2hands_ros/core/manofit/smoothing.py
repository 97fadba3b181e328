# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Temporal smoothing of the tracker's published parameters: the One Euro filter.

The One Euro filter (Casiez, Roussel and Vogel, "1 Euro Filter: A Simple Speed-based Low-pass
Filter for Noisy Input in Interactive Systems", CHI 2012) is a first-order low-pass whose cutoff
rises with the signal's speed: ``cutoff = min_cutoff + beta * |dx/dt|`` (the speed itself
low-passed at ``d_cutoff``). Slow motion is smoothed hard (jitter goes), fast motion passes with
little lag.

A first-order low-pass at cutoff ``fc`` delays a constant-speed signal by ``1 / (2 pi fc)``
seconds; :func:`one_euro_lag_s` gives that figure for a speed, which is the added latency the docs
state.

:class:`ParamSmoother` applies it to one hand's 51 ManoFit parameters (global orientation as a unit
quaternion kept in one hemisphere, so the axis-angle wrap at pi never reaches the filter;
articulation; translation); the tracker computes the published joints from the smoothed parameters,
so joints and parameters stay consistent.
"""

from __future__ import annotations

import math

import numpy as np


def _alpha(cutoff_hz: np.ndarray, dt: float) -> np.ndarray:
    tau = 1.0 / (2.0 * np.pi * np.asarray(cutoff_hz, float))
    return 1.0 / (1.0 + tau / dt)


def rotvec_to_quat(v: np.ndarray) -> np.ndarray:
    """(3,) rotation vector -> (4,) unit quaternion (x, y, z, w), w = cos(angle / 2)."""
    angle = math.sqrt(float(v @ v))
    half = 0.5 * angle
    # sin(angle / 2) / angle, with its series near 0
    k = math.sin(half) / angle if angle > 1e-6 else 0.5 - angle * angle / 48.0
    return np.array([k * v[0], k * v[1], k * v[2], math.cos(half)])


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion (x, y, z, w) -> (3,) rotation vector with angle in [0, pi]."""
    if q[3] < 0.0:
        q = -q
    s = math.sqrt(float(q[0:3] @ q[0:3]))
    angle = 2.0 * math.atan2(s, float(q[3]))
    # angle / sin(angle / 2), with its series near 0
    k = angle / math.sin(0.5 * angle) if angle > 1e-6 else 2.0 + angle * angle / 12.0
    return k * q[0:3]


def one_euro_lag_s(speed: float, min_cutoff_hz: float, beta: float) -> float:
    """Steady-state delay (s) on a signal moving at ``speed`` (in the inverse unit of ``beta``)."""
    return 1.0 / (2.0 * math.pi * (min_cutoff_hz + beta * abs(speed)))


class OneEuroFilter:
    """Element-wise One Euro filter of a fixed-size vector.

    ``min_cutoff_hz`` and ``beta`` are scalars or arrays broadcast to the vector (``beta`` in
    1 / (the element's unit per second)); ``d_cutoff_hz`` low-passes the speed estimate.
    """

    def __init__(
        self,
        min_cutoff_hz: float | np.ndarray,
        beta: float | np.ndarray,
        d_cutoff_hz: float = 1.0,
    ) -> None:
        self.min_cutoff = np.asarray(min_cutoff_hz, float)
        self.beta = np.asarray(beta, float)
        self.d_cutoff = float(d_cutoff_hz)
        self._x: "np.ndarray | None" = None
        self._dx: "np.ndarray | None" = None
        self._t: "float | None" = None

    def reset(self) -> None:
        """Forget the history (the next sample passes unchanged)."""
        self._x = self._dx = self._t = None

    def __call__(self, x: np.ndarray, t_s: float) -> np.ndarray:
        """Filter sample ``x`` taken at ``t_s`` seconds; returns the smoothed vector (a copy)."""
        x = np.asarray(x, float)
        if self._x is None or self._t is None or t_s <= self._t or self._x.shape != x.shape:
            self._x, self._dx, self._t = x.copy(), np.zeros_like(x), float(t_s)
            return x.copy()
        dt = float(t_s) - self._t
        dx = (x - self._x) / dt
        a_d = 1.0 / (1.0 + (1.0 / (2.0 * math.pi * self.d_cutoff)) / dt)  # _alpha of a scalar
        self._dx = self._dx + a_d * (dx - self._dx)
        cutoff = self.min_cutoff + self.beta * np.abs(self._dx)
        a = _alpha(cutoff, dt)
        self._x = self._x + a * (x - self._x)
        self._t = float(t_s)
        return self._x.copy()


class ParamSmoother:
    """One Euro filter of one hand's (51,) parameters (orient 0:3, articulation, transl 48:51).

    Angles (quaternion components and articulation, radians) use ``beta_angle`` (per rad/s),
    translation uses ``beta_transl`` (per m/s).
    """

    def __init__(
        self, min_cutoff_hz: float, beta_angle: float, beta_transl: float, d_cutoff_hz: float = 1.0
    ) -> None:
        beta = np.r_[np.full(4 + 45, beta_angle), np.full(3, beta_transl)]
        self.filter = OneEuroFilter(min_cutoff_hz, beta, d_cutoff_hz)
        self._q_prev: "np.ndarray | None" = None

    def reset(self) -> None:
        self.filter.reset()
        self._q_prev = None

    def __call__(self, x: np.ndarray, t_s: float) -> np.ndarray:
        """Smoothed copy of the (51,) parameter vector ``x`` sampled at ``t_s`` seconds."""
        x = np.asarray(x, float)
        q = rotvec_to_quat(x[0:3])
        if self._q_prev is not None and float(q @ self._q_prev) < 0.0:
            q = -q  # q and -q are one rotation: stay in the previous hemisphere
        self._q_prev = q
        y = self.filter(np.concatenate([q, x[3:51]]), t_s)
        q = y[0:4]
        qn = q / max(math.sqrt(float(q @ q)), 1e-12)  # np.linalg.norm(q)'s arithmetic
        out = np.empty(51)
        out[0:3] = quat_to_rotvec(qn)
        out[3:51] = y[4:52]
        return out


__all__ = ["OneEuroFilter", "ParamSmoother", "one_euro_lag_s", "quat_to_rotvec", "rotvec_to_quat"]

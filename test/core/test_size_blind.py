# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The size-blind estimate behind bench manofit's floor: what one camera can know of hand size."""

from __future__ import annotations

import numpy as np
import pytest

from ego2hands_ros.core.handmodel import HandModel
from ego2hands_ros.core.manofit.shape import ShapeBasis
from ego2hands_ros.core.manofit.synthetic import (
    RealisticNoise,
    draw_shape,
    expected_size_blind_error,
    size_blind_factors,
)


@pytest.fixture(scope="module")
def basis(model: HandModel) -> ShapeBasis:
    return ShapeBasis(model)


def _same_proportions(basis: ShapeBasis, shape: np.ndarray, f: float) -> np.ndarray:
    """Return the shape whose rest skeleton is ``f`` times ``shape``'s (same proportions)."""
    d = basis.template_shape()
    return f * (shape + d) - d


def test_same_proportions_get_the_same_size(basis: ShapeBasis) -> None:
    # a size-blind estimate depends on the proportions only: two hands that differ by a uniform
    # scale are given the same absolute size
    rng = np.random.default_rng(3)
    for _ in range(5):
        shape = draw_shape(rng, RealisticNoise())
        big = _same_proportions(basis, shape, 1.08)
        np.testing.assert_allclose(basis.rest(big), 1.08 * basis.rest(shape), atol=1e-9)
        f, f_big = size_blind_factors(basis, np.array([shape, big]), 1.0)
        est, est_big = f * basis.size(shape), f_big * basis.size(big)
        assert est == pytest.approx(est_big, rel=1e-3)


def test_it_errs_by_the_spread_the_proportions_do_not_explain(basis: ShapeBasis) -> None:
    rng = np.random.default_rng(4)
    shapes = [draw_shape(rng, RealisticNoise()) for _ in range(400)]
    err = size_blind_factors(basis, np.array(shapes), 1.0) - 1
    sizes = np.array([basis.size(s) for s in shapes]) / basis.size(np.zeros(10))
    # unbiased, and clearly better than guessing the prior's size (the spread of sizes itself),
    # yet several per cent: the proportions tell little about the size
    assert abs(err.mean()) < 0.01
    assert 0.02 < np.abs(err).mean() < 0.8 * np.abs(sizes - 1).mean()
    # the mean shape's proportions: near its own size (1.5 % more: more shapes of larger radius
    # share them), and a narrower prior leaves less to guess
    assert size_blind_factors(basis, np.zeros((1, 10)), 1.0)[0] == pytest.approx(1.0, abs=0.03)
    narrow = RealisticNoise(shape_std=0.5)
    assert expected_size_blind_error(basis, narrow, n=200) < 0.6 * expected_size_blind_error(
        basis, RealisticNoise(), n=200
    )
    assert expected_size_blind_error(basis, RealisticNoise(shape_std=0)) == 0

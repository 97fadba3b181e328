# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""MANO pkl loader: restricted unpickling, layout checks, LBS on a small fake model made here."""

from __future__ import annotations

import os
import pickle
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse
import torch

from ego2hands_ros.core.errors import ModelLoadError
from ego2hands_ros.core.handmodel import load_mano_model
from ego2hands_ros.core.handmodel.open_model import open_model_arrays
from ego2hands_ros.core.joints import MANO_TIP_VERTICES, MANO_TO_OPENPOSE


def _fake_chumpy_module():
    mod = types.ModuleType("chumpy.ch")

    class Ch:  # pickles as chumpy.ch.Ch with its array in the state, like the real files
        def __init__(self, x):
            self.x = x

    Ch.__module__ = "chumpy.ch"
    Ch.__qualname__ = "Ch"
    mod.Ch = Ch
    return mod


def _fake_mano(nv: int = 800, seed: int = 0) -> dict:
    """Build a small model with MANO's keys.

    Its vertices are near the open model's joints so that the regressed joints are the open
    skeleton; each vertex is skinned to one joint.
    """
    rng = np.random.default_rng(seed)
    j21 = open_model_arrays()["joint_template"]
    native = np.zeros((21, 3))
    native[list(MANO_TO_OPENPOSE)] = j21
    v = np.repeat(native[:16], nv // 16, axis=0) + rng.normal(0, 1e-3, (nv // 16 * 16, 3))
    v = v[:nv]
    owner = np.repeat(np.arange(16), nv // 16)[:nv]
    tips_owner = {
        745: 15,
        317: 3,
        444: 6,
        556: 12,
        673: 9,
    }  # thumb, index, middle, ring, pinky distal joints
    for t, (vid, j) in enumerate(tips_owner.items()):
        v[vid] = native[16 + t]
        owner[vid] = j
    jreg = np.zeros((16, nv))
    for j in range(16):
        members = np.flatnonzero((owner == j) & ~np.isin(np.arange(nv), list(tips_owner)))
        jreg[j, members] = 1.0 / len(members)
    weights = np.zeros((nv, 16))
    weights[np.arange(nv), owner] = 1.0
    weights[list(tips_owner)] = 0.0
    for vid, j in tips_owner.items():
        weights[vid, j] = 1.0
    return {
        "v_template": v,
        "shapedirs": rng.normal(0, 1e-3, (nv, 3, 10)),
        "posedirs": np.zeros((nv, 3, 135)),
        "J_regressor": scipy.sparse.csc_matrix(jreg),
        "weights": weights,
        "f": rng.integers(0, nv, (50, 3)),
        "hands_mean": np.zeros(45),
        "kintree_table": np.array(
            [[2**32 - 1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14], list(range(16))]
        ),
        "hands_components": np.eye(45),
    }


def _write(path, data, chumpy: bool = True):
    if chumpy:
        mod = _fake_chumpy_module()
        sys.modules["chumpy"] = types.ModuleType("chumpy")
        sys.modules["chumpy.ch"] = mod
        try:
            data = dict(data)
            data["v_template"] = mod.Ch(data["v_template"])
            data["shapedirs"] = mod.Ch(data["shapedirs"])
            with open(path, "wb") as fh:
                pickle.dump(data, fh, protocol=2)
        finally:
            del sys.modules["chumpy.ch"], sys.modules["chumpy"]
    else:
        with open(path, "wb") as fh:
            pickle.dump(data, fh, protocol=2)


def test_load_fake_mano_and_skin(tmp_path: Path) -> None:
    d = _fake_mano()
    _write(tmp_path / "MANO_RIGHT.pkl", d)
    model = load_mano_model(str(tmp_path))
    assert model.name == "mano" and model.faces.shape == (50, 3) and model.pinky_coupling
    z = torch.zeros(2, 3)
    pose = torch.zeros(2, 45)
    pose[1, 5] = 1.0  # index PIP flexion
    out = model(torch.zeros(2, 10), pose, z, z)
    assert out.vertices.shape == (2, 800, 3) and out.joints.shape == (2, 21, 3)
    # rest: joints = regressed joints (wrist at the origin), tips = the tip vertices
    j21 = open_model_arrays()["joint_template"]
    assert np.abs(out.joints[0].numpy() - j21).max() < 2e-3
    assert torch.allclose(out.joints[0, 4], out.vertices[0, MANO_TIP_VERTICES[0]])
    # skinning follows the skeleton: the posed index tip matches the numpy kinematics
    kin = model.kinematics_np()
    x = np.concatenate([np.zeros(3), pose[1].numpy(), np.zeros(3)])[None]
    j, _ = kin.forward(x, False)
    assert np.abs(j[0] - out.joints[1].double().numpy()).max() < 1e-3
    assert out.joints[1, 8, 1] < out.joints[0, 8, 1] - 0.01  # flexed towards the palm (-y)
    left = model(torch.zeros(2, 10), pose, z, z, is_left=True)
    assert torch.allclose(left.vertices[..., 0], -out.vertices[..., 0])
    assert torch.equal(model.faces_for(True)[:, 1], model.faces[:, 2])


def test_left_file_is_mirrored(tmp_path: Path) -> None:
    d = _fake_mano()
    d_left = dict(d)
    d_left["v_template"] = d["v_template"] * [-1, 1, 1]
    _write(tmp_path / "MANO_LEFT.pkl", d_left, chumpy=False)
    model = load_mano_model(tmp_path / "MANO_LEFT.pkl")
    assert np.abs(model.v_template.numpy() - d["v_template"]).max() < 1e-6


class _Evil:
    def __reduce__(self) -> tuple:
        return (os.system, ("echo pwned > /dev/null",))


def test_refuses_code_in_pickle(tmp_path: Path) -> None:
    d = _fake_mano()
    d["hands_mean"] = _Evil()
    _write(tmp_path / "MANO_RIGHT.pkl", d, chumpy=False)
    with pytest.raises(ModelLoadError, match="refusing to load"):
        load_mano_model(tmp_path / "MANO_RIGHT.pkl")


def test_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(ModelLoadError, match="no MANO_RIGHT.pkl"):
        load_mano_model(tmp_path)
    with pytest.raises(ModelLoadError, match="does not exist"):
        load_mano_model(tmp_path / "nope.pkl")
    d = _fake_mano()
    del d["posedirs"]
    _write(tmp_path / "MANO_RIGHT.pkl", d, chumpy=False)
    with pytest.raises(ModelLoadError, match="missing keys"):
        load_mano_model(tmp_path)
    (tmp_path / "MANO_RIGHT.pkl").write_bytes(b"not a pickle")
    with pytest.raises(ModelLoadError, match="not a readable MANO pkl"):
        load_mano_model(tmp_path)

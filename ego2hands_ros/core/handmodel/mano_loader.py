# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Loader for the official MANO_RIGHT.pkl / MANO_LEFT.pkl (never shipped: licence-restricted).

The files are Python-2 pickles that reference chumpy and scipy.sparse objects. They are read with a
restricted unpickler: only numpy's array reconstruction and a fixed set of class names are
resolved, chumpy arrays and scipy sparse matrices are replaced by inert stand-ins whose state is
converted to numpy; any other global (``os.system``, ``builtins.eval``, ...) raises
:class:`ModelLoadError`, so no pickled code can run.

A left-hand file is mirrored (x -> -x) into a right-hand model, because this project represents a
left hand as the mirror image of a right hand (see :mod:`.model`).
"""

from __future__ import annotations

import copyreg
import io
import pickle
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

try:  # numpy >= 2
    from numpy._core import multiarray as _multiarray
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.core import multiarray as _multiarray

from ..errors import ModelLoadError
from ..joints import MANO_TIP_VERTICES, MANO_TO_OPENPOSE

if TYPE_CHECKING:
    from .model import HandModel

REQUIRED = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "f", "hands_mean")


class _Inert:
    """Stand-in for chumpy / scipy objects: keeps the pickled state, runs nothing."""

    def __init__(self, *args, **kwargs) -> None:
        self.args = args
        self.state = None

    def __setstate__(self, state) -> None:
        self.state = state


class _ChStub(_Inert):
    pass


class _SparseStub(_Inert):
    pass


_NUMPY_OK = {
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"),
}


class _RestrictedUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):
        if (module, name) in _NUMPY_OK:
            if name in ("_reconstruct", "scalar"):
                return getattr(_multiarray, name)
            return getattr(np, name)
        if module == "copyreg" and name == "_reconstructor":
            return _safe_reconstructor
        if module == "_codecs" and name == "encode":
            return _safe_encode
        if module.startswith("chumpy"):
            return _ChStub
        if module.startswith("scipy.sparse") and name in (
            "csc_matrix",
            "csr_matrix",
            "coo_matrix",
        ):
            return _SparseStub
        raise ModelLoadError(
            f"refusing to load {module}.{name} from a MANO pkl (only arrays are allowed)"
        )


def _safe_encode(obj, encoding="utf-8"):
    """Python 3 pickles bytes as _codecs.encode(str, 'latin1'): allow exactly that."""
    if not isinstance(obj, str) or encoding not in ("latin1", "latin-1"):
        raise ModelLoadError("refusing a non-bytes _codecs.encode call in a MANO pkl")
    return obj.encode("latin1")


def _safe_reconstructor(cls, base, state):
    if cls not in (_ChStub, _SparseStub) or base is not object:
        raise ModelLoadError(f"refusing to reconstruct {cls!r} from a MANO pkl")
    return copyreg._reconstructor(cls, base, state)


def _to_array(v: object, key: str) -> np.ndarray:
    if isinstance(v, _ChStub):
        st = v.state if isinstance(v.state, dict) else {}
        for k in ("x", "a", "_x"):
            if k in st:
                return _to_array(st[k], key)
        raise ModelLoadError(
            f"MANO pkl: cannot read chumpy array {key!r} (state keys {sorted(st)})"
        )
    if isinstance(v, _SparseStub):
        st = v.state if isinstance(v.state, dict) else {}
        try:
            data, ind, ptr = (np.asarray(st[k]) for k in ("data", "indices", "indptr"))
            shape = tuple(st.get("_shape", st.get("shape")))
        except (KeyError, TypeError) as err:
            raise ModelLoadError(f"MANO pkl: cannot read sparse matrix {key!r}") from err
        dense = np.zeros(shape)
        # CSC: column j holds data[ptr[j]:ptr[j+1]] at rows ind[...]
        for j in range(len(ptr) - 1):
            dense[ind[ptr[j] : ptr[j + 1]], j] = data[ptr[j] : ptr[j + 1]]
        return dense
    try:
        return np.asarray(v, dtype=np.float64) if key != "f" else np.asarray(v, dtype=np.int64)
    except (TypeError, ValueError) as err:
        raise ModelLoadError(f"MANO pkl: {key!r} is not an array") from err


def read_mano_pkl(path: str | Path) -> dict[str, np.ndarray]:
    """Read the arrays of a MANO pkl as numpy (restricted unpickling)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise ModelLoadError(f"cannot read MANO file {p}: {err}") from err
    try:
        data = _RestrictedUnpickler(io.BytesIO(raw), encoding="latin1").load()
    except ModelLoadError:
        raise
    except Exception as err:
        raise ModelLoadError(
            f"{p} is not a readable MANO pkl: {type(err).__name__}: {err}"
        ) from err
    if not isinstance(data, dict):
        raise ModelLoadError(f"{p}: expected a dict of arrays, got {type(data).__name__}")
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise ModelLoadError(
            f"{p}: missing keys {missing} (is this MANO_RIGHT.pkl / MANO_LEFT.pkl?)"
        )
    out = {k: _to_array(data[k], k) for k in REQUIRED}
    v = out["v_template"].shape[0]
    checks = {
        "v_template": (v, 3),
        "shapedirs": (v, 3, 10),
        "posedirs": (v, 3, 135),
        "J_regressor": (16, v),
        "weights": (v, 16),
        "hands_mean": (45,),
    }
    for k, shp in checks.items():
        if out[k].shape != shp:
            raise ModelLoadError(f"{p}: {k} has shape {out[k].shape}, expected {shp}")
    if out["f"].ndim != 2 or out["f"].shape[1] != 3:
        raise ModelLoadError(f"{p}: f has shape {out['f'].shape}, expected (F, 3)")
    if v <= max(MANO_TIP_VERTICES):
        raise ModelLoadError(
            f"{p}: {v} vertices, the fingertip vertices need at least {max(MANO_TIP_VERTICES) + 1}"
        )
    return out


def _mirror_left(d: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Turn a left-hand MANO into the equivalent right-hand model mirrored in x."""
    m = np.array([-1.0, 1.0, 1.0])
    out = dict(d)
    out["v_template"] = d["v_template"] * m
    out["shapedirs"] = d["shapedirs"] * m[None, :, None]
    # pose features (R - I)_ab of mirrored rotations M R M flip sign by m_a m_b; outputs flip in x
    sign = np.tile(np.outer(m, m).reshape(9), 15)
    out["posedirs"] = d["posedirs"] * m[None, :, None] * sign[None, None, :]
    # axis-angle of M R M is (x, -y, -z)
    out["hands_mean"] = d["hands_mean"] * np.tile([1.0, -1.0, -1.0], 15)
    out["f"] = d["f"][:, [0, 2, 1]]
    return out


def load_mano_model(path: str | Path) -> HandModel:
    """Load a :class:`~ego2hands_ros.core.handmodel.model.HandModel` from a MANO pkl.

    The source is MANO_RIGHT.pkl / MANO_LEFT.pkl or a folder holding one (MANO_RIGHT.pkl
    preferred).

    Raises
    ------
    ModelLoadError
        missing file, unsafe or malformed pickle, wrong array shapes.

    """
    from .model import HandModel

    p = Path(path).expanduser()
    if p.is_dir():
        for name in ("MANO_RIGHT.pkl", "MANO_LEFT.pkl"):
            if (p / name).is_file():
                p = p / name
                break
        else:
            raise ModelLoadError(
                f"no MANO_RIGHT.pkl or MANO_LEFT.pkl in {p} (download them from "
                "https://mano.is.tue.mpg.de after registering; they are not shipped)"
            )
    if not p.is_file():
        raise ModelLoadError(f"MANO file {p} does not exist")
    d = read_mano_pkl(p)
    if "LEFT" in p.name.upper():
        d = _mirror_left(d)
    j16 = d["J_regressor"] @ d["v_template"]
    jd16 = np.einsum("jv,vck->jck", d["J_regressor"], d["shapedirs"])
    tips = list(MANO_TIP_VERTICES)
    native = np.concatenate([j16, d["v_template"][tips]], 0)
    native_d = np.concatenate([jd16, d["shapedirs"][tips]], 0)
    order = list(MANO_TO_OPENPOSE)
    mesh = {
        "v_template": d["v_template"],
        "shapedirs": d["shapedirs"],
        "posedirs": d["posedirs"],
        "J_regressor": d["J_regressor"],
        "weights": d["weights"],
        "faces": d["f"],
    }
    return HandModel(
        native[order],
        native_d[order],
        np.tile(np.eye(3), (21, 1, 1)),
        d["hands_mean"],
        name="mano",
        pinky_coupling=True,
        mesh=mesh,
    )

# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands fit``: fit the hand model to 2D (+ optional 3D canonical) keypoints.

Two modes (the first positional word):

``ego2hands fit keypoints IN.json [-o OUT.json]``
    One image. IN.json: ``{"K": [[fx,0,cx],[0,fy,cy],[0,0,1]] (or 9 values), "width": W, "height":
    H, "hands": [{"side": "right", "keypoints_2d": 21 x [u, v] or [u, v, conf], "confidence": 21
    values (optional), "canonical_3d": 21 x [x, y, z] (optional), "init": {"pose": 45,
    "global_orient": 3, "transl": 3} (optional)}]}``. With ``init`` the supervised fit runs (any
    1..21 joints, missing joints as confidence 0 or null); without, the unsupervised fit
    (canonical_3d strongly advised).
``ego2hands fit coco IN.json -o OUT.json``
    2D->3D conversion of a COCO-style keypoint file (``keypoints`` of 21 x 3 per annotation, or
    COCO-WholeBody ``lefthand_kpts`` / ``righthand_kpts`` with ``*_valid`` flags), with a progress
    bar and per-instance residuals. K per image from ``--focal`` or ``--hfov`` (principal point at
    the image centre); ``--canonical FILE`` may give 3D canonical poses per annotation id.

Output JSON: MANO parameters (shape, pose, global_orient, transl in metres) and global joints (21 x
3, metres, camera frame) per hand, with ``ok``, ``message`` and residuals. Files are written
atomically.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

HELP = (
    "fit the hand model to 2D (+ 3D canonical) keypoints: one image (keypoints) or a COCO file "
    "(coco)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "mode",
        choices=("keypoints", "coco"),
        help="keypoints: one image's JSON; coco: a COCO-style file",
    )
    parser.add_argument("input", help="input JSON file")
    parser.add_argument(
        "-o", "--output", help="output JSON (default: stdout for keypoints, required for coco)"
    )
    parser.add_argument(
        "--solver", choices=("fast", "adam"), default="fast", help="fitting solver (default fast)"
    )
    parser.add_argument(
        "--mano", help="path to MANO_RIGHT.pkl (or its folder); default: the open hand model"
    )
    parser.add_argument(
        "--joint-offsets",
        default="none",
        metavar="NAME_OR_FILE",
        help="the open model's skeleton moved to the keypoints' convention: 'none' (default: "
        "the model as it is, for annotated keypoints), 'mediapipe' (keypoints from MediaPipe, "
        "as the pipeline's) or an `ego2hands calibrate offsets` JSON file",
    )
    parser.add_argument(
        "--side",
        choices=("left", "right"),
        default="right",
        help="coco: side of plain 'keypoints' annotations (default right)",
    )
    parser.add_argument(
        "--focal", type=float, help="coco: focal length in pixels (default from --hfov)"
    )
    parser.add_argument(
        "--hfov", type=float, default=60.0, help="coco: horizontal field of view, degrees"
    )
    parser.add_argument(
        "--canonical", help="coco: JSON {annotation_id: 21 x 3 canonical pose} (optional)"
    )
    parser.add_argument("--limit", type=int, help="coco: only the first N instances")
    parser.add_argument("--batch", type=int, default=64, help="coco: instances per solver batch")


def write_json_atomic(path: str | Path, obj: object) -> None:
    """Write JSON to a temp file next to ``path``, renamed over ``path`` (never half-written)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.parent))
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(obj, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _read_json(path: str) -> object:
    from ..core.errors import InputError

    try:
        with open(path) as fh:
            return json.load(fh)
    except json.JSONDecodeError as err:
        raise InputError(f"{path} is not valid JSON: {err}") from err


def _model(args):
    if args.mano:
        from ..core.handmodel import load_mano_model

        return load_mano_model(args.mano)
    from ..core.handmodel import default_hand_model

    return default_hand_model()


def _keypoints(raw, where: str) -> tuple[np.ndarray, np.ndarray | None]:
    from ..core.errors import InputError

    try:
        arr = np.array(
            [
                (
                    [np.nan if v is None else float(v) for v in row]
                    if row is not None
                    else [np.nan] * 2
                )
                for row in raw
            ],
            dtype=float,
        )
    except (TypeError, ValueError) as err:
        raise InputError(f"{where}: keypoints_2d must be 21 x [u, v] or [u, v, c]: {err}") from err
    if arr.ndim != 2 or arr.shape[0] != 21 or arr.shape[1] not in (2, 3):
        raise InputError(f"{where}: keypoints_2d must be 21 x 2 or 21 x 3, got {arr.shape}")
    return arr[:, :2], (arr[:, 2] if arr.shape[1] == 3 else None)


def _run_keypoints(args) -> int:
    from ..core.errors import InputError
    from ..core.manofit import HandObservation, ManoFitConfig, fit_supervised, fit_unsupervised
    from ..core.types import CameraIntrinsics, HandSide

    data = _read_json(args.input)
    if not isinstance(data, dict) or "K" not in data or "hands" not in data:
        raise InputError(
            f"{args.input}: expected an object with 'K', 'width', 'height' and 'hands'"
        )
    intr = CameraIntrinsics.from_K(
        data["K"], int(data.get("width", 0) or 0), int(data.get("height", 0) or 0)
    )
    cfg = ManoFitConfig(solver=args.solver, joint_offsets=args.joint_offsets)
    model = _model(args)
    out = []
    for n, h in enumerate(data["hands"]):
        where = f"{args.input}: hands[{n}]"
        q, c = _keypoints(h.get("keypoints_2d"), where)
        if h.get("confidence") is not None:
            c = np.array([0.0 if v is None else float(v) for v in h["confidence"]])
        can = np.asarray(h["canonical_3d"], float) if h.get("canonical_3d") is not None else None
        obs = HandObservation(HandSide.parse(h.get("side", "right")), q, c, can)
        init = h.get("init")
        if init:
            r = fit_supervised(
                obs,
                intr,
                init.get("pose", np.zeros(45)),
                init.get("global_orient", np.zeros(3)),
                init.get("transl", [0, 0, 0.5]),
                model,
                cfg,
            )
        else:
            r = fit_unsupervised([obs], intr, model, cfg)[0]
        out.append(r.to_dict())
    result = {"model": model.name, "solver": args.solver, "hands": out}
    if args.output:
        write_json_atomic(args.output, result)
    else:
        json.dump(result, sys.stdout)
        print()
    return 0 if all(h["ok"] for h in out) else 1


def _coco_instances(data: dict, default_side: str):
    """Yield (annotation_id, image_id, side, keypoints (21, 3))."""
    for a in data.get("annotations", []):
        if "lefthand_kpts" in a or "righthand_kpts" in a:
            for side in ("left", "right"):
                k = a.get(f"{side}hand_kpts")
                if k is None or not a.get(f"{side}hand_valid", True):
                    continue
                arr = np.asarray(k, float).reshape(-1, 3)
                if arr.shape[0] == 21:
                    yield a.get("id"), a.get("image_id"), side, arr
        elif "keypoints" in a:
            arr = np.asarray(a["keypoints"], float).reshape(-1, 3)
            if arr.shape[0] == 21:
                yield a.get("id"), a.get("image_id"), a.get("hand_type", default_side), arr


def _run_coco(args) -> int:
    from tqdm import tqdm

    from ..core.errors import InputError
    from ..core.manofit import HandObservation, ManoFitConfig, fit_unsupervised
    from ..core.types import CameraIntrinsics, HandSide

    if not args.output:
        raise InputError("fit coco needs -o/--output")
    data = _read_json(args.input)
    if not isinstance(data, dict) or "annotations" not in data:
        raise InputError(f"{args.input}: not a COCO-style file (no 'annotations')")
    images = {im["id"]: im for im in data.get("images", [])}
    canon = {}
    if args.canonical:
        canon = {str(k): np.asarray(v, float) for k, v in dict(_read_json(args.canonical)).items()}
    inst = list(_coco_instances(data, args.side))
    if args.limit:
        inst = inst[: args.limit]
    cfg = ManoFitConfig(solver=args.solver, joint_offsets=args.joint_offsets)
    model = _model(args)
    groups: dict[tuple[int, int], list[int]] = {}
    for n, (_, img_id, _, _) in enumerate(inst):
        im = images.get(img_id, {})
        groups.setdefault((int(im.get("width", 640)), int(im.get("height", 480))), []).append(n)
    results: list[dict] = [{} for _ in inst]
    bar = tqdm(total=len(inst), desc="fit", unit="hand", file=sys.stderr)
    for (w, h), members in groups.items():
        if args.focal:
            intr = CameraIntrinsics(args.focal, args.focal, w / 2.0, h / 2.0, w, h)
        else:
            intr = CameraIntrinsics.estimate(w, h, args.hfov)
        for s in range(0, len(members), max(1, args.batch)):
            chunk = members[s : s + args.batch]
            obs = []
            for n in chunk:
                aid, _, side, k = inst[n]
                conf = np.where(k[:, 2] > 0, 1.0, 0.0)
                obs.append(
                    HandObservation(HandSide.parse(side), k[:, :2], conf, canon.get(str(aid)))
                )
            for n, r in zip(chunk, fit_unsupervised(obs, intr, model, cfg)):
                aid, img_id, side, _ = inst[n]
                d = r.to_dict()
                d.update(annotation_id=aid, image_id=img_id, K=intr.K.tolist())
                results[n] = d
            bar.update(len(chunk))
    bar.close()
    ok = [r for r in results if r.get("ok")]
    res2d = [r["residual_2d_px"] for r in ok if r["residual_2d_px"] is not None]
    summary = {
        "instances": len(results),
        "ok": len(ok),
        "median_residual_2d_px": float(np.median(res2d)) if res2d else None,
    }
    write_json_atomic(
        args.output,
        {
            "model": model.name,
            "solver": args.solver,
            "source": str(args.input),
            "summary": summary,
            "instances": results,
        },
    )
    print(
        f"fitted {len(ok)}/{len(results)} hands, median 2D residual "
        f"{summary['median_residual_2d_px'] if res2d else float('nan'):.2f} px -> {args.output}",
        file=sys.stderr,
    )
    return 0


def run(args: argparse.Namespace) -> int:
    import torch

    torch.set_num_threads(min(2, torch.get_num_threads()))
    return _run_keypoints(args) if args.mode == "keypoints" else _run_coco(args)

# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The annotation tool's data: the items to annotate, their saved state, the hand-model actions.

Sources (``open_session``):

- a folder of images (``.png``, ``.jpg``, ...; K from ``camera.json`` ``{"K": 3x3}`` in the folder,
  else from ``hfov``);
- a rosbag2 folder or ``.mcap`` with ``/camera/image_raw`` (+ ``/camera/camera_info``), every
  ``every``-th frame;
- an ``ego2hands convert`` output folder (``instances.jsonl``): one item per instance, its fit as
  the start and its automatic verdict, for the manual pass.

One JSON file per item in the output folder (``<key>.json``): both hands' MANO parameters (shape,
pose, global_orient, transl in metres), the placed 2D joints (null where not placed), the model's
3D joints (metres, camera frame) and their 2D projection, and the verdict. Reopening loads saved
work. For a conversion source the manual verdicts are also collected in ``OUT/verdicts.json``.
"""

from __future__ import annotations

import datetime
import json
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..core.errors import InputError
from ..core.manofit.config import ManoFitConfig
from ..core.handmodel.limits import FREE_AXES_NP, JOINT_NAMES, POSE_LOWER_NP, POSE_UPPER_NP
from ..core.joints import BONES, KEYPOINT_NAMES, NUM_KEYPOINTS
from ..core.types import CameraIntrinsics, HandSide

SIDES = ("left", "right")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
# Fingers up, palm towards the camera: hand -x -> camera -y, hand -y -> camera -z (120 deg about
# 1,1,1).
DEFAULT_ORIENT = (1.2092, 1.2092, 1.2092)
DEFAULT_TRANSL = (0.08, 0.05, 0.5)
ORIENT_RANGE = (-3.1416, 3.1416)
TRANSL_RANGE = ((-1.0, 1.0), (-1.0, 1.0), (0.1, 3.0))
AXIS_NAMES = ("twist", "side", "flex")

#: The page's fits use its own model as it is (``joint_offsets`` 'none'): it draws with that model,
#: and the joints a user places follow the page's skeleton, not MediaPipe's keypoint convention.
FIT_CONFIG = ManoFitConfig(joint_offsets="none")


@dataclass
class Item:
    """One image to annotate. ``load`` returns (H, W, 3) uint8 RGB or raises InputError."""

    key: str
    label: str
    intrinsics: "CameraIntrinsics | None"
    load: Callable[[], np.ndarray]
    image_path: "str | None" = None
    start: dict = field(default_factory=dict)  # side -> initial hand state (conversion fits)
    auto_verdict: "str | None" = None
    reasons: list = field(default_factory=list)


def sliders() -> list[dict]:
    """Return the slider definitions: global orientation, translation, then the articulation axes.

    Every free articulation axis is listed within the joint limits (core/handmodel/limits.py),
    grouped by finger.
    """
    out = [
        {
            "group": "global",
            "name": f"orient {a}",
            "param": "global_orient",
            "index": i,
            "min": ORIENT_RANGE[0],
            "max": ORIENT_RANGE[1],
        }
        for i, a in enumerate("xyz")
    ]
    out += [
        {
            "group": "global",
            "name": f"transl {a} (m)",
            "param": "transl",
            "index": i,
            "min": TRANSL_RANGE[i][0],
            "max": TRANSL_RANGE[i][1],
        }
        for i, a in enumerate("xyz")
    ]
    for j, name in enumerate(JOINT_NAMES):
        for a in range(3):
            k = 3 * j + a
            if FREE_AXES_NP[k]:
                axis = (
                    AXIS_NAMES[a]
                    if not name.startswith("thumb")
                    else ("twist", "flex", "abduct")[a]
                )
                out.append(
                    {
                        "group": name.split("_")[0],
                        "name": f"{name} {axis}",
                        "param": "pose",
                        "index": k,
                        "min": float(POSE_LOWER_NP[k]),
                        "max": float(POSE_UPPER_NP[k]),
                    }
                )
    return out


def default_hand(side: str) -> dict:
    return {
        "present": False,
        "shape": [0.0] * 10,
        "pose": [0.0] * 45,
        "global_orient": list(DEFAULT_ORIENT),
        "transl": list(DEFAULT_TRANSL),
        "keypoints_2d": [None] * NUM_KEYPOINTS,
    }


def _safe_key(key: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in key)[:120] or "item"


def _decode_file(path: Path) -> np.ndarray:
    import cv2

    raw = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if raw is None:
        raise InputError(f"{path} does not decode as an image")
    return cv2.cvtColor(raw, cv2.COLOR_BGR2RGB)


def _folder_items(folder: Path, hfov: float) -> list[Item]:
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise InputError(
            f"{folder}: no images ({', '.join(IMAGE_SUFFIXES)}) and no instances.jsonl"
        )
    K = None
    cam = folder / "camera.json"
    if cam.exists():
        try:
            K = np.asarray(json.loads(cam.read_text())["K"], float).reshape(3, 3)
        except (OSError, KeyError, ValueError, TypeError) as err:
            raise InputError(f'{cam}: expected {{"K": 3x3}}: {err}') from err
    items = []
    for p in files:
        items.append(
            Item(
                key=_safe_key(p.stem),
                label=p.name,
                intrinsics=None,
                image_path=str(p),
                load=lambda p=p: _decode_file(p),
            )
        )
        items[-1].start = {"K": K, "hfov": hfov}
    return items


def _conversion_items(folder: Path) -> list[Item]:
    from ..evaluation.conversion import read_records

    recs = list(read_records(folder).values())
    if not recs:
        raise InputError(f"{folder / 'instances.jsonl'} holds no records")
    verdicts = {}
    vp = folder / "verdicts.json"
    if vp.exists():
        try:
            verdicts = json.loads(vp.read_text())
        except (OSError, json.JSONDecodeError):
            verdicts = {}
    items = []
    for r in recs:
        path = r.get("image")
        intr = None
        if r.get("K") is not None and r.get("width"):
            intr = CameraIntrinsics.from_K(r["K"], int(r["width"]), int(r["height"]))
        start = {}
        side = r.get("side", "right")
        h = default_hand(side)
        h["keypoints_2d"] = r.get("keypoints_2d") or [None] * NUM_KEYPOINTS
        if r.get("fit"):
            h.update(
                present=True,
                **{k: r["fit"][k] for k in ("shape", "pose", "global_orient", "transl")},
            )
        start[side] = h
        v = verdicts.get(r["key"], {})
        it = Item(
            key=_safe_key(str(r["key"])),
            label=f"{r['key']} ({side})",
            intrinsics=intr,
            image_path=path,
            load=(lambda p=path: _decode_file(Path(p))) if path else _no_image,
            start=start,
            auto_verdict=r.get("verdict"),
            reasons=list(r.get("reasons") or []),
        )
        it.start["manual"] = v.get("manual")
        it.start["source_key"] = str(r["key"])
        items.append(it)
    return items


def _no_image() -> np.ndarray:
    raise InputError("this instance names no image")


def _bag_items(path: Path, every: int, max_frames: int) -> list[Item]:
    from ..bags.reader import BagReader
    from ..msgconv import camera_info_to_intrinsics, image_to_array

    reader = BagReader(path)
    topic = "/camera/image_raw"
    if topic not in reader.topics:
        raise InputError(f"{path} has no {topic} topic")
    intr = None
    items: list[Item] = []
    n = 0
    for raw, msg in reader.decoded([topic, "/camera/camera_info"]):
        if raw.topic != topic:
            if intr is None:
                intr = camera_info_to_intrinsics(msg)
            continue
        n += 1
        if (n - 1) % every:
            continue
        try:
            img = image_to_array(msg)
        except InputError as err:
            img = err
        if isinstance(img, np.ndarray) and img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)

        def load(img=img) -> np.ndarray:
            if isinstance(img, Exception):
                raise InputError(f"this frame does not decode: {img}")
            return img

        items.append(
            Item(
                key=f"frame_{stamp}",
                label=f"{path.name} t={stamp / 1e9:.3f}",
                intrinsics=None,
                load=load,
            )
        )
        items[-1].start = {"K_intr": lambda: intr}
        if len(items) >= max_frames:
            break
    if not items:
        raise InputError(f"{path} has no {topic} messages")
    return items


class Session:
    """Items, the output folder and the model actions (fit, estimate, forward); thread-safe."""

    def __init__(
        self,
        items: list[Item],
        out_dir: Path,
        source: str,
        kind: str,
        model=None,
        hfov: float = 60.0,
    ) -> None:
        from ..core.handmodel import default_hand_model

        self.items = items
        self.out_dir = Path(out_dir)
        self.source = source
        self.kind = kind
        self.hfov = hfov
        self.model = model or default_hand_model()
        self._lock = threading.Lock()
        self._estimator = None
        self._mediapipe = None
        self._images: dict[int, np.ndarray] = {}

    # -------------------------------------------------------------- items
    def item(self, i: int) -> Item:
        if not 0 <= i < len(self.items):
            raise InputError(f"no item {i} (0..{len(self.items) - 1})")
        return self.items[i]

    def image(self, i: int) -> np.ndarray:
        it = self.item(i)
        if i not in self._images:
            img = it.load()
            if len(self._images) > 8:
                self._images.pop(next(iter(self._images)))
            self._images[i] = img
        return self._images[i]

    def intrinsics(self, i: int) -> CameraIntrinsics:
        it = self.item(i)
        if it.intrinsics is not None:
            return it.intrinsics
        img = self.image(i)
        h, w = img.shape[:2]
        K = it.start.get("K")
        if K is None and "K_intr" in it.start and it.start["K_intr"]() is not None:
            K = it.start["K_intr"]().K
        it.intrinsics = (
            CameraIntrinsics.from_K(K, w, h)
            if K is not None
            else CameraIntrinsics.estimate(w, h, it.start.get("hfov", self.hfov))
        )
        return it.intrinsics

    def path_for(self, i: int) -> Path:
        return self.out_dir / f"{self.item(i).key}.json"

    def state(self, i: int) -> dict:
        """Return the saved state of item ``i`` (resumable) or its start, plus the image facts."""
        it = self.item(i)
        p = self.path_for(i)
        saved = None
        if p.exists():
            try:
                saved = json.loads(p.read_text())
            except (OSError, json.JSONDecodeError) as err:
                raise InputError(
                    f"{p} is not readable JSON ({err}); move it away to start over"
                ) from err
        hands = {s: dict(default_hand(s), **(it.start.get(s) or {})) for s in SIDES}
        verdict = it.start.get("manual")
        if saved:
            for s in SIDES:
                if isinstance(saved.get("hands", {}).get(s), dict):
                    hands[s] = dict(
                        default_hand(s),
                        **{k: v for k, v in saved["hands"][s].items() if k in default_hand(s)},
                    )
            verdict = saved.get("verdict", verdict)
        out = {
            "index": i,
            "key": it.key,
            "label": it.label,
            "count": len(self.items),
            "saved": saved is not None,
            "hands": hands,
            "verdict": verdict,
            "auto_verdict": it.auto_verdict,
            "reasons": it.reasons,
            "image_error": None,
        }
        try:
            intr = self.intrinsics(i)
            out.update(width=intr.width, height=intr.height, K=intr.K.tolist())
            for s in SIDES:
                if hands[s]["present"]:
                    hands[s].update(self.forward(s, hands[s], intr))
        except InputError as err:
            out["image_error"] = str(err)
        return out

    # -------------------------------------------------------------- model actions
    def forward(self, side: str, params: dict, intr: CameraIntrinsics) -> dict:
        """Return the joints for ``params``: joints_3d (21, 3) m and joints_2d (21, 2) px."""
        import torch

        from ..core.handmodel.limits import clamp_pose_np

        p = _params(params)
        with self._lock, torch.no_grad():
            out = self.model(
                torch.tensor(p["shape"][None], dtype=torch.float32),
                torch.tensor(clamp_pose_np(p["pose"])[None], dtype=torch.float32),
                torch.tensor(p["global_orient"][None], dtype=torch.float32),
                torch.tensor(p["transl"][None], dtype=torch.float32),
                is_left=side == "left",
            )
        j = out.joints[0].double().numpy()
        z = j[:, 2]
        uv = np.where(z[:, None] > 1e-6, intr.project(np.where(z[:, None] > 1e-6, j, 1.0)), np.nan)
        return {"joints_3d": _rows(j), "joints_2d": _rows(uv)}

    def fit(self, i: int, side: str, params: dict, keypoints: list) -> dict:
        """Run the paper's supervised fit from the placed 2D joints and the current parameters."""
        from ..core.manofit import HandObservation, fit_supervised

        intr = self.intrinsics(i)
        uv, conf = _keypoints(keypoints)
        if conf.sum() < 1:
            raise InputError("place at least one 2D joint before fitting")
        p = _params(params)
        with self._lock:
            r = fit_supervised(
                HandObservation(HandSide.parse(side), uv, conf),
                intr,
                p["pose"],
                p["global_orient"],
                p["transl"],
                self.model,
                FIT_CONFIG,
                shape=p["shape"],
            )
        if not r.ok:
            raise InputError(f"fit failed: {r.message}")
        h = {
            "present": True,
            "shape": r.shape.tolist(),
            "pose": r.pose.tolist(),
            "global_orient": r.global_orient.tolist(),
            "transl": r.transl.tolist(),
        }
        h.update(self.forward(side, h, intr))
        h["residual_2d_px"] = r.residual_2d_px
        return h

    def estimate(self, i: int) -> dict:
        """Return the pipeline's own result as the start: MediaPipe, stage-3 network and ManoFit.

        MediaPipe gives stages 1-2, the third-person stage-3 network gives the canonical pose (the
        paper's annotation tool uses MANO3DHands_3rd) and the unsupervised ManoFit fits the hand.
        """
        from ..core.manofit import HandObservation, fit_unsupervised
        from ..evaluation.conversion import _crop_rays

        img, intr = self.image(i), self.intrinsics(i)
        with self._lock:
            if self._mediapipe is None:
                from ..core.canonical3d import Canonical3DConfig, Canonical3DEstimator
                from ..core.mediapipe_hands import MediaPipeHands

                self._mediapipe = MediaPipeHands()
                self._estimator = Canonical3DEstimator(Canonical3DConfig(view="third"))
            found = self._mediapipe.detect(img)
            hands = {}
            for h in found:
                side = h.side.name.lower()
                if side in hands:
                    continue
                uv56, ray = _crop_rays(h.keypoints, np.ones(NUM_KEYPOINTS), intr.K, 1.5)
                c3 = self._estimator.predict_from_keypoints(
                    uv56[None], None, np.array([side == "left"]), ray=ray[None]
                )[0]
                r = fit_unsupervised(
                    [HandObservation(h.side, h.keypoints, np.ones(NUM_KEYPOINTS), c3)],
                    intr,
                    self.model,
                    FIT_CONFIG,
                )[0]
                if not r.ok:
                    continue
                d = {
                    "present": True,
                    "shape": r.shape.tolist(),
                    "pose": r.pose.tolist(),
                    "global_orient": r.global_orient.tolist(),
                    "transl": r.transl.tolist(),
                    "keypoints_2d": _rows(h.keypoints),
                }
                hands[side] = d
        for side, d in hands.items():
            d.update(self.forward(side, d, intr))
        return {"hands": hands, "message": f"MediaPipe found {len(found)} hand(s)"}

    # -------------------------------------------------------------- saving
    def save(self, i: int, body: dict) -> dict:
        """Write ``<key>.json`` atomically (and the manual verdict for conversion sources)."""
        from ..evaluation.conversion import check_writable, write_json_atomic

        it = self.item(i)
        intr = self.intrinsics(i)
        hands_in = body.get("hands")
        if not isinstance(hands_in, dict):
            raise InputError("save needs 'hands' {left: ..., right: ...}")
        hands = {}
        for s in SIDES:
            h = dict(
                default_hand(s),
                **{k: v for k, v in (hands_in.get(s) or {}).items() if k in default_hand(s)},
            )
            _keypoints(h["keypoints_2d"])  # validates
            p = _params(h)
            h.update({k: v.tolist() for k, v in p.items()})
            if h["present"]:
                h.update(self.forward(s, h, intr))
            hands[s] = h
        verdict = body.get("verdict")
        if verdict not in (None, "accepted", "rejected"):
            raise InputError(f"verdict must be null, 'accepted' or 'rejected', got {verdict!r}")
        doc = {
            "key": it.key,
            "label": it.label,
            "image": it.image_path,
            "width": intr.width,
            "height": intr.height,
            "K": intr.K.tolist(),
            "model": self.model.name,
            "units": "metres, camera "
            "frame (x right, y down, z forward); 2D in pixels; joint order: "
            + ", ".join(KEYPOINT_NAMES),
            "hands": hands,
            "verdict": verdict,
            "auto_verdict": it.auto_verdict,
            "source": self.source,
            "saved_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        }
        check_writable(self.out_dir)
        path = self.path_for(i)
        write_json_atomic(path, doc)
        if self.kind == "conversion":
            self._save_verdict(it, verdict)
        return {"path": str(path)}

    def _save_verdict(self, it: Item, verdict: str | None) -> None:
        from ..evaluation.conversion import write_json_atomic

        p = self.out_dir / "verdicts.json"
        data = json.loads(p.read_text()) if p.exists() else {}
        key = it.start.get("source_key", it.key)
        data[key] = {"auto": it.auto_verdict, "reasons": it.reasons, "manual": verdict}
        write_json_atomic(p, data)
        it.start["manual"] = verdict

    def info(self) -> dict:
        return {
            "count": len(self.items),
            "source": self.source,
            "kind": self.kind,
            "out": str(self.out_dir),
            "joints": list(KEYPOINT_NAMES),
            "bones": [list(b) for b in BONES],
            "sliders": sliders(),
            "default_hand": default_hand("right"),
            "labels": [it.label for it in self.items],
        }


def _rows(a: np.ndarray) -> list:
    return [
        [None if not np.isfinite(v) else float(v) for v in row] for row in np.asarray(a, float)
    ]


def _params(h: dict) -> dict[str, np.ndarray]:
    out = {}
    for name, n in (("shape", 10), ("pose", 45), ("global_orient", 3), ("transl", 3)):
        try:
            v = np.asarray(h.get(name), float).reshape(n)
        except (TypeError, ValueError) as err:
            raise InputError(f"'{name}' must be {n} numbers") from err
        if not np.all(np.isfinite(v)):
            raise InputError(f"'{name}' must be finite")
        out[name] = v
    return out


def _keypoints(raw) -> tuple[np.ndarray, np.ndarray]:
    """21 x ([u, v] or null) -> (21, 2) px (0 where missing) and (21,) 0/1 confidence."""
    if not isinstance(raw, list) or len(raw) != NUM_KEYPOINTS:
        raise InputError("keypoints_2d must be a list of 21 entries ([u, v] or null)")
    uv = np.zeros((NUM_KEYPOINTS, 2))
    conf = np.zeros(NUM_KEYPOINTS)
    for k, p in enumerate(raw):
        if p is None:
            continue
        try:
            u, v = float(p[0]), float(p[1])
        except (TypeError, ValueError, IndexError) as err:
            raise InputError(f"keypoints_2d[{k}] must be [u, v] or null") from err
        if np.isfinite(u) and np.isfinite(v):
            uv[k], conf[k] = (u, v), 1.0
    return uv, conf


def _conversion_model(folder: Path):
    """Return the open model with the conversion's joint offsets (``dataset_prior.json``), or None.

    A conversion with the dataset's joint offsets fitted its pass-2 hands with the moved
    skeleton, so the page draws (and refits) them with it too.
    """
    path = folder / "dataset_prior.json"
    if not path.exists():
        return None
    try:
        offsets = json.loads(path.read_text()).get("offsets_m")
    except (OSError, ValueError, AttributeError) as err:
        raise InputError(f"{path}: not a readable dataset prior ({err})") from err
    if offsets is None:
        return None
    from ..core.handmodel import default_hand_model

    return default_hand_model().with_joint_offsets(offsets)


def open_session(
    source: str | Path,
    out_dir: str | Path | None = None,
    hfov: float = 60.0,
    every: int = 10,
    max_frames: int = 500,
    mano_path: str | None = None,
) -> Session:
    """Open a folder of images, a bag, or a conversion output folder for annotation.

    See the module docstring for the three kinds of source.
    """
    src = Path(source)
    if not src.exists():
        raise InputError(f"{src}: no such file or folder")
    if every < 1 or max_frames < 1:
        raise InputError("--every and --max-frames must be >= 1")
    if src.is_dir() and (src / "instances.jsonl").exists():
        items, kind = _conversion_items(src), "conversion"
        default_out = src / "manual"
    elif src.suffix == ".mcap" or (src.is_dir() and (src / "metadata.yaml").exists()):
        items, kind = _bag_items(src, every, max_frames), "bag"
        default_out = src.parent / f"{src.stem}_annotations"
    elif src.is_dir():
        items, kind = _folder_items(src, hfov), "images"
        default_out = src / "annotations"
    else:
        raise InputError(
            f"{src}: expected a folder of images, a bag, or an 'ego2hands convert' output folder"
        )
    model = None
    if mano_path:
        from ..core.handmodel import load_mano_model

        model = load_mano_model(mano_path)
    elif kind == "conversion":
        model = _conversion_model(src)
    return Session(items, Path(out_dir) if out_dir else default_out, str(src), kind, model, hfov)

# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The paper's 2D->3D dataset conversion, its review sheets, resumable output and evaluation.

2D keypoints -> 3D canonical estimate -> four-stage ManoFit -> automatic acceptance, with a review
sheet for the manual pass, resumable output and evaluation against ground-truth 3D.

Paper (section "2D Hand Pose Dataset Conversion"): a 3D canonical network trained on MANO3DHands
(which view's it does not say for the conversion; it names the third-person one for its annotation
tool, and that is ``canonical='network'`` here) estimates each instance's canonical pose from its
full 2D keypoints, and the unsupervised ManoFit (orientation, articulation, translation, joints)
fits MANO to both; all generated instances were then validated by hand (84.6-88.1 % accepted,
79.1 % for OneHand10k) and, on FreiHAND, the fit scored an EPE of 1.17 cm with the key bone scaled
and the root aligned to the truth.

Here the default 3D canonical input is MediaPipe's world landmarks of the instance's image (stage
3's default source; measured more accurate than the network, which sees only the 2D keypoints),
its bones turned to the 2D keypoints' in-image directions (``align_2d``). The manual validation is
prepared by an automatic one with stated thresholds
(:class:`ConversionConfig`): an instance is accepted when its fit explains the 2D keypoints (RMS
reprojection residual over the labelled joints, relative to the key bone's pixel length) and agrees
with the 3D canonical estimate (RMS, key-bone units). A review sheet (PNG grids of accepted and
rejected instances) and ``verdicts.json`` go to the output folder; ``ego2hands annotate OUT`` opens
the instances with their fits for the manual pass and records a verdict per instance.

Output folder (all files written atomically; ``instances.jsonl`` grows by whole lines, so a stopped
run keeps every finished instance and a rerun converts only the rest)::

    OUT/instances.jsonl   one record per instance (fit, residuals, verdict, reasons)
    OUT/conversion.json   summary + the configuration
    OUT/verdicts.json     {key: {"auto": "accepted"|"rejected", "reasons": [...], "manual": null}}
    OUT/review/accepted_NNN.png, rejected_NNN.png
    OUT/dataset_prior.json, OUT/pass1/   with ConversionConfig.dataset_prior: the mean shape of
                          pass 1's accepted fits (pass 2's shape prior) and pass 1's own folder

This module is above the stages (it composes stage 3 and stage 4), so it lives in ``evaluation``.
"""

from __future__ import annotations

import functools
import json
import os
from collections import OrderedDict
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable

import numpy as np

from ..core.errors import InputError
from ..core.joints import NUM_KEYPOINTS

if TYPE_CHECKING:
    from ..core.handmodel import HandModel
    from ..core.manofit import HandFitResult
    from ..core.mediapipe_hands import MPHand
    from ..core.types import CameraIntrinsics
    from ..distributed import EngineConfig

MAX_OFFSET_ROUNDS = 10
RECORDS = "instances.jsonl"
SUMMARY = "conversion.json"
PASS1 = "pass1"  # OUT/pass1/: a dataset-prior conversion's first pass (a conversion folder itself)
PRIOR = "dataset_prior.json"
ROUNDS = "offset_rounds"  # OUT/offset_rounds/roundN/: the joint-offset calibration's refits
VERDICTS = "verdicts.json"
REVIEW = "review"
CANONICAL_SOURCES = ("network", "mediapipe", "fused", "given", "none")
#: images whose MediaPipe detections a conversion worker keeps (ConvertWorker.detections)
DETECTION_CACHE = 8


@dataclass(frozen=True)
class ConversionConfig:
    """Defaults of the conversion (one place).

    canonical: 'mediapipe' (default, as stage 3's default source: MediaPipe's world landmarks of
        the hand found in the instance's image that best matches its 2D keypoints, rotated to
        camera axes with the crop's viewing ray; the network where none matches), 'network'
        (stage 3 on the instance's 2D keypoints, ``view`` weights; the paper's input), 'fused'
        (stage 3's blend of the two, :func:`~ego2hands_ros.core.canonical3d.world.fuse`; the
        network where MediaPipe finds no hand), 'given'
        (the input file's own canonical poses; instances without one are fitted 2D-only),
        'none' (2D only).
    align_2d: before fitting, give each bone of the canonical pose the in-image direction of
        the 2D keypoints, keeping its length and elevation
        (:func:`~ego2hands_ros.core.geometry.lifting.align_bones_to_keypoints`): the 2D is the
        trusted input of a conversion, so the 3D estimate contributes only the depth.
    mediapipe_depth: with 'mediapipe' (and 'fused', before the blend with the network), the
        weight of MediaPipe's *image* landmarks' relative depth in the canonical pose's joint
        depths; the world landmarks get 1 - this. The two are separate outputs of MediaPipe's
        landmark model whose depth errors are only weakly correlated, so their mean is the
        better estimate (:meth:`ConvertWorker.mediapipe_pose`); 0 = the world landmarks alone.
    view: 3D canonical weights; the paper converts with the third-person network.
    weights: a checkpoint instead of the committed weights of ``view``.
    solver: ManoFit solver ('fast' LM or the paper's 'adam').
    crop_scale: crop side / keypoint box for the network input (stage 2's crop).
    min_joints: fewer labelled joints -> rejected without fitting (ManoFitConfig.min_joints).
    max_residual_2d: accept only if RMS 2D residual / key bone length (both px) is at most this.
    max_residual_2d_px: and, if set, the RMS 2D residual in image pixels at most this.
    max_residual_3d: accept only if the RMS disagreement with the 3D canonical input (key-bone
        units) is at most this (ignored for instances without a canonical input).
    chunk_size: instances per task.
    shape: fit each hand's shape (bone proportions) with its pose (ManoFit's shape stage, this
        project's deviation from the paper, which keeps the default shape); False = shape 0.
    dataset_prior: with ``shape``, convert twice: pass 1 as above, then the mean of the shapes
        fitted to pass 1's accepted instances (their proportions; the uniform scale stays the
        default's) becomes the shape prior's mean and each instance is refitted (pass 2, the fit
        only: pass 1's canonical poses are reused). It adapts the shape prior to the dataset's
        annotation convention (where its annotators put the wrist and the joints).
    dataset_prior_sigma_rel: the prior's strength in pass 2 (ManoFitConfig.shape_sigma_rel, 0.02
        by default): the mean of a dataset is better known than the default shape.
    dataset_prior_pass1_sigma_rel: the shape prior's strength in pass 1, whose shapes serve only
        to estimate the dataset's mean: a weaker prior shrinks each of them less towards the
        default shape, so their mean is less biased towards it (pass 2 then fits each hand).
    shape_sigma_rel: the shape prior's strength of a conversion without the dataset prior
        (None: ManoFitConfig's, 0.02).
    dataset_offset_rounds: with the dataset prior and the open hand model, the rounds of the
        dataset's joint-offset calibration (:mod:`~ego2hands_ros.core.manofit.offsets`): where
        the dataset's annotators put the wrist and each finger's base joint relative to the
        model's skeleton, estimated from all accepted hands' 2D residuals (pass 1's first), the
        model's rest skeleton moved by them and every hand refitted; each round refines the
        estimate from the last refit's residuals. 0 = off (pass 2 as before); with ``--mano``
        it is skipped (MANO's joints come from its mesh).
    """

    canonical: str = "mediapipe"
    align_2d: bool = True
    mediapipe_depth: float = 0.5
    view: str = "third"
    weights: str | None = None
    solver: str = "fast"
    crop_scale: float = 1.5
    min_joints: int = 6
    max_residual_2d: float = 0.15
    max_residual_2d_px: float | None = None
    max_residual_3d: float = 0.25
    chunk_size: int = 16
    shape: bool = True
    dataset_prior: bool = True
    dataset_prior_sigma_rel: float = 0.04
    dataset_prior_pass1_sigma_rel: float = 0.005
    shape_sigma_rel: float | None = None
    dataset_offset_rounds: int = 3

    def __post_init__(self) -> None:
        if self.canonical not in CANONICAL_SOURCES:
            raise InputError(
                f"canonical must be one of {CANONICAL_SOURCES}, got {self.canonical!r}"
            )
        if self.solver not in ("fast", "adam"):
            raise InputError(f"solver must be 'fast' or 'adam', got {self.solver!r}")
        if not 1 <= self.min_joints <= NUM_KEYPOINTS:
            raise InputError(f"min_joints must be in 1..21, got {self.min_joints}")
        for name in (
            "max_residual_2d",
            "max_residual_3d",
            "crop_scale",
            "dataset_prior_sigma_rel",
            "dataset_prior_pass1_sigma_rel",
        ):
            if not getattr(self, name) > 0:
                raise InputError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.shape_sigma_rel is not None and not self.shape_sigma_rel > 0:
            raise InputError(f"shape_sigma_rel must be > 0, got {self.shape_sigma_rel}")
        if not 0.0 <= self.mediapipe_depth <= 1.0:
            raise InputError(f"mediapipe_depth must be in [0, 1], got {self.mediapipe_depth}")
        if self.chunk_size < 1:
            raise InputError(f"chunk_size must be >= 1, got {self.chunk_size}")
        if not (
            isinstance(self.dataset_offset_rounds, int)
            and 0 <= self.dataset_offset_rounds <= MAX_OFFSET_ROUNDS
        ):
            raise InputError(
                f"dataset_offset_rounds must be an integer in 0..{MAX_OFFSET_ROUNDS}, got "
                f"{self.dataset_offset_rounds!r}"
            )


@dataclass
class Instance:
    """One hand to convert.

    keypoints (21, 2) px with NaN for unlabelled joints; confidence (21,) 0/1; K (3, 3); canonical
    (21, 3) key-bone units or None; joints_gt (21, 3) metres (evaluation only).
    """

    key: str
    side: str
    keypoints: np.ndarray
    confidence: np.ndarray
    K: np.ndarray
    width: int
    height: int
    image: str | None = None
    annotation_id: object = None
    image_id: object = None
    canonical: np.ndarray | None = None
    joints_gt: np.ndarray | None = None

    @property
    def labelled(self) -> int:
        return int(np.sum(self.confidence > 0))


@dataclass
class LoadResult:
    """Instances that can be fitted, and records of those rejected while reading (with reasons)."""

    instances: list[Instance] = field(default_factory=list)
    rejected: list[dict] = field(default_factory=list)
    source: str = ""


# ----------------------------------------------------------------------------------------- reading
def _read_json(path: Path) -> object:
    try:
        with open(path) as fh:
            return json.load(fh)
    except FileNotFoundError as err:
        raise InputError(f"{path}: no such file") from err
    except json.JSONDecodeError as err:
        raise InputError(f"{path} is not valid JSON: {err}") from err


def _matrix(raw, where: str) -> np.ndarray:
    try:
        k = np.asarray(raw, float).reshape(3, 3)
    except (TypeError, ValueError) as err:
        raise InputError(f"{where}: K must be 3x3 or 9 numbers") from err
    if not np.all(np.isfinite(k)) or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise InputError(
            f"{where}: K must be finite with positive focal lengths, got {k.tolist()}"
        )
    return k


def _rejected(key: str, reason: str, **extra) -> dict:
    return {
        "key": key,
        "accepted": False,
        "verdict": "rejected",
        "reasons": [reason],
        "fit": None,
        **extra,
    }


def _intrinsics(
    image: dict, ann: dict, width: int, height: int, focal: float | None, hfov: float
) -> np.ndarray:
    for src in (ann, image):
        for name in ("K", "cam_K", "camera_K"):
            if src.get(name) is not None:
                return _matrix(src[name], f"image {image.get('id')}: {name}")
    f = focal if focal else 0.5 * width / np.tan(np.radians(hfov) / 2.0)
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])


def _hand_entries(ann: dict, default_side: str) -> list[tuple[str, str, object]]:
    """(key suffix, side, raw keypoints) of one annotation: COCO-WholeBody or plain 21-point."""
    if "lefthand_kpts" in ann or "righthand_kpts" in ann:
        out = []
        for side in ("left", "right"):
            if ann.get(f"{side}hand_kpts") is not None and ann.get(f"{side}hand_valid", True):
                out.append((side, side, ann[f"{side}hand_kpts"]))
        return out
    side = ann.get("hand_type", ann.get("side", default_side))
    return [("", str(side).lower(), ann.get("keypoints"))]


def _canonical_pose(raw: object) -> np.ndarray | None:
    """Return a given canonical pose as (21, 3) floats; None unless 21 x 3 finite with a key bone.

    The 63 numbers may come nested or flat; the check is stage 3's own
    (:func:`~ego2hands_ros.core.canonical3d.world.world_is_usable`).
    """
    from ..core.canonical3d.world import world_is_usable

    try:
        c = np.asarray(raw, float)
    except (TypeError, ValueError):
        return None
    if c.size != NUM_KEYPOINTS * 3:
        return None
    c = c.reshape(NUM_KEYPOINTS, 3)
    return c if world_is_usable(c) else None


def load_coco(
    path: str | Path,
    images_dir: str | Path | None = None,
    focal: float | None = None,
    hfov: float = 60.0,
    default_side: str = "right",
    canonical_file: str | Path | None = None,
    min_joints: int = 6,
) -> LoadResult:
    """Read a COCO-style 2D hand file.

    Top level: ``images`` (``id``, ``file_name``, ``width``, ``height``, optional ``K``) and
    ``annotations`` (``id``, ``image_id``, and ``keypoints`` of 21 x 3 with
    ``hand_type``/``side``, or
    COCO-WholeBody ``lefthand_kpts``/``righthand_kpts`` with ``*_valid``). A missing top-level
    field raises :class:`InputError`; a bad annotation becomes a rejected record with the reason
    (nothing is silently dropped). ``images_dir`` defaults to the JSON file's folder.
    """
    path = Path(path)
    data = _read_json(path)
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a COCO object with 'images' and 'annotations'")
    for name in ("images", "annotations"):
        if not isinstance(data.get(name), list):
            raise InputError(f"{path}: missing field '{name}' (a list) of a COCO keypoint file")
    root = Path(images_dir) if images_dir else path.parent
    images = {}
    for n, im in enumerate(data["images"]):
        if not isinstance(im, dict) or "id" not in im:
            raise InputError(f"{path}: images[{n}] has no 'id'")
        images[im["id"]] = im
    canon = {}
    if canonical_file:
        raw = _read_json(Path(canonical_file))
        if not isinstance(raw, dict):
            raise InputError(
                f"{canonical_file}: expected {{annotation key: 21 x 3 canonical pose}}"
            )
        canon = {str(k): v for k, v in raw.items()}
    out = LoadResult(source=str(path))
    for n, ann in enumerate(data["annotations"]):
        aid = ann.get("id", n) if isinstance(ann, dict) else n
        if not isinstance(ann, dict):
            out.rejected.append(_rejected(str(aid), f"annotations[{n}] is not an object"))
            continue
        im = images.get(ann.get("image_id"))
        for suffix, side, raw in _hand_entries(ann, default_side):
            key = f"{aid}:{suffix}" if suffix else str(aid)
            meta = {"annotation_id": aid, "image_id": ann.get("image_id"), "side": side}
            if "image_id" not in ann:
                out.rejected.append(_rejected(key, "missing field 'image_id'", **meta))
                continue
            if im is None:
                out.rejected.append(
                    _rejected(key, f"image_id {ann['image_id']!r} is not in 'images'", **meta)
                )
                continue
            if side not in ("left", "right"):
                out.rejected.append(_rejected(key, f"unknown hand side {side!r}", **meta))
                continue
            if raw is None:
                out.rejected.append(_rejected(key, "missing field 'keypoints'", **meta))
                continue
            try:
                k = np.asarray(raw, float).reshape(-1, 3)
            except (TypeError, ValueError):
                out.rejected.append(_rejected(key, "keypoints are not numbers", **meta))
                continue
            if k.shape[0] != NUM_KEYPOINTS:
                out.rejected.append(
                    _rejected(key, f"keypoints must be 21 x 3 values, got {np.size(raw)}", **meta)
                )
                continue
            try:
                w, h = int(im["width"]), int(im["height"])
            except (KeyError, TypeError, ValueError):
                out.rejected.append(
                    _rejected(key, f"image {im['id']!r}: missing field 'width'/'height'", **meta)
                )
                continue
            conf = ((k[:, 2] > 0) & np.all(np.isfinite(k), axis=1)).astype(float)
            if conf.sum() < min_joints:
                out.rejected.append(
                    _rejected(
                        key,
                        f"only {int(conf.sum())} labelled joints, the fit needs "
                        f">= {min_joints}",
                        **meta,
                    )
                )
                continue
            try:
                K = _intrinsics(im, ann, w, h, focal, hfov)
            except InputError as err:
                out.rejected.append(_rejected(key, str(err), **meta))
                continue
            c3 = canon.get(key, canon.get(str(aid)))
            if c3 is not None:
                c3 = _canonical_pose(c3)
                if c3 is None:
                    out.rejected.append(
                        _rejected(
                            key,
                            "canonical pose (--canonical-file) is not 21 x 3 finite numbers "
                            "with a key bone",
                            **meta,
                        )
                    )
                    continue
            uv = np.where(conf[:, None] > 0, k[:, :2], np.nan)
            fname = im.get("file_name")
            out.instances.append(
                Instance(
                    key=key,
                    side=side,
                    keypoints=uv,
                    confidence=conf,
                    K=K,
                    width=w,
                    height=h,
                    image=str(root / fname) if fname else None,
                    annotation_id=aid,
                    image_id=ann["image_id"],
                    canonical=c3,
                )
            )
    return out


def load_ground_truth_3d(data_dir: str | Path) -> LoadResult:
    """Load a folder with ``annotations.json`` of ``hands[]`` and 3D ground truth.

    The hands have ``file_name``, ``width``, ``height``, ``side``, ``K``, ``joints_3d_m``, e.g.
    ../shared/realdata3d/ge2019_dev: the 2D keypoints are the projected ground truth ``K @
    joints_3d_m``, all 21 labelled. The data is read in place.
    """
    d = Path(data_dir)
    data = _read_json(d / "annotations.json")
    hands = data.get("hands") if isinstance(data, dict) else None
    if not isinstance(hands, list):
        raise InputError(f"{d / 'annotations.json'}: missing field 'hands' (a list)")
    out = LoadResult(source=str(d))
    for n, h in enumerate(hands):
        key = Path(str(h.get("file_name", n))).stem if isinstance(h, dict) else str(n)
        try:
            g = np.asarray(h["joints_3d_m"], float).reshape(NUM_KEYPOINTS, 3)
            K = _matrix(h["K"], f"hands[{n}]")
            w, h_px = int(h["width"]), int(h["height"])
            side = str(h.get("side", "right")).lower()
        except (KeyError, TypeError, ValueError) as err:
            out.rejected.append(_rejected(key, f"hands[{n}]: missing or bad field ({err})"))
            continue
        if np.any(g[:, 2] <= 0) or not np.all(np.isfinite(g)):
            out.rejected.append(
                _rejected(key, f"hands[{n}]: joints_3d_m must be finite with z > 0")
            )
            continue
        p = g @ K.T
        uv = p[:, :2] / p[:, 2:]
        out.instances.append(
            Instance(
                key=key,
                side=side,
                keypoints=uv,
                confidence=np.ones(NUM_KEYPOINTS),
                K=K,
                width=w,
                height=h_px,
                image=str(d / h["file_name"]),
                annotation_id=n,
                image_id=n,
                joints_gt=g,
            )
        )
    return out


# ----------------------------------------------------------------------------------------- fitting
def _crop_rays(uv: np.ndarray, conf: np.ndarray, K: np.ndarray, scale: float):
    """Keypoints (heatmap px) in the stage-2 crop of the labelled joints, and its centre ray."""
    from ..core.synth.heatmaps import crop_image_keypoints

    filled = np.where(conf[:, None] > 0, uv, np.nanmean(uv[conf > 0], axis=0))
    uv56, centre = crop_image_keypoints(filled[None], scale)
    ray = np.array([(centre[0, 0] - K[0, 2]) / K[0, 0], (centre[0, 1] - K[1, 2]) / K[1, 1], 1.0])
    return uv56[0], ray


def accept(
    fit: HandFitResult, inst: Instance, has_canonical: bool, config: ConversionConfig
) -> list[str]:
    """Reasons to reject a fit (an empty list = accepted), from the thresholds of ``config``."""
    if not fit.ok:
        return [f"fit failed: {fit.message or 'no result'}"]
    reasons = []
    kb_px = (
        float(np.linalg.norm(inst.keypoints[9] - inst.keypoints[0]))
        if inst.confidence[[0, 9]].all()
        else float(np.nanmax(np.ptp(inst.keypoints[inst.confidence > 0], axis=0))) / 2.0
    )
    rel = fit.residual_2d_px / max(kb_px, 1e-6)
    if not rel <= config.max_residual_2d:
        reasons.append(
            f"2D residual {fit.residual_2d_px:.1f} px = {rel:.2f} key bones > "
            f"{config.max_residual_2d}"
        )
    if (
        config.max_residual_2d_px is not None
        and not fit.residual_2d_px <= config.max_residual_2d_px
    ):
        reasons.append(f"2D residual {fit.residual_2d_px:.1f} px > {config.max_residual_2d_px} px")
    if has_canonical and not fit.residual_3d <= config.max_residual_3d:
        reasons.append(
            f"3D disagreement {fit.residual_3d:.3f} key bones > {config.max_residual_3d}"
        )
    return reasons


def _aligned(canonical: np.ndarray | None, inst: Instance, notes: list[str]) -> np.ndarray | None:
    """``canonical`` with the 2D keypoints' in-image bone directions (ConversionConfig.align_2d).

    A pose that cannot be aligned (non-finite, zero key bone) is kept as it is, with a note.
    """
    from ..core.geometry.lifting import align_bones_to_keypoints

    if canonical is None:
        return None
    try:
        return align_bones_to_keypoints(
            np.asarray(canonical, float), inst.keypoints, inst.K, inst.confidence > 0
        )
    except InputError as err:
        notes.append(f"3D canonical not aligned to the 2D: {err}")
        return canonical


class ConvertWorker:
    """Fits chunks of instances; holds the 3D canonical network and the hand model (per worker)."""

    def __init__(self, config: ConversionConfig, mano_path: str | None = None) -> None:
        from ..core.handmodel import default_hand_model, load_mano_model

        self.config = config
        self.estimator = self.mediapipe = None
        self._detected: OrderedDict[str | None, list | None] = OrderedDict()
        if config.canonical in ("network", "mediapipe", "fused"):
            from ..core.canonical3d import Canonical3DConfig, Canonical3DEstimator

            self.estimator = Canonical3DEstimator(
                Canonical3DConfig(view=config.view, weights=config.weights)
            )
        if config.canonical in ("mediapipe", "fused"):
            from ..core.mediapipe_hands import MediaPipeHands, MediaPipeHandsConfig

            self.mediapipe = MediaPipeHands(
                MediaPipeHandsConfig(
                    num_hands=2, min_detection_confidence=0.3, min_presence_confidence=0.3
                )
            )
        self.model = load_mano_model(mano_path) if mano_path else default_hand_model()

    def network_poses(self, chunk: list[Instance]) -> list[np.ndarray]:
        """Stage 3 on each instance's labelled 2D keypoints, in one batch."""
        uv, rays = zip(
            *(_crop_rays(i.keypoints, i.confidence, i.K, self.config.crop_scale) for i in chunk)
        )
        conf = np.stack([i.confidence for i in chunk])
        left = np.array([i.side == "left" for i in chunk])
        return list(
            self.estimator.predict_from_keypoints(np.stack(uv), conf, left, ray=np.stack(rays))
        )

    def detections(self, image: str | None) -> list | None:
        """Return MediaPipe's hands in ``image`` (None where it does not decode), cached per image.

        The last ``DETECTION_CACHE`` images are kept, so the hands of one image (a COCO-WholeBody
        annotation's left and right hand, several people) cost one detection.
        """
        if image in self._detected:
            self._detected.move_to_end(image)
            return self._detected[image]
        img = read_image(image) if image else None
        hands = None if img is None else self.mediapipe.detect(img)
        self._detected[image] = hands
        while len(self._detected) > DETECTION_CACHE:
            self._detected.popitem(last=False)
        return hands

    def mediapipe_pose(self, inst: Instance, notes: list[str]) -> np.ndarray | None:
        """Canonical pose from MediaPipe's landmarks of the image's best-matching hand.

        The world landmarks, rotated from the crop's viewing frame to camera axes (as stage 3
        does: ``world_ray``); with ``config.mediapipe_depth`` > 0 each joint's depth (middle
        MCP at 0, key bone 1; both poses first aligned to the 2D keypoints with ``align_2d``) is
        the weighted mean of theirs and of the image landmarks' (their keypoints at their
        relative depths, :func:`~ego2hands_ros.core.geometry.lifting.lift_relative_depth`).
        """
        from ..core.canonical3d.world import canonical_from_world, world_is_usable

        hands = self.detections(inst.image)
        if hands is None:
            notes.append(f"image {inst.image!r} does not decode: 3D canonical from the network")
            return None
        lab = inst.confidence > 0
        kb = float(np.linalg.norm(np.ptp(inst.keypoints[lab], axis=0))) / 2.0
        best, err = None, np.inf
        for h in hands:
            e = float(np.mean(np.linalg.norm(h.keypoints[lab] - inst.keypoints[lab], axis=1)))
            if e < err:
                best, err = h, e
        if best is None or err > 0.5 * kb:
            notes.append("MediaPipe found no matching hand: 3D canonical from the network")
            return None
        if not world_is_usable(best.world):
            notes.append("MediaPipe's world landmarks are unusable: 3D canonical from the network")
            return None
        ray = _crop_rays(inst.keypoints, inst.confidence, inst.K, self.config.crop_scale)[1]
        world = canonical_from_world(best.world, ray[None])[0].astype(np.float64)
        w = self.config.mediapipe_depth
        return world if w == 0 else self._with_image_depth(world, best, inst, w, notes)

    def _with_image_depth(
        self, world: np.ndarray, hand: MPHand, inst: Instance, weight: float, notes: list[str]
    ) -> np.ndarray:
        """``world`` with its joint depths blended with the image landmarks' (``weight``)."""
        from ..core.geometry.lifting import lift_relative_depth

        try:
            image = lift_relative_depth(hand.keypoints, hand.depth, inst.K)
        except InputError as err:
            notes.append(f"MediaPipe's image-landmark depth not used: {err}")
            return world
        if self.config.align_2d:
            world, image = (_aligned(c, inst, notes) for c in (world, image))
        out = world.copy()  # both: middle MCP at 0, key bone 1
        out[:, 2] = (1.0 - weight) * world[:, 2] + weight * image[:, 2]
        return out

    def canonical_poses(
        self, chunk: list[Instance]
    ) -> tuple[list[np.ndarray | None], list[list[str]]]:
        """Choose each instance's 3D canonical input per ``config.canonical``, with notes."""
        notes: list[list[str]] = [[] for _ in chunk]
        src = self.config.canonical
        if src in ("given", "none"):
            poses = [i.canonical if src == "given" else None for i in chunk]
        else:
            poses = self.network_poses(chunk)
            if src in ("mediapipe", "fused"):
                from ..core.canonical3d.world import fuse

                mp = [self.mediapipe_pose(i, n) for i, n in zip(chunk, notes)]
                if src == "fused":
                    mp = [m if m is None else fuse(p[None], m[None])[0] for m, p in zip(mp, poses)]
                poses = [np.asarray(p if m is None else m, float) for m, p in zip(mp, poses)]
        if self.config.align_2d:
            poses = [_aligned(c, i, n) for c, i, n in zip(poses, chunk, notes)]
        return poses, notes

    def __call__(self, chunk: list[Instance]) -> list[dict]:
        import time

        t0, c0 = time.perf_counter(), time.process_time()
        canon, notes = self.canonical_poses(chunk)
        out = fit_records(self.model, self.config, list(zip(chunk, canon, notes)))
        return _timed(out, t0, c0)


class RefitWorker:
    """The second pass of a dataset-prior conversion: refits instances, the hand model only.

    A payload item is ``(instance, canonical pose as fitted in pass 1 or None, pass 1's notes,
    pass 1's CPU-ms)``; the canonical pose is reused (already aligned), so pass 2 costs only the
    fit. ``prior`` (10,) is the dataset's mean shape, :func:`dataset_prior_mean`; ``offsets``
    (6, 3) metres, the dataset's joint offsets (None: the model's own skeleton).
    """

    def __init__(
        self,
        config: ConversionConfig,
        prior: np.ndarray,
        mano_path: str | None = None,
        offsets: "np.ndarray | None" = None,
    ) -> None:
        from ..core.handmodel import default_hand_model, load_mano_model
        from ..core.manofit.shape import ShapeBasis

        self.config = config
        self.model = load_mano_model(mano_path) if mano_path else default_hand_model()
        if offsets is not None:
            self.model = self.model.with_joint_offsets(offsets)
        basis = ShapeBasis(self.model)
        fixed = basis.proportion_space()[1]
        # only the proportions: the uniform scale stays the default shape's, as in pass 1
        self.prior = basis.with_scale_of(np.asarray(prior, float), np.zeros(len(prior)), fixed)

    def __call__(self, chunk: list[tuple]) -> list[dict]:
        import time

        t0, c0 = time.perf_counter(), time.process_time()
        items = [(i, None if c is None else np.asarray(c, float), n) for i, c, n, _ in chunk]
        out = _timed(fit_records(self.model, self.config, items, self.prior), t0, c0)
        for r, (_, _, _, cpu1) in zip(out, chunk):
            r["refit_cpu_ms"] = r["cpu_ms"]
            r["cpu_ms"] = round(r["cpu_ms"] + float(cpu1 or 0.0), 3)
        return out


def fit_records(
    model: HandModel,
    config: ConversionConfig,
    items: list[tuple[Instance, "np.ndarray | None", list[str]]],
    shape_prior: "np.ndarray | None" = None,
) -> list[dict]:
    """Fit each ``(instance, canonical pose, notes)`` and build its record (with its verdict).

    ``shape_prior`` (10,): the shape stage's prior mean (a dataset-prior conversion's pass 2, at
    the strength ``config.dataset_prior_sigma_rel``); None = the default shape's prior (at
    ``config.shape_sigma_rel``, if set).
    """
    import time

    from ..core.manofit import HandObservation, ManoFitConfig, fit_unsupervised
    from ..core.types import CameraIntrinsics, HandSide

    # the instances' keypoints follow their dataset's convention, not MediaPipe's: the model as
    # given (with the dataset's own joint offsets in pass 2, RefitWorker)
    cfg = ManoFitConfig(
        solver=config.solver,
        min_joints=config.min_joints,
        shape_fit=config.shape,
        joint_offsets="none",
    )
    if shape_prior is not None:
        cfg = replace(cfg, shape_sigma_rel=config.dataset_prior_sigma_rel)
    elif config.shape_sigma_rel is not None:
        cfg = replace(cfg, shape_sigma_rel=config.shape_sigma_rel)
    out = []
    for inst, c3, note in items:
        t1 = time.perf_counter()
        intr = CameraIntrinsics.from_K(inst.K, inst.width, inst.height)
        obs = HandObservation(
            HandSide.parse(inst.side),
            np.nan_to_num(inst.keypoints),
            inst.confidence,
            None if c3 is None else np.asarray(c3, float),
        )
        fit = fit_unsupervised([obs], intr, model, cfg, shape_prior=shape_prior)[0]
        reasons = accept(fit, inst, c3 is not None, config)
        out.append(record(inst, fit, c3, reasons, intr, (time.perf_counter() - t1) * 1e3))
        if note:
            out[-1]["notes"] = list(note)
    return out


def _timed(out: list[dict], t0: float, c0: float) -> list[dict]:
    """Give each record its share of the chunk's wall and CPU time since ``t0`` / ``c0``."""
    import time

    if out:
        share = (time.perf_counter() - t0) * 1e3 / len(out)
        cpu = (time.process_time() - c0) * 1e3 / len(out)
        for r in out:
            r["time_ms"], r["cpu_ms"] = round(share, 3), round(cpu, 3)
    return out


def read_image(path: str) -> np.ndarray | None:
    """(H, W, 3) uint8 RGB, or None where the file is missing or does not decode."""
    import cv2

    raw = cv2.imread(str(path), cv2.IMREAD_COLOR)
    return None if raw is None else cv2.cvtColor(raw, cv2.COLOR_BGR2RGB)


def _list(a: np.ndarray | None):
    if a is None:
        return None
    return [
        [None if not np.isfinite(v) else round(float(v), 6) for v in row] for row in np.asarray(a)
    ]


def record(
    inst: Instance,
    fit: HandFitResult,
    canonical: np.ndarray | None,
    reasons: list[str],
    intr: CameraIntrinsics,
    fit_ms: float,
) -> dict:
    """Build the JSON record of one converted instance."""
    joints_2d = intr.project(fit.joints) if fit.ok else None
    r = {
        "key": inst.key,
        "annotation_id": inst.annotation_id,
        "image_id": inst.image_id,
        "side": inst.side,
        "image": inst.image,
        "width": inst.width,
        "height": inst.height,
        "K": inst.K.tolist(),
        "keypoints_2d": _list(inst.keypoints),
        "canonical_3d": _list(canonical),
        "fit": fit.to_dict() if fit.ok else None,
        "joints_2d": _list(joints_2d),
        "residual_2d_px": fit.residual_2d_px if fit.ok else None,
        "residual_3d": fit.residual_3d if fit.ok and np.isfinite(fit.residual_3d) else None,
        "accepted": not reasons,
        "verdict": "accepted" if not reasons else "rejected",
        "reasons": reasons,
        "fit_ms": round(fit_ms, 3),
    }
    return r


def make_worker(config: ConversionConfig, mano_path: str | None = None) -> ConvertWorker:
    """Picklable factory for :func:`ego2hands_ros.distributed.map_unordered`."""
    return ConvertWorker(config, mano_path)


def make_refit_worker(
    config: ConversionConfig,
    prior: np.ndarray,
    mano_path: str | None = None,
    offsets: "np.ndarray | None" = None,
) -> RefitWorker:
    """Picklable factory of the second pass's worker (:class:`RefitWorker`)."""
    return RefitWorker(config, prior, mano_path, offsets)


# ----------------------------------------------------------------------------------------- output
def write_json_atomic(path: Path, obj: object) -> None:
    """JSON through a temp file and a rename (never half-written): the one of ``ego2hands fit``."""
    from ..cli.fit import write_json_atomic as write

    write(path, obj)


def check_writable(folder: Path) -> None:
    """Create ``folder`` if needed and fail early, with the path, if it cannot be written."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"cannot create output folder {folder}: {err.strerror or err}") from err
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"output folder {folder} is not writable")


def read_records(out_dir: Path) -> dict[str, dict]:
    """Read the records in ``OUT/instances.jsonl`` (a killed run's torn last line is ignored)."""
    p = Path(out_dir) / RECORDS
    done: dict[str, dict] = {}
    if not p.exists():
        return done
    with open(p) as fh:
        for line in fh:
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(r, dict) and "key" in r:
                done[str(r["key"])] = r
    return done


class RecordLog:
    """Appends records to ``instances.jsonl`` as whole lines, fsynced per batch."""

    def __init__(self, out_dir: Path) -> None:
        self.path = Path(out_dir) / RECORDS
        # a killed run may have left a torn last line: end it so the next record starts on its own
        # line
        if self.path.exists() and self.path.stat().st_size:
            with open(self.path, "rb") as fh:
                fh.seek(-1, os.SEEK_END)
                torn = fh.read(1) != b"\n"
            if torn:
                with open(self.path, "a") as fh:
                    fh.write("\n")
        self._fh = open(self.path, "a")

    def write(self, records: Iterable[dict]) -> None:
        self._fh.write("".join(json.dumps(r) + "\n" for r in records))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


_CATEGORIES = (
    ("2D residual", "2d_residual"),
    ("3D disagreement", "3d_disagreement"),
    ("fit failed", "fit_failed"),
    ("missing field", "missing_field"),
    ("only ", "too_few_joints"),
    ("keypoints", "bad_keypoints"),
    ("canonical pose", "bad_canonical"),
    ("is not in 'images'", "unknown_image"),
)


def reason_category(reason: str) -> str:
    """Shorten a rejection reason (for counts): '2d_residual', 'too_few_joints', ..."""
    for text, name in _CATEGORIES:
        if reason.startswith(text) or (
            text in ("missing field", "is not in 'images'") and text in reason
        ):
            return name
    return "other"


def summarise(records: list[dict]) -> dict:
    """Summarise a list of records: counts, acceptance rate and residual medians."""
    fitted = [r for r in records if r.get("fit")]
    acc = [r for r in records if r.get("accepted")]
    res2 = [r["residual_2d_px"] for r in fitted if r.get("residual_2d_px") is not None]
    res3 = [r["residual_3d"] for r in fitted if r.get("residual_3d") is not None]
    reasons: dict[str, int] = {}
    for r in records:
        for why in r.get("reasons") or []:
            head = reason_category(why)
            reasons[head] = reasons.get(head, 0) + 1
    return {
        "instances": len(records),
        "fitted": len(fitted),
        "accepted": len(acc),
        "accepted_fraction": len(acc) / len(records) if records else None,
        "median_residual_2d_px": float(np.median(res2)) if res2 else None,
        "median_residual_3d": float(np.median(res3)) if res3 else None,
        "rejection_reasons": reasons,
    }


def write_verdicts(out_dir: Path, records: list[dict]) -> None:
    """Write ``verdicts.json``: the automatic verdict per instance, keeping manual verdicts set."""
    p = Path(out_dir) / VERDICTS
    old = {}
    if p.exists():
        try:
            old = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError):
            old = {}
    v = {
        r["key"]: {
            "auto": r["verdict"],
            "reasons": r.get("reasons", []),
            "manual": (old.get(r["key"]) or {}).get("manual"),
        }
        for r in records
    }
    write_json_atomic(p, v)


def _tile(rec: dict, size: int, cache: dict) -> np.ndarray:
    import cv2

    from ..core.draw import draw_skeleton
    from ..core.types import HandSide

    tile = np.full((size, size, 3), 60, np.uint8)
    uv = np.array(rec.get("keypoints_2d") or [[None, None]] * 21, dtype=float)
    ok = np.all(np.isfinite(uv), axis=1)
    img = None
    path = rec.get("image")
    if path:
        if path not in cache:
            cache.clear()
            cache[path] = read_image(path)
        img = cache[path]
    if ok.any():
        lo, hi = np.nanmin(uv[ok], 0), np.nanmax(uv[ok], 0)
        c, side = 0.5 * (lo + hi), max(float(np.max(hi - lo)) * 1.4, 8.0)
    else:
        c, side = np.array([rec.get("width", size) / 2, rec.get("height", size) / 2]), float(size)
    s = size / side
    A = np.array([[s, 0, size / 2 - s * c[0]], [0, s, size / 2 - s * c[1]]])
    if img is not None:
        tile = cv2.warpAffine(img, A, (size, size), borderValue=(60, 60, 60))
    else:
        cv2.putText(
            tile,
            "image unreadable" if path else "no image",
            (4, size // 2),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.35,
            (255, 255, 255),
            1,
            cv2.LINE_AA,
        )
    to = lambda p: np.asarray(p, float) @ A[:, :2].T + A[:, 2]  # noqa: E731
    for k in np.flatnonzero(ok):
        cv2.circle(tile, tuple(int(v) for v in np.round(to(uv[k]))), 2, (255, 255, 0), -1)
    if rec.get("joints_2d"):
        draw_skeleton(
            tile, to(np.array(rec["joints_2d"], float)), HandSide.parse(rec["side"]), thickness=1
        )
    colour = (40, 200, 40) if rec.get("accepted") else (230, 40, 40)
    cv2.rectangle(tile, (0, 0), (size - 1, size - 1), colour, 2)
    label = f"{rec['key']} {rec.get('residual_2d_px') or float('nan'):.1f}px"
    cv2.putText(
        tile,
        label[:26],
        (3, size - 5),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.32,
        (255, 255, 255),
        1,
        cv2.LINE_AA,
    )
    return tile


def write_review_sheets(
    out_dir: Path, records: list[dict], tile: int = 128, cols: int = 8, rows: int = 6
) -> list[Path]:
    """Draw PNG grids of the accepted and the rejected instances; return the written files.

    Each tile is the fit skeleton over the image crop, labelled joints as dots, a green / red
    frame; ``cols x rows`` tiles per sheet.
    """
    import cv2

    folder = Path(out_dir) / REVIEW
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("*.png"):
        old.unlink()
    written = []
    cache: dict = {}
    for verdict in ("accepted", "rejected"):
        group = sorted(
            (r for r in records if r.get("verdict") == verdict), key=lambda r: str(r.get("image"))
        )
        per = cols * rows
        for s in range(0, len(group), per):
            part = group[s : s + per]
            sheet = np.full(
                (tile * ((len(part) + cols - 1) // cols), tile * cols, 3), 30, np.uint8
            )
            for n, rec in enumerate(part):
                y, x = divmod(n, cols)
                sheet[y * tile : (y + 1) * tile, x * tile : (x + 1) * tile] = _tile(
                    rec, tile, cache
                )
            p = folder / f"{verdict}_{s // per + 1:03d}.png"
            ok, buf = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
            if ok:
                tmp = p.with_suffix(".png.tmp")
                tmp.write_bytes(buf.tobytes())
                os.replace(tmp, p)
                written.append(p)
    return written


def chunks(items: list, size: int) -> list[list]:
    return [items[s : s + size] for s in range(0, len(items), size)]


def dataset_prior_mean(records: Iterable[dict]) -> tuple[np.ndarray | None, int]:
    """Return the mean fitted shape (10,) of the accepted records and their count.

    None when no accepted record carries a shape (e.g. ``shape=False``).
    """
    shapes = [
        r["fit"]["shape"]
        for r in records
        if r.get("accepted") and r.get("fit") and r["fit"].get("shape") is not None
    ]
    if not shapes:
        return None, 0
    return np.mean(np.asarray(shapes, float), axis=0), len(shapes)


def fingerprint(obj: object) -> str:
    """Return a short stable id (16 hex digits) of a JSON-able value."""
    import hashlib

    return hashlib.sha1(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


def config_id(config: ConversionConfig, mano_path: str | None = None) -> str:
    """Return the id of what ``config`` makes of an instance: every field but ``chunk_size``.

    With the hand model file (``mano_path``; None = the open model). Records carry it
    (``config_id``), so a resumed conversion converts again what another configuration (another
    version's defaults, too) made.
    """
    fields = asdict(config)
    fields.pop("chunk_size")
    return fingerprint([fields, str(mano_path) if mano_path else None])


def _pass_one(
    loaded: LoadResult,
    out: Path,
    config: ConversionConfig,
    engine: EngineConfig | None,
    mano_path: str | None,
    progress: bool,
) -> tuple[dict, dict, dict[str, dict]]:
    """Run (or resume) pass 1 in ``OUT/pass1`` and write the dataset prior ``OUT/PRIOR``.

    Returns the prior (``mean``, ``n``, ``id``: a fingerprint that pass-2 records carry), pass 1's
    summary and its records.
    """
    first = out / PASS1
    c1 = replace(
        config,
        dataset_prior=False,
        shape_sigma_rel=config.dataset_prior_pass1_sigma_rel,
        dataset_offset_rounds=0,  # pass 1 is the same whatever the later rounds are
    )
    s1 = convert(loaded, first, c1, engine, mano_path, progress, False)
    recs = read_records(first)
    keys = [i.key for i in loaded.instances]
    mean, n = dataset_prior_mean(recs[k] for k in keys if k in recs)
    mean = np.zeros(10) if mean is None else mean  # nothing accepted: the default shape
    vals = [round(float(v), 9) for v in mean]
    fid = fingerprint([vals, config.dataset_prior_sigma_rel])
    prior = {"mean": vals, "n": n, "sigma_rel": config.dataset_prior_sigma_rel, "id": fid}
    write_json_atomic(out / PRIOR, prior)
    return prior, s1, recs


def convert(
    loaded: LoadResult,
    out_dir: str | Path,
    config: ConversionConfig = ConversionConfig(),
    engine: EngineConfig | None = None,
    mano_path: str | None = None,
    progress: bool = True,
    review: bool = True,
    on_records: Callable[[list[dict]], None] | None = None,
) -> dict:
    """Convert ``loaded`` into ``out_dir`` (resumable), through the distributed engine.

    Instances whose key is already in ``OUT/instances.jsonl`` are not converted again. Returns the
    summary (also written to ``conversion.json``), with ``elapsed_s`` and ``instances_per_s`` over
    the instances converted in this call (engine start and model loading included) and
    ``steady_instances_per_s`` (from the first finished chunk on: the rate once workers are up).
    With ``config.dataset_prior`` (and ``shape``) pass 1 runs first in ``OUT/pass1`` (resumable in
    the same way), its dataset prior goes to ``OUT/dataset_prior.json`` and pass 2's records to
    ``OUT/instances.jsonl``; records there made with another prior (or none) are converted again,
    and so are records made with another configuration (:func:`config_id`). With
    ``config.dataset_offset_rounds`` > 0 (and the open model) the dataset's joint offsets are
    calibrated first: the refits of rounds 1 .. N-1 go to ``OUT/offset_rounds/roundK`` (each
    resumable), the last round's are pass 2's.
    """
    import time

    out = Path(out_dir)
    check_writable(out)
    t_start = time.perf_counter()
    if not (config.dataset_prior and config.shape):
        return _convert_pass(loaded, out, config, engine, mano_path, progress, review, on_records)
    prior, s1, recs1 = _pass_one(loaded, out, config, engine, mano_path, progress)
    earlier, recs_prev = [s1], recs1
    from ..core.manofit.offsets import MIN_OFFSET_HANDS, clip_offsets

    rounds = config.dataset_offset_rounds if not mano_path else 0
    offsets = np.zeros((6, 3)) if rounds else None
    history: list[dict] = []
    if mano_path and config.dataset_offset_rounds:
        history.append({"skipped": "the MANO model's joints come from its mesh"})
    for k in range(rounds):
        update = _offset_update(loaded, recs_prev)
        if update is None:
            history.append(
                {"round": k + 1, "skipped": f"fewer than {MIN_OFFSET_HANDS} accepted hands"}
            )
            break
        offsets = clip_offsets(offsets + update)
        history.append({"round": k + 1, "update_mm": round(1e3 * float(np.abs(update).max()), 3)})
        prior = _with_offsets(prior, offsets, config)
        if k == rounds - 1:
            break
        s = _convert_pass(
            loaded,
            out / ROUNDS / f"round{k + 1}",
            config,
            engine,
            mano_path,
            progress,
            False,
            None,
            (prior, recs1, recs_prev),
        )
        earlier.append(s)
        recs_prev = read_records(out / ROUNDS / f"round{k + 1}")
    if history:
        prior = dict(prior, offset_rounds=history)
    write_json_atomic(out / PRIOR, prior)
    return _convert_pass(
        loaded,
        out,
        config,
        engine,
        mano_path,
        progress,
        review,
        on_records,
        (prior, recs1, recs_prev),
        earlier,
        t_start,
    )


def _offset_update(loaded: LoadResult, records: dict[str, dict]) -> "np.ndarray | None":
    """Return the joint-offset update (6, 3) from the accepted fits of ``records`` (or None)."""
    from ..core.manofit.offsets import estimate_joint_offsets

    rows = []
    for inst in loaded.instances:
        r = records.get(inst.key)
        if r and r.get("accepted") and r.get("fit") and r["fit"].get("joints"):
            rows.append((inst, r["fit"]))
    if not rows:
        return None
    return estimate_joint_offsets(
        np.asarray([f["joints"] for _, f in rows], float),
        np.stack([i.K for i, _ in rows]),
        np.stack([i.keypoints for i, _ in rows]),
        np.stack([i.confidence > 0 for i, _ in rows]),
        np.asarray([f["global_orient"] for _, f in rows], float),
        np.array([i.side == "left" for i, _ in rows]),
    )


def _with_offsets(prior: dict, offsets: np.ndarray, config: ConversionConfig) -> dict:
    """``prior`` with the joint offsets (metres) and an id that covers them."""
    off = [[round(float(v), 9) for v in row] for row in offsets]
    fid = fingerprint([prior["mean"], config.dataset_prior_sigma_rel, off])
    return dict(prior, offsets_m=off, id=fid)


def _convert_pass(
    loaded: LoadResult,
    out: Path,
    config: ConversionConfig,
    engine: EngineConfig | None,
    mano_path: str | None,
    progress: bool,
    review: bool,
    on_records: Callable[[list[dict]], None] | None,
    refit: "tuple[dict, dict[str, dict], dict[str, dict]] | None" = None,
    earlier: "list[dict] | None" = None,
    t_start: float | None = None,
) -> dict:
    """One pass over ``loaded`` into ``out`` (resumable): a conversion, or a refit.

    ``refit`` = (prior, pass 1's records, the previous pass's records): refit every instance with
    the prior (and its ``offsets_m``) from pass 1's canonical poses, adding the previous pass's
    CPU time. ``earlier``: the summaries of the passes before (pass 1, offset rounds), whose rates
    the summary combines; ``t_start``: when the whole conversion began (its elapsed time).
    """
    import time

    from tqdm import tqdm

    from ..distributed import EngineConfig, map_unordered

    check_writable(out)
    t_begin = time.perf_counter()
    prior, recs1, recs_prev = refit if refit is not None else (None, None, None)
    fid = None if prior is None else prior["id"]
    cid = config_id(config, mano_path)
    load_rejected = {r["key"] for r in loaded.rejected}
    done = {
        k: r
        for k, r in read_records(out).items()
        if k in load_rejected or (r.get("dataset_prior") == fid and r.get("config_id") == cid)
    }
    log = RecordLog(out)
    try:
        new_rejected = [r for r in loaded.rejected if r["key"] not in done]
        if new_rejected:
            log.write(new_rejected)
            done.update({r["key"]: r for r in new_rejected})
        todo = [i for i in loaded.instances if i.key not in done]
        bar = tqdm(
            total=len(loaded.instances) + len(loaded.rejected),
            initial=len(done),
            unit="hand",
            desc="convert" if prior is None else f"refit ({out.name})",
            disable=not progress,
            file=None,
        )
        if prior is None:
            factory = functools.partial(make_worker, config, mano_path)
            payloads = chunks(todo, config.chunk_size)
        else:
            offsets = prior.get("offsets_m")
            factory = functools.partial(
                make_refit_worker,
                config,
                np.asarray(prior["mean"]),
                mano_path,
                None if offsets is None else np.asarray(offsets, float),
            )
            items = []
            for inst in todo:
                r1 = recs1.get(inst.key, {})
                notes = r1.get("notes") or []
                cpu = recs_prev.get(inst.key, r1).get("cpu_ms")
                items.append((inst, r1.get("canonical_3d"), notes, cpu))
            payloads = chunks(items, config.chunk_size)
        t0 = time.perf_counter()
        cpu_ms = 0.0
        first, after_first = None, 0
        for _, recs in map_unordered(factory, payloads, engine or EngineConfig()):
            if first is None:
                first = time.perf_counter()
            else:
                after_first += len(recs)
            for r in recs:
                r["config_id"] = cid
                if fid is not None:
                    r["dataset_prior"] = fid
            log.write(recs)
            cpu_ms += sum(r.get("cpu_ms", 0.0) for r in recs)
            done.update({r["key"]: r for r in recs})
            if on_records:
                on_records(recs)
            bar.update(len(recs))
        end = time.perf_counter()
        elapsed = end - (t_start if t_start is not None else (t0 if prior is None else t_begin))
        bar.close()
    finally:
        log.close()
    records = list(done.values())
    summary = summarise(records)
    steady = (
        after_first / (end - first) if first is not None and after_first and end > first else None
    )
    if earlier:
        # every pass: one hand costs a pass-1 time and each refit's
        rates = [e.get("steady_instances_per_s") for e in earlier] + [steady]
        steady = 1.0 / sum(1.0 / v for v in rates) if all(rates) else None
        summary["dataset_prior"] = prior
        summary["pass1"] = {
            k: earlier[0].get(k)
            for k in ("accepted_fraction", "converted_now", "elapsed_s", "steady_instances_per_s")
        }
    summary.update(
        source=loaded.source,
        config=asdict(config),
        converted_now=len(todo),
        elapsed_s=round(elapsed, 3),
        instances_per_s=len(todo) / elapsed if todo and elapsed else None,
        steady_instances_per_s=steady,
        cpu_s=round(cpu_ms / 1e3, 3),
        instances_per_cpu_s=len(todo) / (cpu_ms / 1e3) if todo and cpu_ms > 0 else None,
    )
    write_verdicts(out, records)
    if review:
        summary["review_sheets"] = [
            str(p.relative_to(out)) for p in write_review_sheets(out, records)
        ]
    write_json_atomic(out / SUMMARY, summary)
    return summary


# -----------------------------------------------------------------------------------------
# evaluation
def paper_protocol_epe(pred: np.ndarray, gt: np.ndarray) -> float:
    """Score with the paper's FreiHAND protocol: mean joint error (same unit as ``gt``).

    The prediction is scaled so its key bone (wrist -> middle MCP) equals the truth's, and its
    root (middle MCP) aligned to the truth's.
    """
    kb_p = np.linalg.norm(pred[0] - pred[9])
    kb_g = np.linalg.norm(gt[0] - gt[9])
    p = (pred - pred[9]) * (kb_g / kb_p) + gt[9]
    return float(np.linalg.norm(p - gt, axis=-1).mean())


def ground_truth_errors(records: list[dict], instances: list[Instance]) -> dict:
    """EPE (cm) of the converted joints against ``Instance.joints_gt``.

    Under the paper protocol and in camera space, over the accepted instances and over all fitted
    ones.
    """
    gt = {i.key: i.joints_gt for i in instances if i.joints_gt is not None}
    rows = {"accepted": ([], []), "fitted": ([], [])}
    for r in records:
        if not r.get("fit") or r["key"] not in gt:
            continue
        pred, g = np.asarray(r["fit"]["joints"], float), gt[r["key"]]
        vals = (paper_protocol_epe(pred, g), float(np.linalg.norm(pred - g, axis=-1).mean()))
        groups = ("fitted", "accepted") if r.get("accepted") else ("fitted",)
        for k in groups:
            rows[k][0].append(vals[0])
            rows[k][1].append(vals[1])
    out = {}
    for k, (proto, cam) in rows.items():
        out[k] = {
            "n": len(proto),
            "epe_cm": 100 * float(np.mean(proto)) if proto else None,
            "epe_median_cm": 100 * float(np.median(proto)) if proto else None,
            "camera_epe_cm": 100 * float(np.mean(cam)) if cam else None,
            "camera_epe_median_cm": 100 * float(np.median(cam)) if cam else None,
        }
    return out

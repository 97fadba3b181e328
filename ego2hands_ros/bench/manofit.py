# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bench manofit``: the ManoFit solvers on realistic synthetic two-hand sequences.

Sequences: :func:`ego2hands_ros.core.manofit.synthetic.realistic_sequence`: smooth egocentric
two-hand motion at 640x480, one person's hand shape per sequence drawn as the MANO3DHands sampler
draws it (the solvers fit shape 0 and are not told it), 2D noise at 2, 4 and 6 px with occluded
fingers, dropped joints and frames with a hand missing, and 3D canonical input with the error
measured for the real stage 3 (see docs/manofit.md). Each noise level runs:

* ``fast``: the default tracker (``ManoFitConfig()``), on every frame of every sequence;
* ``fast_true_shape``: the same fit given each sequence's true hand shape (what one camera cannot
  tell: a hand's size and its distance trade against each other);
* ``fast_true_proportions``: the same fit given the true shape's proportions but the prior's
  overall scale (the true shape with its component along the model's uniform-scale direction set
  to 0, :meth:`~ego2hands_ros.core.manofit.shape.ShapeBasis.proportion_space`): the best any
  shape estimation from one camera can do, as a hand's uniform scale is not observable from the 2D
  keypoints and a key-bone-normalised 3D pose;
* ``size_floor`` (no solver): the ground truth itself, resized per sequence as the best size-blind
  estimate given the exact proportions would size it
  (:func:`~ego2hands_ros.core.manofit.synthetic.size_blind_factors`): a floor on the EPE of any
  fit that is not told the hand's size; and the true-shape fit resized the same way
  (``epe_size_blind_cm``): what the same fit would score told the proportions but not the size;
* ``adam_public``: the adam solver with the public code's tracking schedule
  (``adam_schedule='public'``);
* ``adam_converged``: the paper's iteration counts 100/100/100/300 and learning rates every frame,
  no early stop, Adam state kept: the accuracy reference. Both adam variants re-fit a hand only
  when it (re)appears, as the paper does (``reinit_rms_px`` off); they run on the first
  ``--adam-frames`` frames of the first ``--adam-sequences`` sequences (they cost about a second
  per frame), and fast is compared with them on exactly those frames.

Every frame is timed (wall clock and CPU time of this process, torch on ``--threads`` threads): the
figures are means over all frames, re-initialisations included; ``excluded_from_timing`` is 0 and
says so. EPE = mean over hands of the mean joint distance in the camera frame; root = the middle
MCP (the tracking root). Hands that were not observed in a frame, or whose fit failed, are counted,
not scored.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..core.handmodel import HandModel
    from ..core.manofit.synthetic import SyntheticFrame
    from ..core.types import CameraIntrinsics

HELP = "benchmark the ManoFit solvers on realistic synthetic two-hand sequences"
LEVELS = (2.0, 4.0, 6.0)
HEADLINE_PX = 4.0
#: sequences (= persons: one hand shape each) per level. The EPE is mostly the depth that an
#: unknown hand size leaves, so with 3 persons it was decided by 3 size draws.
DEFAULT_SEQUENCES = 12
MODES = ("fast", "fast_true_shape", "fast_true_proportions", "adam_public", "adam_converged")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--quick", action="store_true", help="a short run (4 px only, about a minute)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--frames", type=int, default=None, help="frames per sequence (default 90, quick 30)"
    )
    parser.add_argument(
        "--sequences",
        type=int,
        default=None,
        help=f"sequences per level (default {DEFAULT_SEQUENCES}, quick 1)",
    )
    parser.add_argument(
        "--adam-frames",
        type=int,
        default=None,
        help="frames per sequence for the adam solvers (default 30, quick 8)",
    )
    parser.add_argument(
        "--adam-sequences", type=int, default=1, help="sequences for the adam solvers"
    )
    parser.add_argument(
        "--sigma-px",
        type=float,
        nargs="+",
        default=None,
        help="2D noise levels in pixels (default 2 4 6; quick 4)",
    )
    parser.add_argument(
        "--stage3",
        choices=("network", "mediapipe"),
        default=None,
        help="whose measured 3D error the input gets " "(default: stage 3's default source)",
    )
    parser.add_argument(
        "--sigma-3d",
        type=float,
        default=None,
        help="3D canonical per-joint noise, key-bone units " "(default: as measured, --stage3)",
    )
    parser.add_argument(
        "--rot-3d-deg",
        type=float,
        default=None,
        help="3D canonical rotation error per axis, degrees " "(default: as measured, --stage3)",
    )
    parser.add_argument(
        "--conversion-frames",
        type=int,
        default=None,
        help="frames of single-image fits " "(conversion protocol; default 10, quick 3)",
    )
    parser.add_argument(
        "--no-smoothing",
        action="store_true",
        help="score the raw fits (ManoFitConfig(smoothing=False)); default: as "
        "published, smoothed",
    )
    parser.add_argument(
        "--threads", type=int, default=1, help="torch threads (default 1, as the node)"
    )
    parser.add_argument("--seed", type=int, default=0)


@dataclass
class Record:
    """What one tracker did on one frame."""

    seq: int
    frame: int
    wall_s: float
    cpu_s: float
    hands_seen: int
    epe: list[float] = field(default_factory=list)  # metres, per fitted hand
    root: list[float] = field(default_factory=list)
    epe_sa: list[float] = field(default_factory=list)  # after the best scale about the camera
    epe_resized: list[float] = field(default_factory=list)  # scaled by ``resize(seq)``, if given
    predicted_epe: list[float] = field(default_factory=list)  # hands not seen, from the prediction
    states: list[str] = field(default_factory=list)


def _track(config, model_for, seqs, intr, resize=None) -> list[Record]:
    """Run one tracker per sequence; ``model_for(seq_index)`` gives the model it fits.

    With ``resize(seq_index)`` each fit is also scored scaled about the camera centre by that
    factor (``epe_resized``): the same fit had it been given a hand that many times larger, which
    projects identically (the 2D, key-bone-normalised 3D and pose costs do not see the size).
    """
    from ..core.manofit import HandTracker

    out: list[Record] = []
    for s, frames in enumerate(seqs):
        tracker = HandTracker(model_for(s), config)
        for n, f in enumerate(frames):
            t0, c0 = time.perf_counter(), time.process_time()
            res = tracker.update(f.observations, intr, f.stamp_ns)
            rec = Record(
                s, n, time.perf_counter() - t0, time.process_time() - c0, len(f.observations)
            )
            for r in res:
                rec.states.append(r.state)
                if r.ok and r.state == "predicted":
                    g = f.joints_gt[r.side]
                    rec.predicted_epe.append(float(np.linalg.norm(r.joints - g, axis=-1).mean()))
                elif r.ok:
                    g = f.joints_gt[r.side]
                    rec.epe.append(float(np.linalg.norm(r.joints - g, axis=-1).mean()))
                    rec.root.append(float(np.linalg.norm(r.joints[9] - g[9])))
                    rec.epe_sa.append(_scale_aligned_epe(r.joints, g))
                    if resize is not None:
                        err = np.linalg.norm(resize(s) * r.joints - g, axis=-1).mean()
                        rec.epe_resized.append(float(err))
            out.append(rec)
    return out


def _scale_aligned_epe(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean joint error after scaling the fit about the camera centre by the best factor.

    That is the error left apart from the direction one camera measures worst (a hand s times
    larger and s times farther looks the same), whether that scale error came from the unknown hand
    size or from noisy 2D.
    """
    s = float(np.sum(pred * gt) / max(float(np.sum(pred * pred)), 1e-12))
    return float(np.linalg.norm(s * pred - gt, axis=-1).mean())


def summarise(recs: list[Record]) -> dict:
    """Figures of a set of frame records (all frames timed)."""
    if not recs:
        return {}
    wall = np.array([r.wall_s for r in recs])
    cpu = np.array([r.cpu_s for r in recs])
    epe = np.array([e for r in recs for e in r.epe])
    root = np.array([e for r in recs for e in r.root])
    epe_sa = np.array([e for r in recs for e in r.epe_sa])
    seen = sum(r.hands_seen for r in recs)
    fitted = len(epe)
    states = [s for r in recs for s in r.states]

    def cm(a: np.ndarray, f) -> float:
        return 100.0 * float(f(a)) if len(a) else float("nan")

    return {
        "frames": len(recs),
        "excluded_from_timing": 0,
        "ms_per_frame": 1e3 * float(wall.mean()),
        "ms_per_frame_median": 1e3 * float(np.median(wall)),
        "ms_per_frame_p95": 1e3 * float(np.percentile(wall, 95)),
        "cpu_ms_per_frame": 1e3 * float(cpu.mean()),
        "epe_cm": cm(epe, np.mean),
        "epe_cm_median": cm(epe, np.median),
        "root_cm": cm(root, np.mean),
        "root_cm_median": cm(root, np.median),
        "epe_scale_aligned_cm": cm(epe_sa, np.mean),
        **(
            {"epe_size_blind_cm": cm(np.array([e for r in recs for e in r.epe_resized]), np.mean)}
            if any(r.epe_resized for r in recs)
            else {}
        ),
        "hands_observed": seen,
        "hands_fitted": fitted,
        "hands_failed_or_lost": seen - fitted,
        "hands_predicted": sum(len(r.predicted_epe) for r in recs),
        "predicted_epe_cm": cm(np.array([e for r in recs for e in r.predicted_epe]), np.mean),
        "reinitialised": int(sum(s == "new" for s in states)),
        "hand_fits_per_s": fitted / float(wall.sum()) if wall.sum() > 0 else float("nan"),
        "hand_fits_per_cpu_s": fitted / float(cpu.sum()) if cpu.sum() > 0 else float("nan"),
    }


def size_floor(
    seqs: list[list[SyntheticFrame]], factors: list[float], expected_abs_error: float
) -> dict:
    """Score the ground truth itself resized by each sequence's size-blind factor.

    It is what a fit exact in everything but the hand's size (which one camera cannot see, and
    which it estimates as well as the shape prior allows given the exact proportions:
    :func:`~ego2hands_ros.core.manofit.synthetic.size_blind_factors`) scores on the same hands: a
    floor for any method fitting a shape-0 or proportions-only model. ``expected_abs_error`` is
    the mean size error ``E|factor - 1|`` over the shape prior (not just these persons):
    ``expected_epe_cm`` applies it to the same hands, the floor to expect over many persons.
    """
    epe, root, dist = [], [], []
    for frames, f in zip(seqs, factors):
        for fr in frames:
            for o in fr.observations:
                g = fr.joints_gt[o.side]
                dist.append(float(np.linalg.norm(g, axis=-1).mean()))
                epe.append(abs(f - 1.0) * dist[-1])
                root.append(abs(f - 1.0) * float(np.linalg.norm(g[9])))
    return {
        "epe_cm": 100.0 * float(np.mean(epe)),
        "root_cm": 100.0 * float(np.mean(root)),
        "size_error_pct": [100.0 * (f - 1.0) for f in factors],
        "size_error_abs_mean_pct": 100.0 * float(np.mean(np.abs(np.asarray(factors) - 1.0))),
        "expected_size_error_abs_pct": 100.0 * expected_abs_error,
        "expected_epe_cm": 100.0 * expected_abs_error * float(np.mean(dist)),
    }


def _conversion_epe(pred: np.ndarray, gt: np.ndarray) -> float:
    """Key bone scaled to the truth's, root (joint 9) aligned; mean joint error in metres."""
    kb_p = np.linalg.norm(pred[0] - pred[9])
    kb_g = np.linalg.norm(gt[0] - gt[9])
    p = (pred - pred[9]) * (kb_g / kb_p) + gt[9]
    return float(np.linalg.norm(p - gt, axis=-1).mean())


def conversion(
    solver: str, frames: list[SyntheticFrame], model: HandModel, intr: CameraIntrinsics
) -> dict:
    """Independent single-frame fits, scored with the paper's conversion protocol."""
    from ..core.manofit import ManoFitConfig, fit_unsupervised

    obs = [o for f in frames for o in f.observations]
    gts = [f.joints_gt[o.side] for f in frames for o in f.observations]
    t0 = time.perf_counter()
    res = fit_unsupervised(obs, intr, model, ManoFitConfig(solver=solver, joint_offsets="none"))
    dt = time.perf_counter() - t0
    conv = [_conversion_epe(r.joints, g) for r, g in zip(res, gts) if r.ok]
    return {
        "conversion_epe_cm": 100 * float(np.mean(conv)) if conv else float("nan"),
        "conversion_ms_per_hand": 1e3 * dt / max(len(obs), 1),
        "conversion_hands": len(obs),
        "conversion_ok": len(conv),
    }


def run(args: argparse.Namespace) -> int:
    import torch

    from ..core.errors import InputError
    from ..core.handmodel import default_hand_model
    from ..core.manofit import ManoFitConfig
    from ..core.manofit.adam import converged_config
    from ..core.manofit.shape import ShapeBasis
    from ..core.manofit.synthetic import (
        STAGE3_ERROR,
        RealisticNoise,
        model_with_shape,
        realistic_sequence,
        expected_size_blind_error,
        size_blind_factors,
    )
    from ..core.types import CameraIntrinsics

    levels = tuple(args.sigma_px) if args.sigma_px else ((HEADLINE_PX,) if args.quick else LEVELS)

    def pick(value, quick, full):
        return (quick if args.quick else full) if value is None else value

    n_frames = pick(args.frames, 30, 90)
    n_seq = pick(args.sequences, 1, DEFAULT_SEQUENCES)
    a_frames = pick(args.adam_frames, 8, 30)
    n_conv = pick(args.conversion_frames, 3, 10)
    for name, v in (("--frames", n_frames), ("--sequences", n_seq), ("--threads", args.threads)):
        if v < 1:
            raise InputError(f"{name} must be >= 1, got {v}")
    for name, v in (
        ("--adam-frames", a_frames),
        ("--adam-sequences", args.adam_sequences),
        ("--conversion-frames", n_conv),
    ):
        if v < 0:
            raise InputError(f"{name} must be >= 0, got {v}")
    a_frames = min(a_frames, n_frames)
    a_seq = min(args.adam_sequences, n_seq) if a_frames > 0 else 0
    if any(not np.isfinite(s) or s < 0 for s in levels):
        raise InputError(f"--sigma-px must be finite and >= 0, got {list(levels)}")
    base = RealisticNoise()
    stage3 = args.stage3 or _default_stage3_source()
    sigma_3d, rot_deg = STAGE3_ERROR[stage3]
    sigma_3d = sigma_3d if args.sigma_3d is None else args.sigma_3d
    rot_deg = rot_deg if args.rot_3d_deg is None else args.rot_3d_deg
    if not (np.isfinite(sigma_3d) and sigma_3d >= 0 and np.isfinite(rot_deg) and rot_deg >= 0):
        raise InputError("--sigma-3d and --rot-3d-deg must be finite and >= 0")
    torch.set_num_threads(args.threads)
    model = default_hand_model()
    basis = ShapeBasis(model)
    _, fixed = basis.proportion_space()
    intr = CameraIntrinsics.estimate(640, 480, hfov_deg=70.0)
    t_start = time.perf_counter()
    out: dict = {
        "image": "640x480, hfov 70 deg",
        "torch_threads": args.threads,
        "levels_px": list(levels),
        "sequences": n_seq,
        "frames_per_sequence": n_frames,
        "adam_sequences": a_seq,
        "adam_frames_per_sequence": a_frames,
        "stage3_error_of": stage3,
        "sigma_3d": sigma_3d,
        "rot_3d_deg": rot_deg,
        "noise": {
            k: v for k, v in vars(base).items() if k not in ("sigma_px", "sigma_3d", "rot_deg")
        },
        "levels": {},
    }
    # the keypoints are the model's own projections: its skeleton as it is (no joint offsets)
    base_cfg = ManoFitConfig(smoothing=not args.no_smoothing, joint_offsets="none")
    configs = {
        "fast": base_cfg,
        "fast_true_shape": base_cfg,
        "fast_true_proportions": base_cfg,
        "adam_public": replace(base_cfg, solver="adam", reinit_rms_px=float("inf")),
        "adam_converged": converged_config(base_cfg),
    }
    out["smoothing"] = bool(base_cfg.smoothing)
    expected_abs_error = expected_size_blind_error(basis, base)
    for level in levels:
        noise = RealisticNoise(sigma_px=level, sigma_3d=sigma_3d, rot_deg=rot_deg)
        seqs = [
            realistic_sequence(model, n_frames, intr, seed=args.seed + s, noise=noise)
            for s in range(n_seq)
        ]
        shaped = {}

        def true_model(s: int):
            if s not in shaped:
                shaped[s] = model_with_shape(model, seqs[s][0].shape_gt)
            return shaped[s]

        def proportions_model(s: int):
            return model_with_shape(
                model, basis.with_scale_of(seqs[s][0].shape_gt, np.zeros(10), fixed)
            )

        factors = list(size_blind_factors(basis, [q[0].shape_gt for q in seqs], noise.shape_std))
        sub = [s[:a_frames] for s in seqs[:a_seq]]
        recs = {
            "fast": _track(configs["fast"], lambda s: model, seqs, intr),
            "fast_true_shape": _track(
                configs["fast_true_shape"], true_model, seqs, intr, factors.__getitem__
            ),
            "fast_true_proportions": _track(
                configs["fast_true_proportions"], proportions_model, seqs, intr
            ),
        }
        if sub:
            recs["adam_public"] = _track(configs["adam_public"], lambda s: model, sub, intr)
            recs["adam_converged"] = _track(configs["adam_converged"], lambda s: model, sub, intr)
        lv = {m: summarise(r) for m, r in recs.items()}
        if sub:
            in_sub = [r for r in recs["fast"] if r.seq < a_seq and r.frame < a_frames]
            lv["fast_on_adam_frames"] = summarise(in_sub)
            fs, ac = lv["fast_on_adam_frames"], lv["adam_converged"]
            lv["speedup_vs_converged"] = ac["ms_per_frame"] / fs["ms_per_frame"]
            lv["speedup_vs_converged_cpu"] = ac["cpu_ms_per_frame"] / fs["cpu_ms_per_frame"]
            lv["speedup_vs_public"] = lv["adam_public"]["ms_per_frame"] / fs["ms_per_frame"]
            lv["fast_no_worse_than_converged"] = bool(fs["epe_cm"] <= ac["epe_cm"])
        lv["true_shape_ratio"] = lv["fast"]["epe_cm"] / lv["fast_true_shape"]["epe_cm"]
        lv["size_floor"] = size_floor(seqs, factors, expected_abs_error)
        lv["size_blind_ratio"] = (
            lv["fast_true_shape"]["epe_size_blind_cm"] / lv["fast_true_shape"]["epe_cm"]
        )
        lv["true_proportions_ratio"] = (
            lv["fast_true_proportions"]["epe_cm"] / lv["fast_true_shape"]["epe_cm"]
        )
        out["levels"][f"{level:g}"] = lv
    head = out["levels"].get(f"{HEADLINE_PX:g}") or out["levels"][f"{levels[0]:g}"]
    out["headline_px"] = HEADLINE_PX if f"{HEADLINE_PX:g}" in out["levels"] else levels[0]
    out.update(
        {
            "fast_ms_per_frame": head["fast"]["ms_per_frame"],
            "fast_cpu_ms_per_frame": head["fast"]["cpu_ms_per_frame"],
            "fast_epe_cm": head["fast"]["epe_cm"],
            "fast_root_cm": head["fast"]["root_cm"],
            "fast_hand_fits_per_s": head["fast"]["hand_fits_per_s"],
            "fast_true_shape_epe_cm": head["fast_true_shape"]["epe_cm"],
            "fast_true_shape_ratio": head["true_shape_ratio"],
            "fast_true_proportions_epe_cm": head["fast_true_proportions"]["epe_cm"],
            "fast_true_proportions_ratio": head["true_proportions_ratio"],
            "size_floor_epe_cm": head["size_floor"]["epe_cm"],
            "size_floor_expected_epe_cm": head["size_floor"]["expected_epe_cm"],
            "fast_true_shape_size_blind_epe_cm": head["fast_true_shape"]["epe_size_blind_cm"],
            "fast_true_shape_size_blind_ratio": head["size_blind_ratio"],
        }
    )
    if "adam_converged" in head:
        out.update(
            {
                "adam_converged_ms_per_frame": head["adam_converged"]["ms_per_frame"],
                "adam_converged_epe_cm": head["adam_converged"]["epe_cm"],
                "adam_converged_root_cm": head["adam_converged"]["root_cm"],
                "adam_public_ms_per_frame": head["adam_public"]["ms_per_frame"],
                "adam_public_epe_cm": head["adam_public"]["epe_cm"],
                "fast_epe_cm_on_adam_frames": head["fast_on_adam_frames"]["epe_cm"],
                "speedup_vs_converged": head["speedup_vs_converged"],
            }
        )
    if n_conv > 0:
        noise = RealisticNoise(sigma_px=out["headline_px"], sigma_3d=sigma_3d, rot_deg=rot_deg)
        frames = realistic_sequence(
            model, n_conv, intr, seed=args.seed + 100, noise=noise, amplitude=1.5
        )
        for solver in ("fast", "adam"):
            for k, v in conversion(solver, frames, model, intr).items():
                out[f"{solver}_{k}"] = v
    out["targets"] = _targets(out)
    out["wall_s"] = time.perf_counter() - t_start
    try:
        out["load_average_1min"] = os.getloadavg()[0]
    except OSError:
        pass
    if args.json:
        print(json.dumps(out))
    else:
        _print(out)
    return 0


def _default_stage3_source() -> str:
    """Name stage 3's default source ('network' where the config has no choice of source)."""
    from ..core.canonical3d import Canonical3DConfig

    return str(getattr(Canonical3DConfig(), "source", "network"))


def _targets(out: dict) -> dict:
    t = {
        f"fast EPE <= 1.5 cm at {out['headline_px']:g} px": bool(out["fast_epe_cm"] <= 1.5),
        "fast EPE within 1.2x of the fit given the true shape": bool(
            out["fast_true_shape_ratio"] <= 1.2
        ),
        ">= 500 hand-fits/s": bool(out["fast_hand_fits_per_s"] >= 500),
    }
    if "adam_converged_epe_cm" in out:
        t["fast EPE no worse than converged adam (same frames)"] = bool(
            out["fast_epe_cm_on_adam_frames"] <= out["adam_converged_epe_cm"]
        )
        t[">= 200x faster than converged adam"] = bool(out["speedup_vs_converged"] >= 200)
    return t


def _print(out: dict) -> None:
    print(
        f"ManoFit benchmark: realistic two-hand sequences ({out['image']}), shapes drawn per "
        f"sequence (fitted as shape 0), 3D input error of stage 3's {out['stage3_error_of']} "
        f"source (sigma "
        f"{out['sigma_3d']:g} key bones + {out['rot_3d_deg']:g} deg); "
        f"fast: {out['sequences']} x {out['frames_per_sequence']} frames, "
        f"adam: {out['adam_sequences']} x "
        f"{out['adam_frames_per_sequence']} frames; every frame timed (none excluded)"
    )
    cols = (
        "ms/frame",
        "CPU ms",
        "EPE cm",
        "med cm",
        "root cm",
        "s-al. cm",
        "fits/s",
        "failed",
        "re-init",
    )
    keys = (
        "ms_per_frame",
        "cpu_ms_per_frame",
        "epe_cm",
        "epe_cm_median",
        "root_cm",
        "epe_scale_aligned_cm",
        "hand_fits_per_s",
        "hands_failed_or_lost",
        "reinitialised",
    )
    for level, lv in out["levels"].items():
        print(f"\n2D noise {level} px")
        print(f"  {'':24s}" + "".join(f"{c:>10s}" for c in cols))
        for mode in MODES + ("fast_on_adam_frames",):
            if mode not in lv:
                continue
            vals = [lv[mode][k] for k in keys]
            cells = [f"{v:10.2f}" if isinstance(v, float) else f"{v:10d}" for v in vals]
            print(f"  {mode:24s}" + "".join(cells))
        if "speedup_vs_converged" in lv:
            print(
                f"  fast vs converged adam (same frames): {lv['speedup_vs_converged']:.0f}x "
                f"wall, {lv['speedup_vs_converged_cpu']:.0f}x CPU; "
                f"vs public schedule {lv['speedup_vs_public']:.0f}x"
            )
        fl = lv["size_floor"]
        print(
            f"  size-blind floor (the truth resized as the best estimate from the exact "
            f"proportions would size it, {fl['size_error_abs_mean_pct']:.1f} % mean size error): "
            f"EPE {fl['epe_cm']:.2f} cm (over the prior: {fl['expected_size_error_abs_pct']:.1f} "
            f"%, {fl['expected_epe_cm']:.2f} cm); the true-shape fit so resized: "
            f"{lv['fast_true_shape']['epe_size_blind_cm']:.2f} cm = "
            f"{lv['size_blind_ratio']:.2f}x the true-shape fit"
        )
        print(
            f"  fast / fast given the true shape: {lv['true_shape_ratio']:.2f}x; given only its "
            f"proportions (the prior's overall scale) / the true shape: "
            f"{lv['true_proportions_ratio']:.2f}x"
        )
    if "fast_conversion_epe_cm" in out:
        print(
            f"\nconversion protocol (single frames, key bone scaled, root aligned): fast "
            f"{out['fast_conversion_epe_cm']:.2f} cm, "
            f"adam {out['adam_conversion_epe_cm']:.2f} cm "
            f"({out['fast_conversion_hands']} hands)"
        )
    load = out.get("load_average_1min", float("nan"))
    print(f"\nwall {out['wall_s']:.0f} s, load average {load:.1f}")
    for k, v in out["targets"].items():
        print(f"  [{'met' if v else 'MISSED'}] {k}")

"""``ego2hands bench manofit``: both ManoFit solvers on synthetic two-hand sequences.

Sequences: :func:`ego2hands_ros.core.manofit.synthetic.two_hand_sequence` (smooth two-hand motion in
the camera frame, ground truth from the open hand model), 2D input = projected truth + Gaussian noise
(sigma 2 px by default), 3D canonical input = truth + Gaussian noise (sigma 0.05 key-bone units).
Reported (medians): per tracked frame fit time (both hands), global joint EPE, root (middle MCP)
error, and the conversion-protocol EPE of independent single-frame fits (key bone scaled to the truth,
root aligned: the paper's FreiHAND protocol, 1.17 cm there).
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

HELP = "benchmark the fast and adam ManoFit solvers on synthetic two-hand sequences"


def add_arguments(parser) -> None:
    parser.add_argument("--quick", action="store_true", help="a short run (under 60 s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--frames", type=int, default=None, help="frames per sequence (default 150, quick 40)")
    parser.add_argument("--sequences", type=int, default=None, help="number of sequences (default 3, quick 1)")
    parser.add_argument("--sigma-px", type=float, default=2.0, help="2D noise sigma in pixels")
    parser.add_argument("--sigma-3d", type=float, default=0.05, help="3D canonical noise sigma (key-bone units)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--seed", type=int, default=0)


def _conversion_epe(pred: np.ndarray, gt: np.ndarray) -> float:
    """Key bone scaled to the truth's, root (joint 9) aligned; mean joint error in metres."""
    kb_p = np.linalg.norm(pred[0] - pred[9])
    kb_g = np.linalg.norm(gt[0] - gt[9])
    p = (pred - pred[9]) * (kb_g / kb_p) + gt[9]
    return float(np.linalg.norm(p - gt, axis=-1).mean())


def track_sequences(solver: str, seqs, intr, model) -> dict:
    from ..core.manofit import HandTracker, ManoFitConfig

    times, cpu, epe, root, conv, states = [], [], [], [], [], []
    fits = 0
    for frames in seqs:
        tracker = HandTracker(model, ManoFitConfig(solver=solver))
        for f in frames:
            t0, c0 = time.perf_counter(), time.process_time()
            res = tracker.update(f.observations, intr, f.stamp_ns)
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            if all(r.state == "tracking" for r in res):
                times.append(dt)
                cpu.append(dc)
                fits += len(res)
            for r in res:
                states.append(r.state)
                if r.ok:
                    g = f.joints_gt[r.side]
                    epe.append(float(np.linalg.norm(r.joints - g, axis=-1).mean()))
                    root.append(float(np.linalg.norm(r.joints[9] - g[9])))
                    conv.append(_conversion_epe(r.joints, g))
    n_hands = sum(len(f.observations) for s in seqs for f in s)
    return {
        "ms_per_frame": 1e3 * float(np.median(times)) if times else float("nan"),
        "cpu_ms_per_frame": 1e3 * float(np.median(cpu)) if cpu else float("nan"),
        "epe_cm": 100 * float(np.median(epe)) if epe else float("nan"),
        "root_cm": 100 * float(np.median(root)) if root else float("nan"),
        "tracking_conversion_epe_cm": 100 * float(np.median(conv)) if conv else float("nan"),
        "ok_fraction": len(epe) / max(n_hands, 1),
        "lost_or_reinit": int(sum(s in ("new", "lost") for s in states)),
        "hand_fits_per_s": fits / float(np.sum(times)) if times else float("nan"),
        "hand_fits_per_s_cpu": fits / float(np.sum(cpu)) if cpu and np.sum(cpu) > 0 else float("nan"),
    }


def conversion(solver: str, frames, intr, model) -> dict:
    from ..core.manofit import ManoFitConfig, fit_unsupervised

    obs = [o for f in frames for o in f.observations]
    gts = [f.joints_gt[o.side] for f in frames for o in f.observations]
    t0 = time.perf_counter()
    res = fit_unsupervised(obs, intr, model, ManoFitConfig(solver=solver))
    dt = time.perf_counter() - t0
    conv = [_conversion_epe(r.joints, g) for r, g in zip(res, gts) if r.ok]
    glob = [float(np.linalg.norm(r.joints - g, axis=-1).mean()) for r, g in zip(res, gts) if r.ok]
    return {"conversion_epe_cm": 100 * float(np.median(conv)) if conv else float("nan"),
            "conversion_global_epe_cm": 100 * float(np.median(glob)) if glob else float("nan"),
            "conversion_ms_per_hand": 1e3 * dt / max(len(obs), 1), "conversion_ok": len(conv) / max(len(obs), 1)}


def run(args) -> int:
    import torch

    from ..core.handmodel import default_hand_model
    from ..core.manofit.synthetic import two_hand_sequence
    from ..core.types import CameraIntrinsics

    torch.set_num_threads(max(1, args.threads))
    n_frames = args.frames or (40 if args.quick else 150)
    n_seq = args.sequences or (1 if args.quick else 3)
    model = default_hand_model()
    intr = CameraIntrinsics.estimate(640, 480, hfov_deg=70.0)
    seqs = [two_hand_sequence(model, n_frames, intr, seed=args.seed + s, sigma_px=args.sigma_px,
                              sigma_3d=args.sigma_3d) for s in range(n_seq)]
    conv_frames = two_hand_sequence(model, 10 if args.quick else 40, intr, seed=args.seed + 100,
                                    sigma_px=args.sigma_px, sigma_3d=args.sigma_3d, amplitude=1.5)
    t_start = time.perf_counter()
    out: dict = {"frames": n_frames * n_seq, "sequences": n_seq, "sigma_px": args.sigma_px,
                 "sigma_3d": args.sigma_3d, "image": "640x480, hfov 70 deg", "torch_threads": args.threads}
    for solver in ("fast", "adam"):
        r = track_sequences(solver, seqs, intr, model)
        r.update(conversion(solver, conv_frames, intr, model))
        for k, v in r.items():
            out[f"{solver}_{k}"] = v
    out["speedup"] = out["adam_ms_per_frame"] / out["fast_ms_per_frame"]
    out["targets"] = {
        "fast >= 50x faster than adam": bool(out["speedup"] >= 50),
        "fast EPE no worse than adam": bool(out["fast_epe_cm"] <= out["adam_epe_cm"]),
        "tracking EPE <= 1.0 cm": bool(out["fast_epe_cm"] <= 1.0),
        ">= 500 hand-fits/s": bool(out["fast_hand_fits_per_s"] >= 500),
    }
    out["wall_s"] = time.perf_counter() - t_start
    try:
        out["load_average_1min"] = os.getloadavg()[0]
    except OSError:
        pass
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"ManoFit benchmark: {n_seq} sequence(s) x {n_frames} frames, two hands, 2D sigma {args.sigma_px} px, "
          f"3D sigma {args.sigma_3d} key-bone units, {out['image']} (medians)")
    rows = [("ms per tracked frame (2 hands)", "ms_per_frame", "{:.2f}"),
            ("CPU ms per tracked frame", "cpu_ms_per_frame", "{:.2f}"), ("global joint EPE (cm)", "epe_cm", "{:.2f}"),
            ("root error (cm)", "root_cm", "{:.2f}"),
            ("tracking EPE, conversion protocol (cm)", "tracking_conversion_epe_cm", "{:.2f}"),
            ("conversion EPE, single frames (cm)", "conversion_epe_cm", "{:.2f}"),
            ("conversion ms per hand", "conversion_ms_per_hand", "{:.1f}"),
            ("hand-fits per second (wall)", "hand_fits_per_s", "{:.0f}"),
            ("hand-fits per CPU second", "hand_fits_per_s_cpu", "{:.0f}"), ("fraction ok", "ok_fraction", "{:.3f}"),
            ("re-initialisations", "lost_or_reinit", "{}")]
    print(f"{'':42s}{'fast':>10s}{'adam':>10s}")
    for label, key, fmt in rows:
        print(f"{label:42s}{fmt.format(out['fast_' + key]):>10s}{fmt.format(out['adam_' + key]):>10s}")
    print(f"speed-up fast vs adam: {out['speedup']:.1f}x (load average {out.get('load_average_1min', float('nan')):.1f})")
    for k, v in out["targets"].items():
        print(f"  [{'met' if v else 'MISSED'}] {k}")
    return 0

# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Training of the 3D canonical network on online-generated MANO3DHands poses (CPU friendly).

Every step draws a fresh batch: poses from
:func:`ego2hands_ros.core.synth.sampler.sample_hand_poses` (seeded with ``(seed, step)``, so a
resumed run sees exactly the batches it would have seen), their joints from the hand model, and
heatmap inputs from :func:`~ego2hands_ros.core.synth.heatmaps.make_heatmap_batch`. Loss: L1 between
the regressed and the target canonical joints (key-bone units). Adam, linear warm-up then cosine
decay. A checkpoint (model, optimiser, scheduler, step, loss history) is written every
``ckpt_every`` steps and at the end; ``resume=True`` continues from it.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from ..canonical3d.model import DEFAULT_NET, Canonical3DNet, Canonical3DNetConfig
from ..canonical3d.weights import VIEWS, load_state_dict_checked, save_weights
from ..errors import InputError, ModelLoadError
from .heatmaps import HeatmapAugConfig, make_heatmap_batch

#: (n, view, rng) -> (joints (n, 21, 3) camera frame, is_left (n,) bool)
JointSource = Callable[[int, str, np.random.Generator], "tuple[np.ndarray, np.ndarray]"]


def synth_joint_source(
    n: int, view: str, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Joints of freshly sampled MANO3DHands poses (the default training data)."""
    from .sampler import sample_hand_poses

    s = sample_hand_poses(n, view=view, rng=rng)
    return s.joints, s.is_left


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a training run (stored in checkpoints and the weights' metadata)."""

    view: str = "ego"
    steps: int = 6000
    batch_size: int = 64
    lr: float = 2e-3
    weight_decay: float = 1e-5
    warmup: int = 200
    seed: int = 0
    ckpt_every: int = 250
    net: Canonical3DNetConfig = DEFAULT_NET
    aug: HeatmapAugConfig = field(default_factory=HeatmapAugConfig)
    init: str | None = None  # weights to start from (fine-tuning); None = random initialisation

    def to_dict(self) -> dict:
        d = asdict(self)
        d["net"] = self.net.to_dict()
        d["aug"] = {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self.aug).items()
        }
        return d


@dataclass
class TrainResult:
    net: Canonical3DNet
    losses: list[float]  # mean loss of every logged window
    steps_done: int
    wall_s: float  # wall time of this invocation (a resumed run adds to the checkpoint's)
    total_wall_s: float


def _lr_factor(step: int, cfg: TrainConfig) -> float:
    if step < cfg.warmup:
        return (step + 1) / cfg.warmup
    p = (step - cfg.warmup) / max(1, cfg.steps - cfg.warmup)
    return 0.02 + 0.98 * 0.5 * (1.0 + math.cos(math.pi * min(1.0, p)))


def make_batch(
    step: int, cfg: TrainConfig, source: JointSource
) -> tuple[torch.Tensor, torch.Tensor]:
    """Return the deterministic batch of ``step``: heatmaps (B, 21, 56, 56) and target (B, 21, 3).

    The target is in the crop's viewing frame, see :mod:`~ego2hands_ros.core.synth.heatmaps`.
    """
    view_id = VIEWS.index(cfg.view)
    rng = np.random.default_rng([cfg.seed, view_id, step])
    joints, is_left = source(cfg.batch_size, cfg.view, rng)
    gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
    hb = make_heatmap_batch(
        torch.as_tensor(np.asarray(joints), dtype=torch.float32),
        torch.as_tensor(np.asarray(is_left, bool)),
        gen,
        cfg.aug,
    )
    return hb.heatmaps, hb.canonical_ray


def train(
    cfg: TrainConfig,
    workdir: str | Path,
    source: JointSource = synth_joint_source,
    resume: bool = True,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    log_every: int = 50,
    max_steps_this_run: int | None = None,
) -> TrainResult:
    """Run (or resume) training; checkpoints go to ``workdir/ckpt_last.pt``."""
    if cfg.view not in VIEWS:
        raise InputError(f"unknown view {cfg.view!r}: expected one of {VIEWS}")
    if cfg.steps <= 0 or cfg.batch_size <= 0:
        raise InputError(
            f"steps and batch size must be positive, got {cfg.steps} / {cfg.batch_size}"
        )
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    ckpt_path = workdir / "ckpt_last.pt"
    torch.manual_seed(cfg.seed)
    net = Canonical3DNet(cfg.net)
    if cfg.init:
        from ..canonical3d.weights import load_weights

        start, _ = load_weights(cfg.init)
        if start.config != cfg.net:
            raise ModelLoadError(
                f"--init {cfg.init} has the network shape {start.config}, the run "
                f"asks for {cfg.net}: give matching --widths / --fc-width"
            )
        net.load_state_dict(start.state_dict())
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: _lr_factor(s, cfg))
    step, losses, prev_wall = 0, [], 0.0
    if resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, map_location="cpu", weights_only=True)
        if ck.get("config") != json.loads(json.dumps(cfg.to_dict())):
            raise ModelLoadError(
                f"checkpoint {ckpt_path} was made with another configuration; "
                f"use a new --workdir or the same options (or --no-resume)"
            )
        load_state_dict_checked(net, ck["model"], str(ckpt_path))
        opt.load_state_dict(ck["opt"])
        sched.load_state_dict(ck["sched"])
        step, losses, prev_wall = int(ck["step"]), list(ck["losses"]), float(ck["wall_s"])
        if log:
            log(f"resumed from {ckpt_path} at step {step}")
    t0 = time.perf_counter()

    def save() -> None:
        tmp = ckpt_path.with_suffix(".tmp")
        torch.save(
            {
                "model": net.state_dict(),
                "opt": opt.state_dict(),
                "sched": sched.state_dict(),
                "step": step,
                "losses": losses,
                "wall_s": prev_wall + time.perf_counter() - t0,
                "config": json.loads(json.dumps(cfg.to_dict())),
            },
            tmp,
        )
        tmp.replace(ckpt_path)

    end = cfg.steps if max_steps_this_run is None else min(cfg.steps, step + max_steps_this_run)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.steps, initial=step, desc=f"canonical3d[{cfg.view}]", mininterval=5.0)
    net.train()
    window: list[float] = []
    while step < end:
        x, y = make_batch(step, cfg, source)
        loss = (net(x) - y).abs().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        step += 1
        window.append(loss.item())
        if len(window) >= log_every or step == end:
            losses.append(float(np.mean(window)))
            window = []
            if bar is not None:
                bar.set_postfix(loss=f"{losses[-1]:.4f}", lr=f"{sched.get_last_lr()[0]:.2e}")
            if log:
                log(f"step {step}/{cfg.steps} loss {losses[-1]:.4f}")
        if bar is not None:
            bar.update(1)
        if step % cfg.ckpt_every == 0 or step == end:
            save()
    if bar is not None:
        bar.close()
    net.eval()
    wall = time.perf_counter() - t0
    return TrainResult(net, losses, step, wall, prev_wall + wall)


def export_weights(
    result: TrainResult, cfg: TrainConfig, out: str | Path, extra: dict | None = None
) -> Path:
    """Write the shipped weights (float16) and a JSON metadata file beside them."""
    meta = {
        "train_config": cfg.to_dict(),
        "steps_done": result.steps_done,
        "train_wall_s": round(result.total_wall_s, 1),
        "final_loss": result.losses[-1] if result.losses else None,
        "loss_history_every_50": [round(v, 5) for v in result.losses],
    }
    meta.update(extra or {})
    path = save_weights(out, result.net, cfg.view, meta)
    side = {k: v for k, v in meta.items() if k != "loss_history_every_50"}
    side["weights"] = path.name
    path.with_suffix(".json").write_text(json.dumps(side, indent=2) + "\n")
    return path


def with_overrides(cfg: TrainConfig, **kw: Any) -> TrainConfig:
    """``replace`` that ignores None values (CLI options left unset)."""
    return replace(cfg, **{k: v for k, v in kw.items() if v is not None})

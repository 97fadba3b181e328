#!/usr/bin/env python3
# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Make the committed sample bag bags/sample/ (deterministic: fixed seed, start time, settings).

    PYTHONPATH=. python bags/make_sample_bag.py            # writes bags/sample (replaces it)
    PYTHONPATH=. python bags/make_sample_bag.py --frames 30 -o /tmp/sample

Two rendered hands (open hand model, ego view), 640x480 at 30 fps, with the ground-truth topics of
`ego2hands synth bag`. The backgrounds are the "flat" procedural kind and the sensor noise is off,
which keeps the zstd-compressed bag small (see docs/synth.md for the size per frame); no
third-party media is included.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SEED = 7
START_TIME_S = 1_700_000_000.0  # 2023-11-14T22:13:20Z
FRAMES = 84


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(HERE.parent))
    from ego2hands_ros.cli.synth_bag import write_synth_bag

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--output", default=str(HERE / "sample"))
    p.add_argument("--frames", type=int, default=FRAMES)
    args = p.parse_args(argv)
    res = write_synth_bag(
        args.output,
        frames=args.frames,
        width=640,
        height=480,
        fps=30.0,
        seed=SEED,
        view="ego",
        start_time_s=START_TIME_S,
        background_kinds=("flat",),
        noise_std=0.0,
        overwrite=True,
        progress=True,
        skin_texture=0.0,
        sleeve_levels=6,
        hand_px=(110.0, 170.0),
    )
    size = sum(f.stat().st_size for f in Path(res.path).rglob("*") if f.is_file())
    print(
        f"wrote {res.path}: {res.frames} frames, {size / 1e6:.2f} MB "
        f"({size / 1e3 / res.frames:.1f} kB/frame)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Make the committed real sample bag bags/holoassist/ from a HoloAssist sample clip.

    PYTHONPATH=. python bags/make_holoassist_bag.py   # from ../shared/footage/holoassist
    PYTHONPATH=. python bags/make_holoassist_bag.py --source CLIP.gif -o /tmp/holoassist

Real egocentric (HoloLens 2 head camera) video of two hands assembling an IKEA frame, from the
HoloAssist dataset (CDLA-Permissive-2.0; the attribution line and the licence text are in bags/).
100 frames of 600x338 at the GIF's 20 fps, stored as sensor_msgs/CompressedImage JPEG (quality 75)
on /camera/image_raw/compressed, with a CameraInfo per frame whose K is an estimate (60 degree
horizontal field of view, principal point at the centre: the clip comes without calibration).
Deterministic: fixed start time, the source's sha256 is checked.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOURCE = HERE.parent.parent / "shared" / "footage" / "holoassist" / "rashult_20.gif"
SOURCE_SHA256 = "da584b14b26f334f4fe14ea753fd3abb70837b91d55175e5765bb551cc45dd57"
START_TIME_S = 1_700_000_000.0  # 2023-11-14T22:13:20Z, as bags/sample
HFOV_DEG = 60.0
QUALITY = 75


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(HERE.parent))
    from ego2hands_ros.bags.video import PackOptions, pack_video

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--source", default=str(SOURCE), help="the HoloAssist GIF (default: rashult_20.gif)"
    )
    p.add_argument("-o", "--output", default=str(HERE / "holoassist"))
    args = p.parse_args(argv)
    src = Path(args.source)
    if not src.is_file():
        print(
            f"error: {src} not found (the HoloAssist clips are in ../shared/footage/holoassist)",
            file=sys.stderr,
        )
        return 1
    digest = hashlib.sha256(src.read_bytes()).hexdigest()
    if args.source == str(SOURCE) and digest != SOURCE_SHA256:
        print(f"error: {src} has sha256 {digest}, expected {SOURCE_SHA256}", file=sys.stderr)
        return 1
    opts = PackOptions(
        compressed="jpeg", quality=QUALITY, start_time_s=START_TIME_S, hfov_deg=HFOV_DEG
    )
    res = pack_video(src, Path(args.output), opts, overwrite=True, progress=False)
    size = sum(f.stat().st_size for f in Path(res.path).rglob("*") if f.is_file())
    print(
        f"wrote {res.path}: {res.frames} frames at {res.fps:g} fps, {size / 1e6:.2f} MB "
        f"({size / 1e3 / res.frames:.1f} kB/frame), fx={res.intrinsics.fx:.1f} (estimated)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

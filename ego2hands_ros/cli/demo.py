# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands demo``: the main job (``make demo``): a bag through the pipeline, recorded, scored.

Plays a bag through the four nodes (separate processes, over DDS), records every output topic
(plus the camera and ground-truth topics, so the output opens in Foxglove on its own), prints a
per-stage summary and the tracking stability figures (hands per frame, side swaps, track ids, wrist
jitter; MediaPipe alone as the baseline) and, when the bag has ground truth, writes an evaluation
report with plots. The default bag is the real egocentric clip ``bags/holoassist`` (JPEG
CompressedImage, so the image nodes run with ``image_transport:=compressed``);
``--bag bags/sample`` plays the synthetic bag with ground truth (``make demo`` runs both).
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

HELP = "play the sample bag through the four nodes, record the outputs, summarise and evaluate"

OUTPUT_TOPICS = (
    "/hands/segmentation",
    "/hands/poses2d",
    "/hands/canonical3d",
    "/hands/tracks",
    "/hands/markers",
    "/hands/annotated",
    "/diagnostics",
)
PASS_TOPICS = (
    "/camera/image_raw",
    "/camera/image_raw/compressed",
    "/camera/camera_info",
    "/hands/gt/segmentation",
    "/hands/gt/poses2d",
    "/hands/gt/canonical3d",
    "/hands/gt/tracks",
)
COMPRESSED_TOPIC = "/camera/image_raw/compressed"


def sample_bag_path(name: str = "holoassist") -> Path:
    """Return a committed bag: 'holoassist' (real footage, default) or 'sample' (synthetic, GT)."""
    here = Path(__file__).resolve().parents[2] / "bags" / name
    if here.is_dir():
        return here
    return Path(sys.prefix) / "share" / "ego2hands_ros" / "bags" / name


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--bag",
        help="input bag (default: the real sample bag bags/holoassist; "
        "bags/sample is the synthetic one with ground truth)",
    )
    p.add_argument("-o", "--out", help="output directory (default out/demo-<time>)")
    p.add_argument("--rate", type=float, default=1.0, help="playback rate factor")
    p.add_argument("--composed", action="store_true", help="run the nodes in one process")
    p.add_argument("--no-eval", action="store_true", help="skip the evaluation report")
    p.add_argument(
        "-p",
        "--param",
        action="append",
        default=[],
        metavar="NODE:NAME:=VALUE",
        help="override a node parameter",
    )


def _diag_summary(bag: Path) -> dict[str, dict[str, str]]:
    from ..bags.reader import BagReader

    last: dict[str, dict[str, str]] = {}
    r = BagReader(bag)
    if "/diagnostics" not in r.topics:
        return last
    for _, msg in r.decoded(["/diagnostics"]):
        for st in msg.status:
            last[st.name] = {kv.key: kv.value for kv in st.values}
    return last


def run(args: argparse.Namespace) -> int:
    from ..bags.reader import BagReader
    from ..core.errors import BagError
    from ..launcher import PipelineOptions, ProcessPipeline, child_env
    from .run_pipeline import _param

    bag = Path(args.bag) if args.bag else sample_bag_path()
    reader = BagReader(bag)
    compressed = COMPRESSED_TOPIC in reader.topics and "/camera/image_raw" not in reader.topics
    image_topic = COMPRESSED_TOPIC if compressed else "/camera/image_raw"
    if image_topic not in reader.topics:
        raise BagError(
            f"{bag} has neither /camera/image_raw nor {COMPRESSED_TOPIC}: nothing to " f"play"
        )
    out = Path(args.out or f"out/demo-{time.strftime('%Y%m%d-%H%M%S')}")
    out.mkdir(parents=True, exist_ok=True)
    params: dict[str, dict[str, str]] = {}
    for text in args.param:
        node, name, value = _param(text)
        params.setdefault(node, {})[name] = value
    opts = PipelineOptions(params=params, image_transport="compressed" if compressed else "raw")
    env = child_env(opts)
    rec_bag = out / "outputs"
    record_topics = [*OUTPUT_TOPICS, *[t for t in PASS_TOPICS if t in reader.topics]]
    print(f"input bag: {bag} ({reader.message_count} messages, {reader.duration_s:.1f} s)")
    print(f"output:    {out}")
    pipe = ProcessPipeline(opts, log_dir=out / "logs", composed=args.composed).start()
    ready = out / ".recorder_ready"
    rec = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ego2hands_ros.cli.main",
            "bag",
            "record",
            "-o",
            str(rec_bag),
            "--overwrite",
            "--ready-file",
            str(ready),
            # ready once the nodes' topics are subscribed; bag-only topics (/hands/gt/*) appear
            # when the player starts, which waits for this recorder to subscribe to them too
            "--ready-topics",
            *OUTPUT_TOPICS,
            image_topic,
            "--",
            *record_topics,
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    t0 = time.monotonic()
    try:
        print("waiting for the nodes to come up ...", flush=True)
        while not ready.exists():
            if time.monotonic() - t0 > 120:
                raise BagError(
                    "the nodes did not come up within 120 s: see the logs in " + str(out / "logs")
                )
            dead = pipe.failed()
            if dead or rec.poll() is not None:
                raise BagError(
                    f"a process exited early: {dead or {'recorder': rec.returncode}}; see "
                    f"{out / 'logs'}"
                )
            time.sleep(0.2)
        print(f"nodes up after {time.monotonic() - t0:.1f} s; playing {bag}", flush=True)
        play = subprocess.run(
            [
                sys.executable,
                "-m",
                "ego2hands_ros.cli.main",
                "bag",
                "play",
                str(bag),
                "--rate",
                str(args.rate),
                "--wait-for-subscribers",
                "30",
                # images: recorder, segmentation, pose2d, manofit (annotated); CameraInfo:
                # recorder, canonical3d (crop rays), manofit
                "--min-subscribers",
                f"{image_topic}:=4",
                "/camera/camera_info:=3",
            ],
            env=env,
            capture_output=True,
            text=True,
        )
        if play.returncode != 0:
            raise BagError(
                "play failed: "
                + (
                    play.stderr.strip().splitlines()[-1]
                    if play.stderr.strip()
                    else str(play.returncode)
                )
            )
        time.sleep(2.0)  # let the last frames through the pipeline
    finally:
        if rec.poll() is None:
            rec.send_signal(signal.SIGINT)
        try:
            rec.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            rec.kill()
        pipe.stop()
        ready.unlink(missing_ok=True)
    recorded = BagReader(rec_bag)
    n_images = reader.topics[image_topic].count
    print(
        "\nper-stage summary (messages out / input frames; node diagnostics at the end of the "
        "run):"
    )
    diags = _diag_summary(rec_bag)
    stage_topics = {
        "segmentation_node": "/hands/segmentation",
        "pose2d_node": "/hands/poses2d",
        "canonical3d_node": "/hands/canonical3d",
        "manofit_node": "/hands/tracks",
    }
    summary = {}
    for node, topic in stage_topics.items():
        n = recorded.topics[topic].count if topic in recorded.topics else 0
        d = diags.get(f"ego2hands/{node}", {})
        summary[node] = {"topic": topic, "messages": n, "input_frames": n_images, **d}
        drops = {k: v for k, v in d.items() if k.startswith("dropped_")}
        print(
            f"  {node:<18} {topic:<20} {n:>4}/{n_images:<4} process p50 "
            f"{d.get('process_ms_p50', '-'):>6} ms"
            f"  drops {drops or 0}"
        )
    from ..core.errors import Ego2HandsError
    from ..evaluation.video import format_report, stability_from_recording

    print("\ntracking stability (hands/tracks as recorded; MediaPipe = hands/segmentation):")
    try:
        stab = stability_from_recording(rec_bag)
        print("\n".join("  " + line for line in format_report(stab).splitlines()))
        summary["stability"] = stab.to_dict()
    except Ego2HandsError as err:
        print(f"  not available: {err}")
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(
        f"\nrecorded outputs: {rec_bag} (open the .mcap in Foxglove: images on /hands/annotated, "
        "markers on /hands/markers)"
    )
    if not args.no_eval and "/hands/gt/tracks" in reader.topics:
        res = subprocess.run(
            [
                sys.executable,
                "-m",
                "ego2hands_ros.cli.main",
                "eval",
                "bag",
                str(bag),
                "--pred",
                str(rec_bag),
                "--out",
                str(out / "report"),
            ],
            env=env,
        )
        if res.returncode != 0:
            print("error: evaluation failed", file=sys.stderr)
            return 1
        print(f"evaluation report: {out / 'report'}")
    elif "/hands/gt/tracks" not in reader.topics:
        print(
            f"\n{bag.name} has no ground truth; the evaluation report comes from the synthetic "
            f"bag: ego2hands demo --bag {sample_bag_path('sample')}  (make demo runs both)"
        )
    return 0

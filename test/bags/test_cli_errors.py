# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Bad input to the bag commands: one clear stderr line, exit 1, no traceback, no half output."""

from __future__ import annotations

from pathlib import Path

import pytest

from .conftest import run_cli


def _unknown_type_bag(path: Path) -> Path:
    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        sid = w.register_schema("nope_msgs/msg/Nothing", "ros2msg", b"int32 x")
        cid = w.register_channel("/nothing", "cdr", sid)
        w.add_message(cid, log_time=1, publish_time=1, data=b"\x00\x01\x00\x00\x05\x00\x00\x00")
        w.finish()
    return path


def _assert_clean_error(res, needle: str) -> None:
    assert res.returncode != 0
    err = res.stderr.strip().splitlines()
    assert err and err[-1].startswith("error: "), res.stderr
    assert needle in res.stderr, res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize("cmd", ["info", "play"])
def test_missing_path(tmp_path: Path, cmd: str) -> None:
    _assert_clean_error(run_cli("bag", cmd, str(tmp_path / "nope")), "does not exist")


def test_dir_without_metadata(tmp_path: Path) -> None:
    _assert_clean_error(run_cli("bag", "info", str(tmp_path)), "no metadata.yaml")


def test_truncated_mcap(tmp_path: Path, small_bag: Path) -> None:
    mcap = next(small_bag.glob("*.mcap"))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(mcap.read_bytes()[:-3000])
    _assert_clean_error(run_cli("bag", "info", str(cut)), "truncated or corrupt")
    _assert_clean_error(run_cli("bag", "play", str(cut)), "truncated or corrupt")


def test_unknown_message_type(tmp_path: Path) -> None:
    bag = _unknown_type_bag(tmp_path / "unknown.mcap")
    info = run_cli("bag", "info", str(bag))
    assert info.returncode == 0 and "nope_msgs/msg/Nothing" in info.stdout
    _assert_clean_error(run_cli("bag", "play", str(bag)), "unknown message type")


def test_undecodable_video(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"\x00" * 4096)
    out = tmp_path / "out"
    _assert_clean_error(run_cli("bag", "from-video", str(bad), "-o", str(out)), "bad.mp4")
    assert not out.exists() and not (tmp_path / "out.partial").exists()


def test_images_dir_errors(tmp_path: Path) -> None:
    (tmp_path / "imgs").mkdir()
    _assert_clean_error(
        run_cli("bag", "from-images", str(tmp_path / "imgs"), "-o", str(tmp_path / "o")),
        "no images",
    )
    (tmp_path / "imgs" / "a.png").write_bytes(b"garbage")
    _assert_clean_error(
        run_cli("bag", "from-images", str(tmp_path / "imgs"), "-o", str(tmp_path / "o")),
        "cannot decode",
    )
    assert not (tmp_path / "o").exists()


def test_from_images_and_video_ok(tmp_path: Path) -> None:
    import cv2
    import numpy as np

    d = tmp_path / "imgs"
    d.mkdir()
    for i in range(4):
        cv2.imwrite(str(d / f"{i:03d}.png"), np.full((40, 60, 3), 40 * i, np.uint8))
    res = run_cli(
        "bag",
        "from-images",
        str(d),
        "-o",
        str(tmp_path / "ib"),
        "--fps",
        "10",
        "--start-time",
        "5",
        "--quiet",
    )
    assert res.returncode == 0, res.stderr
    assert "estimated" in res.stdout  # the K estimate is stated
    from ego2hands_ros.bags import BagReader

    r = BagReader(tmp_path / "ib")
    assert r.topics["/camera/image_raw"].count == 4 and abs(r.duration_s - 0.3) < 1e-6
    # a video, written here, at its own frame rate
    vid = tmp_path / "v.avi"
    vw = cv2.VideoWriter(str(vid), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (64, 48))
    for i in range(6):
        vw.write(np.full((48, 64, 3), 30 * i, np.uint8))
    vw.release()
    res = run_cli(
        "bag", "from-video", str(vid), "-o", str(tmp_path / "vb"), "--fx", "80", "--quiet"
    )
    assert res.returncode == 0, res.stderr
    r = BagReader(tmp_path / "vb")
    assert r.topics["/camera/image_raw"].count == 6 and abs(r.duration_s - 0.25) < 1e-6
    assert "fx=80.00" in res.stdout


@pytest.mark.parametrize(
    "args, option",
    [
        (["bag", "play", "{bag}", "--rate", "nan"], "--rate"),
        (["bag", "play", "{bag}", "--rate", "inf"], "--rate"),
        (["bench", "soak", "--minutes", "nan"], "--minutes"),
        (["eval", "video", "{bag}", "--hfov=-inf"], "--hfov"),
    ],
)
def test_non_finite_numbers_are_refused(small_bag: Path, args: list[str], option: str) -> None:
    """Refuse NaN (it passes every ``x <= 0`` check) and infinity for every option."""
    res = run_cli(*[a.format(bag=small_bag) for a in args])
    _assert_clean_error(res, f"{option} must be finite (not NaN or infinity)")
    assert res.returncode == 1

# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The annotation tool's server (Flask test client): the actions, bad inputs, bag and conversions.

Sliders within the joint limits, forward, fit, save, resuming, the bad inputs (undecodable image,
fit without joints, unwritable folder), bag and conversion sources.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from ego2hands_ros.annotate.app import create_app
from ego2hands_ros.annotate.session import default_hand, open_session
from ego2hands_ros.core.handmodel.limits import FREE_AXES_NP, POSE_LOWER_NP, POSE_UPPER_NP


@pytest.fixture()
def images(tmp_path: Path) -> Path:
    import cv2

    src = tmp_path / "imgs"
    src.mkdir()
    cv2.imwrite(str(src / "one.png"), np.full((120, 160, 3), 100, np.uint8))
    (src / "two.jpg").write_bytes(b"\xff\xd8 truncated")
    return src


def _client(src, out):
    return create_app(open_session(src, out)).test_client()


def test_sliders_cover_every_free_axis_within_the_limits(images: Path, tmp_path: Path) -> None:
    info = _client(images, tmp_path / "o").get("/api/info").get_json()
    pose = [s for s in info["sliders"] if s["param"] == "pose"]
    assert len(pose) == int(FREE_AXES_NP.sum())
    for s in pose:
        assert s["min"] == POSE_LOWER_NP[s["index"]] and s["max"] == POSE_UPPER_NP[s["index"]]
    assert {s["param"] for s in info["sliders"]} == {"pose", "global_orient", "transl"}
    assert info["count"] == 2 and len(info["joints"]) == 21


def test_forward_fit_save_and_resume(images: Path, tmp_path: Path) -> None:
    out = tmp_path / "o"
    c = _client(images, out)
    h = default_hand("right")
    fw = c.post("/api/forward/0", json={"side": "right", **h}).get_json()
    uv = np.array(fw["joints_2d"], float)
    assert uv.shape == (21, 2) and np.all(np.isfinite(uv))
    # fit to the model's own projection moved by 5 px: the fit follows the placed joints
    target = uv + [5.0, 0.0]
    kp = [target[k].tolist() if k in (0, 4, 8, 12, 16, 20, 9) else None for k in range(21)]
    r = c.post("/api/fit/0", json={"side": "right", "params": h, "keypoints_2d": kp})
    assert r.status_code == 200, r.get_json()
    fit = r.get_json()
    got = np.array(fit["joints_2d"], float)
    assert (
        np.median(
            np.linalg.norm(
                got[[0, 4, 8, 12, 16, 20, 9]] - target[[0, 4, 8, 12, 16, 20, 9]], axis=1
            )
        )
        < 1.5
    )
    hands = {
        "right": {
            **h,
            **{k: fit[k] for k in ("pose", "global_orient", "transl")},
            "present": True,
            "keypoints_2d": kp,
        },
        "left": default_hand("left"),
    }
    r = c.post("/api/save/0", json={"hands": hands, "verdict": "accepted"})
    assert r.status_code == 200, r.get_json()
    doc = json.loads((out / "one.json").read_text())
    assert doc["verdict"] == "accepted" and doc["hands"]["right"]["keypoints_2d"][0] == kp[0]
    assert len(doc["hands"]["right"]["joints_3d"]) == 21
    # a new session on the same folder loads the saved work
    st = _client(images, out).get("/api/item/0").get_json()
    assert st["saved"] and st["verdict"] == "accepted"
    assert np.allclose(st["hands"]["right"]["pose"], fit["pose"])


def test_bad_requests_give_clear_errors(images: Path, tmp_path: Path) -> None:
    c = _client(images, tmp_path / "o")
    r = c.get("/api/image/1")
    assert r.status_code == 422 and "does not decode" in r.get_json()["error"]
    assert "does not decode" in c.get("/api/item/1").get_json()["image_error"]
    r = c.post(
        "/api/fit/0",
        json={"side": "right", "params": default_hand("right"), "keypoints_2d": [None] * 21},
    )
    assert r.status_code == 400 and "at least one" in r.get_json()["error"]
    r = c.post("/api/forward/0", json={"side": "middle", **default_hand("right")})
    assert r.status_code == 400 and "side" in r.get_json()["error"]
    r = c.post("/api/save/0", json={"hands": {"right": {"pose": [0.0] * 44}}})
    assert r.status_code == 400 and "pose" in r.get_json()["error"]
    assert c.get("/api/item/9").status_code == 400


def _hands():
    h = default_hand("right")
    h["present"] = True
    return {"right": h, "left": default_hand("left")}


def test_save_into_a_folder_that_cannot_be_written_keeps_everything(
    images: Path, tmp_path: Path
) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    c = _client(images, blocker / "out")
    r = c.post("/api/save/0", json={"hands": _hands()})
    assert r.status_code == 409
    assert (
        "cannot create output folder" in r.get_json()["error"]
        and "kept in this page" in r.get_json()["error"]
    )
    assert blocker.read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_save_into_a_read_only_folder(images: Path, tmp_path: Path) -> None:
    out = tmp_path / "ro"
    c = _client(images, out)
    assert c.post("/api/save/0", json={"hands": _hands()}).status_code == 200
    before = (out / "one.json").read_text()
    out.chmod(0o555)
    try:
        r = c.post("/api/save/0", json={"hands": _hands(), "verdict": "rejected"})
        assert r.status_code == 409 and "not writable" in r.get_json()["error"]
        assert (out / "one.json").read_text() == before  # the earlier save is intact
    finally:
        out.chmod(0o755)


def test_bag_source_uses_camera_info(small_bag: Path, tmp_path: Path) -> None:
    s = open_session(small_bag, tmp_path / "o", every=5)
    assert len(s.items) == 2
    st = s.state(1)
    assert st["width"] == 64 and st["K"][0][0] == 50.0 and st["image_error"] is None


def test_conversion_source_loads_fits_and_records_manual_verdicts(tmp_path: Path) -> None:
    from ego2hands_ros.distributed import EngineConfig
    from ego2hands_ros.evaluation import conversion as cv

    from test_conversion import _coco

    conv = tmp_path / "conv"
    cv.convert(cv.load_coco(_coco(tmp_path)), conv, engine=EngineConfig(workers=0), progress=False)
    s = open_session(conv)
    assert s.kind == "conversion" and s.out_dir == conv / "manual"
    i = [it.key for it in s.items].index("10")
    st = s.state(i)
    assert st["auto_verdict"] == "accepted" and st["hands"]["right"]["present"]
    assert np.all(np.isfinite(np.array(st["hands"]["right"]["joints_2d"], float)))
    s.save(i, {"hands": st["hands"], "verdict": "rejected"})
    v = json.loads((conv / "manual" / "verdicts.json").read_text())
    assert v["10"] == {"auto": "accepted", "reasons": [], "manual": "rejected"}
    assert open_session(conv).state(i)["verdict"] == "rejected"


def test_busy_port_is_one_error_line(
    images: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import socket

    from ego2hands_ros.cli.main import main

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        argv = ["annotate", str(images), "--out", str(tmp_path / "o"), "--port", str(port)]
        assert main(argv) == 1
    err = capsys.readouterr().err
    assert "error: cannot listen on 127.0.0.1" in err and "--port" in err


def test_estimate_starts_from_the_pipeline_on_a_real_hand(
    shared_dir: Path, tmp_path: Path
) -> None:
    """Start from MediaPipe + stage 3 + ManoFit on a real photo (ge2019_dev, linked in place)."""
    data = shared_dir / "realdata3d" / "ge2019_dev"
    if not data.is_dir():
        pytest.skip(f"{data} is absent")
    hand = json.loads((data / "annotations.json").read_text())["hands"][0]
    src = tmp_path / "imgs"
    src.mkdir()
    (src / "hand.jpg").symlink_to(data / hand["file_name"])
    (src / "camera.json").write_text(json.dumps({"K": hand["K"]}))
    s = open_session(src, tmp_path / "o")
    res = s.estimate(0)
    assert "left" in res["hands"], res["message"]
    left = res["hands"]["left"]
    p = np.array(hand["joints_3d_m"]) @ np.array(hand["K"]).T
    uv = p[:, :2] / p[:, 2:]
    assert np.median(np.linalg.norm(np.array(left["keypoints_2d"]) - uv, axis=1)) < 8.0
    assert np.median(np.linalg.norm(np.array(left["joints_2d"], float) - uv, axis=1)) < 12.0


def test_save_on_a_filesystem_that_refuses_the_write(
    images: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A read-only folder as root meets it (EROFS from the write itself): 409, old file intact."""
    import errno
    import tempfile

    out = tmp_path / "o"
    c = _client(images, out)
    assert c.post("/api/save/0", json={"hands": _hands()}).status_code == 200
    before = (out / "one.json").read_text()

    def refuse(*a, **k):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    r = c.post("/api/save/0", json={"hands": _hands(), "verdict": "rejected"})
    assert r.status_code == 409
    msg = r.get_json()["error"]
    assert "Read-only file system" in msg and "kept in this page" in msg
    assert (out / "one.json").read_text() == before
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]

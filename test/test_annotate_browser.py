# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""End to end in a real headless Chromium (Selenium + Debian's chromium/chromium-driver).

Open the page, place joints by clicking, drag one, move a slider, fit, save, and check the saved
file; then reopen.

Skips cleanly where chromium, chromedriver or selenium are absent (``make setup-browser`` installs
them).
"""

from __future__ import annotations

import json
import shutil
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import numpy as np
import pytest

if TYPE_CHECKING:
    from selenium.webdriver.remote.webdriver import WebDriver

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        CHROMIUM is None or DRIVER is None,
        reason="chromium + chromedriver absent (make setup-browser, or apt-get install chromium "
        "chromium-driver)",
    ),
]


def _hand_image(path: Path, uv: np.ndarray, size=(320, 240)) -> None:
    """Draw a plain image with a skin-coloured skeleton where the hand is."""
    import cv2

    from ego2hands_ros.core.joints import BONES

    img = np.full((size[1], size[0], 3), 90, np.uint8)
    for a, b in BONES:
        cv2.line(
            img, tuple(int(v) for v in uv[a]), tuple(int(v) for v in uv[b]), (120, 160, 210), 6
        )
    cv2.imwrite(str(path), img)


@pytest.fixture()
def served(tmp_path: Path) -> Iterator[tuple[str, Path, np.ndarray]]:
    from ego2hands_ros.annotate.app import serve
    from ego2hands_ros.annotate.session import DEFAULT_ORIENT, open_session
    from ego2hands_ros.core.handmodel import default_hand_model
    from ego2hands_ros.core.types import CameraIntrinsics

    import torch

    # the hand to annotate: the default model, slightly posed, seen by the tool's default camera
    intr = CameraIntrinsics.estimate(320, 240, 60.0)
    pose = np.zeros(45)
    pose[2], pose[11] = 0.4, 0.3  # index MCP and middle MCP flexion
    with torch.no_grad():
        j = (
            default_hand_model()(
                torch.zeros(1, 10),
                torch.tensor(pose[None], dtype=torch.float32),
                torch.tensor([DEFAULT_ORIENT], dtype=torch.float32),
                torch.tensor([[0.02, 0.03, 0.45]], dtype=torch.float32),
            )
            .joints[0]
            .numpy()
        )
    uv = intr.project(j.astype(float))
    src = tmp_path / "images"
    src.mkdir()
    _hand_image(src / "a_hand.png", uv)
    _hand_image(src / "b_hand.png", uv + 10)
    (src / "c_broken.png").write_bytes(b"not an image")
    out = tmp_path / "out"
    session = open_session(src, out)
    box: dict = {}
    t = threading.Thread(
        target=serve,
        args=(session, "127.0.0.1", 0, lambda u, s: box.update(url=u, server=s)),
        daemon=True,
    )
    t.start()
    for _ in range(200):
        if "url" in box:
            break
        time.sleep(0.02)
    yield box["url"], out, uv
    box["server"].shutdown()
    t.join(5)


@pytest.fixture()
def browser() -> Iterator[WebDriver]:
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1500,1000",
    ):
        opts.add_argument(a)
    d = webdriver.Chrome(service=Service(DRIVER), options=opts)
    yield d
    d.quit()


def _wait(fn, timeout=30.0, what="condition"):
    t0 = time.time()
    while time.time() - t0 < timeout:
        v = fn()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _click_image(d, canvas, u: float, v: float, scale: float) -> None:
    from selenium.webdriver.common.action_chains import ActionChains

    w, h = canvas.size["width"], canvas.size["height"]
    ActionChains(d).move_to_element_with_offset(
        canvas, u * scale - w / 2, v * scale - h / 2
    ).click().perform()


def test_place_drag_slider_fit_save_reopen(
    served: tuple[str, Path, np.ndarray], browser: WebDriver
) -> None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import Select

    url, out, uv = served
    d = browser
    d.get(url)
    _wait(lambda: d.execute_script("return document.body.dataset.ready") == "1", what="page ready")
    status = lambda: d.find_element(By.ID, "status").text  # noqa: E731
    canvas = d.find_element(By.ID, "view")
    scale = d.execute_script("return ui.view.scale")
    assert scale == pytest.approx(min(800 / 320, 600 / 240))
    # place the wrist and the five fingertips plus the MCPs (the paper: wrist + tips, then fit)
    joints = [0, 4, 8, 12, 16, 20, 5, 9, 13, 17]
    for k in joints:
        Select(d.find_element(By.ID, "joint")).select_by_value(str(k))
        _click_image(d, canvas, uv[k, 0], uv[k, 1], scale)
    placed = d.execute_script("return ui.state.hands.right.keypoints_2d")
    for k in joints:
        assert np.allclose(placed[k], uv[k], atol=1.0), (k, placed[k], uv[k])
    assert placed[1] is None
    # the thumb CMC in the magnified crop: the click maps back to image pixels through the zoom
    Select(d.find_element(By.ID, "joint")).select_by_value("1")
    zoom = d.find_element(By.ID, "zoom")
    z = d.execute_script("return ui.zoom")
    zw, zh = zoom.size["width"], zoom.size["height"]
    ActionChains(d).move_to_element_with_offset(
        zoom,
        (uv[1, 0] - z["x0"]) * z["scale"] - zw / 2,
        (uv[1, 1] - z["y0"]) * z["scale"] - zh / 2,
    ).click().perform()
    got = d.execute_script("return ui.state.hands.right.keypoints_2d[1]")
    assert np.allclose(got, uv[1], atol=1.0 + 1.0 / z["scale"]), (got, uv[1])
    joints = [1] + joints
    # drag the ring tip 6 px to the right and back onto its place
    w, h = canvas.size["width"], canvas.size["height"]
    start = (uv[16, 0] * scale - w / 2, uv[16, 1] * scale - h / 2)
    ActionChains(d).move_to_element_with_offset(canvas, *start).click_and_hold().move_by_offset(
        15, 0
    ).release().perform()
    moved = d.execute_script("return ui.state.hands.right.keypoints_2d[16]")
    assert moved[0] == pytest.approx(uv[16, 0] + 15 / scale, abs=1.0)
    ActionChains(d).move_to_element_with_offset(
        canvas, start[0] + 15, start[1]
    ).click_and_hold().move_by_offset(-15, 0).release().perform()
    assert np.allclose(
        d.execute_script("return ui.state.hands.right.keypoints_2d[16]"), uv[16], atol=1.0
    )
    # move the translation-z slider by clicking on it: the model's drawing must follow
    before = d.execute_script("return JSON.stringify(ui.state.hands.right.joints_2d || null)")
    slider = d.find_element(By.ID, "slider-transl-2")
    ActionChains(d).move_to_element_with_offset(
        slider, -slider.size["width"] // 2 + 3, 0
    ).click().perform()
    z = d.execute_script("return ui.state.hands.right.transl[2]")
    assert 0.1 <= z < 0.3, z
    _wait(
        lambda: d.execute_script("return JSON.stringify(ui.state.hands.right.joints_2d || null)")
        != before,
        what="the model redrawn after the slider",
    )
    # put the depth back near the truth (fitting from 2D alone cannot find depth: the user sets it)
    d.execute_script(
        "const s = document.getElementById('slider-transl-2'); s.value = 0.45;"
        "s.dispatchEvent(new Event('input'))"
    )
    d.find_element(By.ID, "fit").click()
    _wait(lambda: "fitted" in status() or "error" in status(), what="the fit")
    assert "fitted" in status(), status()
    fitted = np.array(d.execute_script("return ui.state.hands.right.joints_2d"), float)
    err = np.linalg.norm(fitted[joints] - uv[joints], axis=1)
    assert np.median(err) < 4.0, err
    d.find_element(By.CSS_SELECTOR, "body").send_keys("a")  # accept (keyboard shortcut)
    d.find_element(By.CSS_SELECTOR, "body").send_keys("s")  # save (keyboard shortcut)
    _wait(lambda: status().startswith(("saved", "error")), what="the save")
    assert status().startswith("saved"), status()
    saved = json.loads((out / "a_hand.json").read_text())
    right = saved["hands"]["right"]
    assert right["present"] and saved["verdict"] == "accepted"
    assert (
        len(right["pose"]) == 45 and len(right["global_orient"]) == 3 and len(right["transl"]) == 3
    )
    assert np.allclose(np.array(right["keypoints_2d"][0]), uv[0], atol=1.0)
    j3 = np.array(right["joints_3d"], float)
    assert j3.shape == (21, 3) and np.all(j3[:, 2] > 0)
    assert (
        np.median(np.linalg.norm(np.array(right["joints_2d"], float)[joints] - uv[joints], axis=1))
        < 4.0
    )
    assert not saved["hands"]["left"]["present"]
    # next image, then the broken one (an error on the page, no crash), then back: the saved work
    # reloads
    d.find_element(By.CSS_SELECTOR, "body").send_keys(Keys.ARROW_RIGHT)
    _wait(lambda: d.execute_script("return ui.index") == 1, what="image 2")
    d.find_element(By.ID, "next").click()
    _wait(lambda: d.execute_script("return ui.index") == 2, what="image 3")
    _wait(lambda: "image error" in status(), what="the decode error")
    assert "does not decode" in status()
    d.find_element(By.CSS_SELECTOR, "body").send_keys(Keys.ARROW_LEFT)
    d.find_element(By.CSS_SELECTOR, "body").send_keys(Keys.ARROW_LEFT)
    _wait(
        lambda: d.execute_script("return ui.index") == 0
        and "(saved)" in d.find_element(By.ID, "label").text,
        what="the saved annotation reloaded",
    )
    again = d.execute_script("return ui.state.hands.right")
    assert np.allclose(again["pose"], right["pose"], atol=1e-6)
    assert (
        d.execute_script("return document.querySelector('input[name=verdict]:checked').value")
        == "accepted"
    )

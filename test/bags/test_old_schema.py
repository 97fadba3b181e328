# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Bags recorded with an older definition of a project message still read and play.

HandDetection and HandKeypoints2D gained ``landmark_depth``; a bag from before carries the older
definition in its MCAP schema. The reader decodes such topics with the bag's own definition and
upgrades them (new fields empty); ``current_cdr`` re-encodes them for ``play``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ego2hands_ros import msgconv
from ego2hands_ros.bags import BagReader, BagWriter, get_typestore
from ego2hands_ros.bags.typestore import store_for_schema
from ego2hands_ros.core.errors import BagError
from ego2hands_ros.core.types import HandSide

SEG = "ego2hands_msgs/msg/HandSegmentation"
REPO = Path(__file__).resolve().parents[2]


def _older_store():
    """Return a typestore whose HandDetection is today's without ``landmark_depth``."""
    text, _ = get_typestore().generate_msgdef(SEG)
    old = "\n".join(line for line in text.splitlines() if "landmark_depth" not in line)
    assert old != text
    store = store_for_schema(SEG, old)
    assert store is not get_typestore()
    return store


def _old_bag(path: Path) -> Path:
    store = _older_store()
    f = msgconv.RosbagsFactory(store)
    hdr = msgconv.header(f, 7, "cam")
    det = f.cls("ego2hands_msgs/msg/HandDetection")(
        side=2,
        score=0.8,
        box=np.array([10.0, 20.0, 110.0, 140.0], np.float32),
        mask_label=0,
        landmarks=np.random.default_rng(0).uniform(10, 100, 42).astype(np.float32),
        landmark_confidence=np.full(21, 0.8, np.float32),
        world_landmarks=np.zeros(0, np.float32),
    )
    empty = msgconv.empty_image(f, hdr)
    msg = f.cls(SEG)(header=hdr, mask=empty, energy=empty, hands=[det])
    with BagWriter(path, typestore=store) as w:
        w.add_topic("/hands/segmentation", SEG)
        w.write("/hands/segmentation", 7, msg)
    return path


def test_an_older_definition_is_decoded_with_the_bags_own_and_upgraded(tmp_path: Path) -> None:
    bag = _old_bag(tmp_path / "old")
    r = BagReader(bag)
    assert "landmark_depth" not in r.topics["/hands/segmentation"].msgdef
    ((raw, msg),) = list(r.decoded())
    assert type(msg) is get_typestore().types[SEG]
    (det,) = msgconv.segmentation_from_msg(msg, with_masks=False)
    assert det.landmark_depth is None and det.side == HandSide.RIGHT
    assert np.allclose(det.box, [10.0, 20.0, 110.0, 140.0])
    assert det.keypoints is not None and det.keypoints.shape == (21, 2)
    # what play publishes: today's encoding, which today's decoder reads (the raw bytes do not)
    data = r.current_cdr(raw)
    assert data != raw.data
    again = get_typestore().deserialize_cdr(data, SEG)
    assert len(again.hands) == 1 and len(again.hands[0].landmark_depth) == 0
    assert np.array_equal(again.hands[0].landmarks, msg.hands[0].landmarks)


def test_todays_definition_and_other_types_pass_untouched(tmp_path: Path) -> None:
    r = BagReader(REPO / "bags" / "sample")
    raw = next(r.messages(["/camera/image_raw"]))
    assert r.current_cdr(raw) is raw.data
    assert r.store_for("/camera/image_raw") is get_typestore()
    # the committed sample bag was recorded before landmark_depth: it still decodes
    n = sum(1 for _ in r.decoded(["/hands/gt/segmentation", "/hands/gt/poses2d"]))
    assert n > 0


def test_an_unparsable_definition_is_a_bag_error() -> None:
    with pytest.raises(BagError, match="does not parse"):
        store_for_schema(SEG, "int32[ a")

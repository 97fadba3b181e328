# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Damaged bags: the fuzzer's own classification, the bugs it found, and a small fuzz run.

Every outcome of the run is a result or one clean error line.
"""

from __future__ import annotations

import json
import random
import shutil
import sys
from pathlib import Path
from typing import Callable

import pytest

from ego2hands_ros.bench import fuzz
from ego2hands_ros.core.errors import BagError

from .conftest import run_cli

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "bags" / "sample"


@pytest.fixture()
def cli_main(monkeypatch: pytest.MonkeyPatch) -> Callable[[Callable[[list[str]], int]], None]:
    """Replace the CLI's main() with a stand-in whose behaviour the test sets."""
    import ego2hands_ros.cli.main as m

    def use(fn) -> None:
        monkeypatch.setattr(m, "main", fn)

    return use


def test_classification(cli_main: Callable[[Callable[[list[str]], int]], None]) -> None:
    def clean(argv):
        print("error: bad bag", file=sys.stderr)
        return 1

    def two_lines(argv):
        print("error: one\nerror: two", file=sys.stderr)
        return 1

    def raises(argv):
        raise RuntimeError("escaped")

    def segv_like(argv):
        return -11

    cli_main(clean)
    assert fuzz._cli_case([]) == ("error", "error: bad bag")
    cli_main(two_lines)
    assert fuzz._cli_case([])[0] == "crash"
    cli_main(raises)
    status, text = fuzz._cli_case([])
    assert status == "crash" and "RuntimeError: escaped" in text
    cli_main(segv_like)
    assert fuzz._cli_case([])[0] == "crash"
    cli_main(lambda argv: 0)
    assert fuzz._cli_case([]) == ("ok", "")


@pytest.fixture()
def bag_copy(tmp_path: Path, small_bag: Path) -> Path:
    out = tmp_path / "copy"
    shutil.copytree(small_bag, out)
    return out


@pytest.mark.parametrize(
    "text",
    [
        "[]",
        "rosbag2_bagfile_information: &a [*a]",
        "42",
        "rosbag2_bagfile_information: {storage_identifier: mcap, " "relative_file_paths: 7}",
        "rosbag2_bagfile_information: {storage_identifier: mcap, "
        "relative_file_paths: [../../etc/passwd]}",
        "\x00\x01garbage",
    ],
)
def test_bad_metadata_is_a_bag_error(bag_copy: Path, text: str) -> None:
    from ego2hands_ros.bags import BagReader

    (bag_copy / "metadata.yaml").write_text(text)
    with pytest.raises(BagError, match="metadata|relative_file_paths|storage"):
        BagReader(bag_copy)


def test_corrupt_cdr_is_a_bag_error(bag_copy: Path) -> None:
    """The bug the issue reported: rosbags' SerdeError on a damaged message escaped the CLI."""
    from ego2hands_ros.bags import BagReader

    f = fuzz._mcap_of(bag_copy)
    schemas, channels, messages = fuzz._read_mcap(f)
    cid, log, pub, data = messages[1]  # a CameraInfo: cut inside its arrays
    messages[1] = (cid, log, pub, data[:40])
    fuzz._write_mcap(f, schemas, channels, messages)
    with pytest.raises(BagError, match="is not a valid sensor_msgs/msg/CameraInfo"):
        list(BagReader(bag_copy).decoded())


def test_eval_rejects_a_topic_of_the_wrong_type(tmp_path: Path) -> None:
    if not SAMPLE.is_dir():
        pytest.skip("bags/sample is absent")
    base = fuzz.make_base(SAMPLE, tmp_path / "base")
    f = fuzz._mcap_of(base)
    schemas, channels, messages = fuzz._read_mcap(f)
    seg = next(s for s in schemas.values() if s.name.endswith("HandSegmentation"))

    def swap(cid, c, w, sid_map):
        if c.topic != "/hands/gt/tracks":
            return None, None
        return w.register_schema(seg.name, seg.encoding, seg.data), None

    fuzz._write_mcap(f, schemas, channels, messages, swap)
    res = run_cli("eval", "bag", str(base), "--json", "--no-progress")
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("error: ")
    assert "/hands/gt/tracks has type 'ego2hands_msgs/msg/HandSegmentation'" in res.stderr


@pytest.mark.parametrize("mutation", fuzz.MUTATIONS)
def test_mutations_change_the_bag(bag_copy: Path, tmp_path: Path, mutation: str) -> None:
    out = tmp_path / "m" / "copy"
    out.parent.mkdir()
    detail = fuzz.mutate(bag_copy, out, mutation, random.Random(3))
    assert detail
    before = {p.name: p.read_bytes() for p in bag_copy.iterdir()}
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert before != after, f"{mutation} left the bag unchanged"


@pytest.mark.slow
@pytest.mark.ros
def test_small_fuzz_run() -> None:
    """Two cases per mutation (one per base) through the four targets, as `bench fuzz` does."""
    if not SAMPLE.is_dir():
        pytest.skip("bags/sample is absent")
    n = 2 * len(fuzz.MUTATIONS)
    res = run_cli("bench", "fuzz", "--n", str(n), "--seed", "5", "--json", timeout=600)
    assert "Traceback" not in res.stderr, res.stderr
    s = json.loads(res.stdout)
    assert s["cases"] == n
    assert s["crashes"] == 0 and s["hangs"] == 0, s["failures"]
    assert res.returncode == 0
    # the mutations reach every outcome: some bags still read, some are refused cleanly
    for t in fuzz.TARGETS:
        assert s["by_target"][t]["ok"] + s["by_target"][t]["error"] == n
    assert sum(c["error"] for c in s["by_target"].values()) > 0

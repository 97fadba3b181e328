# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The Fast DDS profile file and the environment helper (no ROS processes)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.transport import OPT_OUT_ENV, PROFILE_ENV_VARS, fastdds_profile_path, ros_env

NS = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_profile_is_found_in_the_source_tree() -> None:
    p = fastdds_profile_path()
    assert p == Path(__file__).resolve().parents[1] / "config" / "fastdds.xml"


def test_profile_parses_and_has_large_shm_plus_loopback_udp() -> None:
    root = ET.parse(fastdds_profile_path()).getroot()
    descs = {
        d.findtext("d:transport_id", namespaces=NS): d
        for d in root.iterfind(".//d:transport_descriptor", NS)
    }
    shm = [d for d in descs.values() if d.findtext("d:type", namespaces=NS) == "SHM"]
    udp = [d for d in descs.values() if d.findtext("d:type", namespaces=NS) == "UDPv4"]
    assert len(shm) == 1 and len(udp) == 1
    seg = int(shm[0].findtext("d:segment_size", namespaces=NS))
    assert seg >= 16 * 1024 * 1024 > 800 * 448 * 3 * 10  # ten 800x448 rgb8 frames in flight
    allow = [a.text for a in udp[0].iterfind("d:interfaceWhiteList/d:address", NS)]
    assert allow == ["127.0.0.1"]
    parts = root.findall(".//d:participant", NS)
    assert len(parts) == 1 and parts[0].get("is_default_profile") == "true"
    rtps = parts[0].find("d:rtps", NS)
    assert rtps.findtext("d:useBuiltinTransports", namespaces=NS) == "false"
    used = [t.text for t in rtps.iterfind("d:userTransports/d:transport_id", NS)]
    assert sorted(used) == sorted(descs)


def test_ros_env_sets_both_variables_and_domain() -> None:
    env = ros_env(base={"PATH": "/bin"}, domain_id=42)
    for var in PROFILE_ENV_VARS:
        assert env[var] == str(fastdds_profile_path())
    assert env["ROS_DOMAIN_ID"] == "42" and env["PATH"] == "/bin"


def test_ros_env_keeps_a_user_profile_unless_forced() -> None:
    base = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/home/u/mine.xml"}
    assert all(ros_env(base=base)[v] == "/home/u/mine.xml" for v in PROFILE_ENV_VARS)
    assert all(
        ros_env(base=base, force=True)[v] == str(fastdds_profile_path()) for v in PROFILE_ENV_VARS
    )


def test_ros_env_opt_out_and_disable() -> None:
    opted = ros_env(base={OPT_OUT_ENV: "0"})
    assert not any(v in opted for v in PROFILE_ENV_VARS)
    assert ros_env(base={OPT_OUT_ENV: "off"}, force=True)[PROFILE_ENV_VARS[0]] == str(
        fastdds_profile_path()
    )
    ours = ros_env(use_profile=False, base=ros_env())
    assert not any(v in ours for v in PROFILE_ENV_VARS) and "SKIP_DEFAULT_XML_FILE" not in ours
    user = dict.fromkeys(PROFILE_ENV_VARS, "/x.xml")
    assert ros_env(use_profile=False, base=user)[PROFILE_ENV_VARS[0]] == "/x.xml"
    off = ros_env(use_profile=False, base=user, force=True)
    assert not any(v in off for v in PROFILE_ENV_VARS) and off["SKIP_DEFAULT_XML_FILE"] == "1"


def test_ros_env_rejects_bad_domain() -> None:
    with pytest.raises(InputError, match="domain id 300"):
        ros_env(domain_id=300)


def test_bench_cli_rejects_bad_arguments(capsys: pytest.CaptureFixture) -> None:
    from ego2hands_ros.cli.main import main

    assert main(["bench", "transport", "--frames", "0"]) == 1
    assert "error: --frames must be >= 1, got 0" in capsys.readouterr().err

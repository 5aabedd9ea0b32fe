"""The shared argument checks accept what real deployments use (and only that)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from visswarm_fly.arguments import (
    fresh_run_dir,
    mavsdk_url,
    number,
    output_dir,
    output_file,
    run_dir_name,
    zenoh_endpoint,
)
from visswarm_fly.errors import InputError


@pytest.mark.parametrize("endpoint", [
    "tcp/127.0.0.1:7447", "tcp/[::1]:7447", "udp/10.0.0.11:7447", "tls/localhost:7447",
    "quic/drone-3.local:7447", "tcp/127.0.0.1:7447#iface=lo", "tls/host:7447?prio=1",
    "unixsock-stream//tmp/zenoh.sock", "ws/127.0.0.1:8000",
])
def test_real_zenoh_endpoints_are_accepted(endpoint: str) -> None:
    assert zenoh_endpoint(endpoint) == endpoint


@pytest.mark.parametrize("endpoint", [
    "garbage", "tcp/127.0.0.1:99999", "tcp/127.0.0.1:0", "tcp/127.0.0.1", "tcp/:7447",
    "http/127.0.0.1:80", "", "tcp/", "tcp/a b:1",
])
def test_bad_zenoh_endpoints_are_refused(endpoint: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError):
        zenoh_endpoint(endpoint)


@pytest.mark.parametrize("url", [
    "udpin://0.0.0.0:14540", "udp://:14540", "udpout://127.0.0.1:14580", "tcpout://10.0.0.2:5760",
    "tcpin://0.0.0.0:5760", "serial:///dev/ttyUSB0:57600", "serial:///dev/ttyACM0",
])
def test_real_mavsdk_urls_are_accepted(url: str) -> None:
    assert mavsdk_url(url) == url


@pytest.mark.parametrize("url", [
    "bogus://x", "udpin://0.0.0.0:99999", "udpin://0.0.0.0", "udpin:0.0.0.0:14540", "",
    "serial://", "udpin://0.0.0.0:x",
])
def test_bad_mavsdk_urls_are_refused(url: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError):
        mavsdk_url(url)


def test_numbers_are_finite_and_bounded() -> None:
    parse = number(0.0, 10.0)
    assert parse("2.5") == 2.5 and parse("0") == 0.0
    for text in ("nan", "inf", "-1", "11", "x", "1e308"):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(text)
    with pytest.raises(argparse.ArgumentTypeError):
        number(above=0.0)("0")


def test_paths(tmp_path: Path) -> None:
    assert output_dir(tmp_path / "a" / "b", "--out").is_dir()
    (tmp_path / "a" / "b" / "summary.json").write_text("{}")
    with pytest.raises(InputError, match="--force"):
        output_dir(tmp_path / "a" / "b", "--out")
    assert output_dir(tmp_path / "a" / "b", "--out", force=True).is_dir()
    for bad in ("", "a\0b", str(tmp_path / "a" / "b" / "summary.json"), "/proc/x/y"):
        with pytest.raises(InputError):
            output_dir(bad, "--out")
    with pytest.raises(InputError, match="is a directory"):
        output_file(tmp_path, "--out")
    assert output_file(tmp_path / "x.png", "--out") == tmp_path / "x.png"
    assert run_dir_name("../../etc/passwd") == "etc_passwd"
    assert run_dir_name("\0\0") == "mission" and run_dir_name("shared-goal") == "shared-goal"
    (tmp_path / "m-1").mkdir()
    assert fresh_run_dir(tmp_path, "m", "1").name == "m-1-2"

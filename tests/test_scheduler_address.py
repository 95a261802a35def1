"""Scheduler addresses (issue 22, part 2): a malformed ``tcp://`` address is a usage error
(exit 2) saying the form expected, on every command that takes ``--scheduler``; a peer that is
not a Dask scheduler (an HTTP server, one that accepts and says nothing, garbage) and a refused
port fail within the connect timeout with one line naming the address, and leave no thread
behind. The peers are throwaway servers on 127.0.0.1 started here."""

from __future__ import annotations

import struct
import threading
from pathlib import Path

import pytest
from hostile_peers import closed_port, server, time_limit
from typer.testing import CliRunner

import lugretool.executor as executor_module
from lugretool.cli import app
from lugretool.errors import LugretoolError, UsageError
from lugretool.executor import check_scheduler, executor
from lugretool.scheduler_address import parse_address, probe_scheduler

DATASETS = Path(__file__).resolve().parents[1] / "datasets"
#: a short connect timeout for the tests [s]; the default is lugretool.executor.CONNECT_TIMEOUT
TIMEOUT = 1.0


def _handshake(frames: list[bytes]) -> bytes:
    body = struct.pack("<Q", len(frames)) + b"".join(struct.pack("<Q", len(f)) for f in frames) + b"".join(frames)
    return struct.pack("<Q", len(body)) + body


# ---------------------------------------------------------------------------------------------
# the form


@pytest.mark.parametrize(
    "address, reason",
    [
        ("tcp://127.0.0.1", "no port"),
        ("tcp://[::1", "its IPv6 host has no closing ]"),
        ("tcp://h:abc", "port 'abc' must be a number in 1..65535"),
        ("tcp://h:0", "port '0' must be a number in 1..65535"),
        ("tcp://h:65536", "port '65536' must be a number in 1..65535"),
        ("tcp://h:\u0661\u0662", "must be a number in 1..65535"),  # Arabic-Indic digits: not a port
        ("tcp://:8786", "no host before the port"),
        ("tcp://::1:8786", "an IPv6 host goes in brackets"),
        ("tcp://[nope]:8786", "'nope' is not an IPv6 address"),
        ("tcp://h:8786/path", "port '8786/path' must be a number"),
        ("tcp://[::1]8786", "'8786' after the host; expected :PORT"),
        ("tcp://bad host:1", "'bad host' is not a host name or IP address"),
        ("tcp://-h:1", "is not a host name"),
        ("tcp://h\x00:1", "is not a host name"),
        ("tcp://" + "a" * 300 + ":1", "is not a host name"),
    ],
)
def test_a_malformed_address_is_a_usage_error_saying_the_form(address, reason):
    with pytest.raises(UsageError) as info:
        check_scheduler(address, None)
    text = str(info.value)
    assert (
        reason in text
        and "is not a Dask address tcp://HOST:PORT (e.g. tcp://127.0.0.1:8786 or tcp://[::1]:8786): " in text
    )
    assert info.value.exit_code == 2 and "\n" not in text and len(text) < 300


@pytest.mark.parametrize(
    "address, host, port",
    [
        ("tcp://127.0.0.1:8786", "127.0.0.1", 8786),
        ("tcp://[::1]:8786", "::1", 8786),
        ("tcp://[fe80::1%eth0]:1", "fe80::1%eth0", 1),
        ("tcp://scheduler.example.org:65535", "scheduler.example.org", 65535),
        ("tcp://node-7:8786", "node-7", 8786),
    ],
)
def test_well_formed_addresses(address, host, port):
    assert parse_address(address) == (host, port)
    check_scheduler(address, None)


def _command_lines(tmp_path: Path) -> dict[str, list[str]]:
    spec = tmp_path / "spec.toml"
    spec.write_text("[grid]\nseed = [0, 1]\n")
    log = str(DATASETS / "tracking" / "log.mcap")
    return {
        "sweep": ["sweep", str(spec), "--out", str(tmp_path / "out")],
        "validate": ["validate", log],
        "identify": [
            "identify",
            "friction",
            str(DATASETS / "friction-sweep" / "log.mcap"),
            "--out",
            str(tmp_path / "p.toml"),
        ],
        "check": ["check", str(DATASETS / "manifest.toml")],
        "replay": ["replay", log, "--out", str(tmp_path / "out")],
        "simulate": ["simulate", "--out", str(tmp_path / "out")],
    }


@pytest.mark.parametrize("command", ["sweep", "validate", "identify", "check", "replay", "simulate"])
@pytest.mark.parametrize("address", ["tcp://127.0.0.1", "tcp://[::1", "tcp://h:abc"])
def test_every_command_refuses_a_malformed_address_with_exit_2(tmp_path, command, address):
    args = _command_lines(tmp_path)[command]
    result = CliRunner().invoke(app, [*args, "--scheduler", address])
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    (line,) = result.output.strip().splitlines()
    assert line.startswith(f"error: --scheduler {address!r} is not a Dask address tcp://HOST:PORT")
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------------------
# the peer


def _fails_fast(address: str, expected: str) -> None:
    before = {t.ident for t in threading.enumerate()}
    with time_limit(TIMEOUT + 4.0), pytest.raises(LugretoolError) as info:
        with executor(address, tasks=2, connect_timeout=TIMEOUT):
            pass
    text = str(info.value)
    assert expected in text and address in text and "\n" not in text, text
    assert info.value.exit_code == 1
    left = [t for t in threading.enumerate() if t.ident not in before and t.name != "test-server"]
    assert left == []  # no client thread keeps waiting on the peer


def test_a_refused_port_fails_at_once():
    address = closed_port()
    _fails_fast(address, f"cannot reach the Dask scheduler at {address}: Connection refused")


def test_a_peer_that_accepts_and_says_nothing_times_out():
    with server("silent") as address:
        _fails_fast(address, f"{address} sent no Dask handshake within 1 s: it is not a Dask scheduler")


def test_an_http_server_is_not_a_scheduler():
    """It waits for a request (the probe sends none) or answers at once: neither is read as a
    3 EiB frame any more."""
    with server("http") as address:
        _fails_fast(address, "sent no Dask handshake within 1 s")
    with server("http-first") as address:
        _fails_fast(address, f"{address} is not a Dask scheduler: it answered b'HTTP/1.1' (an HTTP server)")


@pytest.mark.parametrize(
    "payload, expected",
    [
        (b"\x00" * 8, "it answered b'\\x00\\x00\\x00\\x00\\x00\\x00\\x00\\x00', not a Dask handshake"),
        (struct.pack("<Q", 2**62), "not a Dask handshake"),  # a length of 4 EiB
        (struct.pack("<Q", 40) + b"\x00" * 10, "sent no Dask handshake within 1 s"),  # cut short
        (_handshake([b"\x01\x02\x03"]), "its first message is not a Dask handshake"),  # not a msgpack map
        (struct.pack("<Q", 24) + struct.pack("<QQ", 2**40, 1) + b"x" * 8, "its first message is not a Dask handshake"),
    ],
)
def test_a_peer_that_sends_something_else_is_not_a_scheduler(payload, expected):
    with server("send", payload) as address:
        _fails_fast(address, expected)


def test_a_peer_that_closes_at_once():
    with server("close") as address:
        _fails_fast(address, "closed the connection")


def test_a_dask_scheduler_passes_the_probe(cluster_address):
    probe_scheduler(cluster_address, 5.0)
    with executor(cluster_address, tasks=2) as ex:
        assert ex.map(abs, [-1, 2]) == [1, 2]


def test_the_command_line_reports_a_silent_peer_in_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(executor_module, "CONNECT_TIMEOUT", TIMEOUT)
    spec = tmp_path / "spec.toml"
    spec.write_text("[run]\nduration = 0.5\n[grid]\nseed = [0, 1]\n")
    with server("silent") as address, time_limit(60.0):
        result = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", address])
    assert result.exit_code == 1, result.output
    assert result.output.strip().splitlines()[-1] == (
        f"error: {address} sent no Dask handshake within 1 s: it is not a Dask scheduler, or one too busy to answer"
    )
    assert not (tmp_path / "out").exists()


def test_check_reports_an_unreachable_scheduler_as_a_broken_run(tmp_path, monkeypatch):
    """``check`` exits 2 for everything but a regression (README), so also here."""
    monkeypatch.setattr(executor_module, "CONNECT_TIMEOUT", TIMEOUT)
    address = closed_port()
    with time_limit(60.0):
        result = CliRunner().invoke(app, ["check", str(DATASETS / "manifest.toml"), "--scheduler", address])
    assert result.exit_code == 2, result.output
    assert f"error: cannot reach the Dask scheduler at {address}: Connection refused" in result.output

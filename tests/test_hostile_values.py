"""Hostile values inside files: paths a file's content names, plant files that are not text,
plants and scores out of range, the integrity of the logs lugretool writes, and what the
errors tell the user to do."""

from __future__ import annotations

import json
import math
import os
import signal
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool._io import PATH_LIMIT, named_path
from lugretool.check import load_manifest
from lugretool.check.manifest import ManifestError
from lugretool.cli import app
from lugretool.errors import DamagedLogError, LogError
from lugretool.logs import read_log, write_log
from lugretool.logs.rosbag import bag_files
from lugretool.scores import score

ROOT = Path(__file__).resolve().parents[1]
TRACKING = ROOT / "datasets" / "tracking" / "log.mcap"
SWEEP_LOG = ROOT / "datasets" / "friction-sweep" / "log.mcap"
RUNNER = CliRunner()


def _one_line(result, code: int, *needles: str) -> None:
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    for needle in needles:
        assert needle in result.output, result.output


# ------------------------------------------------------------------ paths inside files

HOSTILE_NAMES = [
    ("a\x00.mcap", "contains a NUL byte"),
    ("b" * 300 + ".mcap", "has a part of 305 bytes; file systems allow 255"),
    ("c/" * 2100 + "x.mcap", "bytes long; file systems allow 4096"),
]


@pytest.mark.parametrize(("name", "message"), HOSTILE_NAMES)
def test_rosbag2_metadata_paths_are_checked_before_use(tmp_path, name, message):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "run_0.mcap").write_bytes(TRACKING.read_bytes())
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  relative_file_paths:\n    - " + name + "\n")
    with pytest.raises(LogError, match=message):
        bag_files(bag)
    _one_line(RUNNER.invoke(app, ["logs", "info", str(bag)]), 1, "relative_file_paths", message)


@pytest.mark.parametrize(("name", "message"), HOSTILE_NAMES)
@pytest.mark.parametrize("where", ["logs", "mapping"])
def test_manifest_paths_are_a_broken_manifest(tmp_path, name, message, where):
    (tmp_path / "log.mcap").write_bytes(b"")
    logs, options = (
        (json.dumps([name]), "")
        if where == "logs"
        else ('["log.mcap"]', f"options = {{ mapping = {json.dumps(name)} }}\n")
    )
    (tmp_path / "m.toml").write_text(
        f'[[entry]]\nname = "e"\noperation = "validate"\nlogs = {logs}\n{options}[entry.expect]\nx = 1\n'
    )
    with pytest.raises(ManifestError, match=message):
        load_manifest(tmp_path / "m.toml")
    _one_line(RUNNER.invoke(app, ["check", str(tmp_path / "m.toml")]), 2, "entry 'e'", message)


def test_named_path_counts_bytes_and_the_base():
    # 'é' is two bytes in UTF-8: 128 of them are 256 bytes, one over the limit of a file name
    with pytest.raises(LogError, match="part of 256 bytes"):
        named_path("é" * 128, "f", LogError)
    assert named_path("é" * 127, "f", LogError) == Path("é" * 127)
    base = "d/" * 2040  # 4080 bytes: the 20-byte name fits alone, not under this base
    with pytest.raises(LogError, match=f"file systems allow {PATH_LIMIT}"):
        named_path("n" * 20, "f", LogError, base)
    with pytest.raises(LogError, match="must be a non-empty file name"):
        named_path(3, "f", LogError)


# ------------------------------------------------------------------------ plant files


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang("no answer within 20 s")


@pytest.mark.parametrize("command", ["friction", "valve", "dynamic", "greybox"])
def test_identify_reads_the_plant_file_checked(tmp_path, command):
    latin = tmp_path / "latin.toml"
    latin.write_bytes("[cylinder]\n# caf\xe9\n".encode("latin-1"))
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    extra = ["--fit", "sigma0"] if command == "greybox" else []
    log = TRACKING if command == "greybox" else SWEEP_LOG
    expected = {latin: "is not UTF-8 text (byte 16, line 2", "/dev/zero": "is a device", fifo: "is a FIFO"}
    old = signal.signal(signal.SIGALRM, _alarm)
    try:
        for plant, message in expected.items():
            signal.setitimer(signal.ITIMER_REAL, 20.0)  # a FIFO used to block for good
            result = RUNNER.invoke(
                app, ["identify", command, str(log), *extra, "--plant", str(plant), "--out", str(tmp_path / "p.toml")]
            )
            signal.setitimer(signal.ITIMER_REAL, 0)
            _one_line(result, 1, message)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    assert not (tmp_path / "p.toml").exists()


# ------------------------------------------------------------------ plants and scores


@pytest.mark.parametrize(
    ("line", "value", "message"),
    [
        ("moving_mass = 3.66", "1e300", "cylinder.moving_mass 1e+300 kg must be at most 1e+06 kg"),
        ("supply_pressure = 700000.0", "1e300", "air.supply_pressure 1e+300 Pa must be at most 1e+09 Pa"),
    ],
)
def test_validate_refuses_a_plant_beyond_physics(tmp_path, line, value, message):
    plant = tmp_path / "p.toml"
    assert RUNNER.invoke(app, ["params", "init", str(plant)]).exit_code == 0
    text = plant.read_text()
    assert line in text
    plant.write_text(text.replace(line, line.split(" = ")[0] + " = " + value))
    _one_line(RUNNER.invoke(app, ["validate", str(TRACKING), "--plant", str(plant)]), 1, message)


def test_scores_of_a_huge_prediction_are_finite_and_exact():
    """y = 0, 1, 2, 3 and y_hat = y + 1e300: ||y - y_hat|| = 2e300, ||y - mean|| = sqrt(5),
    ||y|| = sqrt(14), derived by hand. Squaring 1e300 overflows; the scores must not (pytest
    turns numpy's overflow warning into an error)."""
    y = np.array([0.0, 1.0, 2.0, 3.0])
    s = score(y, y + 1e300)
    assert s.rmse == pytest.approx(1e300, rel=1e-12)
    assert s.nrmse == pytest.approx(2e300 / math.sqrt(5), rel=1e-12)
    assert s.fit_percent == pytest.approx(100 * (1 - 2e300 / math.sqrt(5)), rel=1e-12)
    assert s.relative_error == pytest.approx(100 * 2e300 / math.sqrt(14), rel=1e-12)
    tiny = score(y * 1e-300, y * 1e-300 + 1e-310)  # and no underflow to 0 / 0
    assert tiny.rmse == pytest.approx(1e-310, rel=1e-9) and tiny.fit_percent == pytest.approx(
        100 * (1 - 2e-310 / (math.sqrt(5) * 1e-300)), rel=1e-9
    )
    assert math.isnan(score(np.full(5, 0.1), np.full(5, 0.1)).fit_percent)  # a constant y: undefined


def test_an_undefined_fit_fails_the_gate(tmp_path):
    """A closed valve and a still piston: the pressures are constant, their fit undefined (NaN),
    which used to pass --min-fit 90."""
    n = 3000
    columns = {
        "time": np.arange(n) * 1e-3,
        "position": np.full(n, 0.2),
        "pressure_1": np.full(n, 3e5),
        "pressure_2": np.full(n, 3e5),
        "valve_command": np.zeros(n),
    }
    log = write_log(columns, tmp_path / "still.mcap")
    result = RUNNER.invoke(app, ["validate", str(log), "--min-fit", "90"])
    assert result.exit_code == 1, result.output
    assert "pressure pressure_1 fit is undefined (the measured channel is constant)" in result.stderr
    gated = RUNNER.invoke(app, ["validate", str(log), "--min-fit", "90", "--gate", "pressure_2"])
    assert gated.exit_code == 1 and "pressure_1" not in gated.stderr


# ------------------------------------------------------------------------ integrity


def _data_end_crc(data: bytes) -> tuple[int, int]:
    """(stored CRC, offset) of the data end record, found through the footer's summary start."""
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 20)[0]
    data_end = summary_start - 13  # opcode 0x0F, length 4, CRC
    assert data[data_end] == 0x0F and struct.unpack_from("<Q", data, data_end + 1)[0] == 4
    return struct.unpack_from("<I", data, data_end + 9)[0], data_end


@pytest.fixture(scope="module")
def cdr_log(tmp_path_factory) -> Path:
    """A log as simulate writes it (CDR samples in preallocated records), with its parameters."""
    source = read_log(TRACKING)
    path = tmp_path_factory.mktemp("cdr") / "log.mcap"
    columns = {k: np.asarray(v[:2000]) for k, v in source.columns.items()}
    write_log({"time_ns": source.time_ns[:2000], **columns}, path, parameters=source.parameters)
    return path


def test_the_writer_stores_the_data_section_crc(cdr_log):
    data = cdr_log.read_bytes()
    stored, data_end = _data_end_crc(data)
    assert stored == zlib.crc32(data[:data_end]) != 0


def test_a_flipped_stored_parameter_is_caught(cdr_log, tmp_path):
    """``"moving_mass": 3.66`` to ``3.96``: our reader and the mcap library's both refuse it."""
    from mcap.stream_reader import CRCValidationError, StreamReader

    data = bytearray(cdr_log.read_bytes())
    at = data.find(b'"moving_mass": 3.66') + len(b'"moving_mass": 3.')
    data[at] = ord("9")
    flipped = tmp_path / "flipped.mcap"
    flipped.write_bytes(bytes(data))
    with pytest.raises(DamagedLogError, match="CRC mismatch in the data section"):
        read_log(flipped)
    with open(flipped, "rb") as f, pytest.raises(CRCValidationError):
        list(StreamReader(f, validate_crcs=True).records)
    salvaged = read_log(flipped, ignore_crc=True)
    assert salvaged.parameters["cylinder"]["moving_mass"] == 3.96
    assert any("CRC mismatch in the data section" in message for message in salvaged.warnings)
    # the command line names the option of the command, or how to salvage the file
    _one_line(RUNNER.invoke(app, ["validate", str(flipped)]), 1, "pass --ignore-crc to read it anyway")
    result = RUNNER.invoke(app, ["validate", str(flipped), "--ignore-crc", "--levels", "inverse"])
    assert result.exit_code == 0, result.output
    _one_line(RUNNER.invoke(app, ["replay", str(flipped), "--out", str(tmp_path / "r")]), 1, "--ignore-crc")
    result = RUNNER.invoke(app, ["identify", "friction", str(flipped), "--out", str(tmp_path / "p.toml")])
    _one_line(result, 1, "lugretool logs recover --ignore-crc")
    assert "ignore_crc" not in result.output


def test_the_shipped_logs_still_read():
    """Written before the data-section CRC (stored as 0, which means 'not computed'): unchanged."""
    for log in sorted((ROOT / "datasets").glob("*/log.mcap")):
        assert read_log(log).parameters


@pytest.mark.parametrize(
    ("value", "message"),
    [(-3.0, "cylinder.moving_mass -3 kg must be a finite number > 0"), ("x", "moving_mass must be a number")],
)
def test_stored_parameters_are_checked_like_a_parameter_file(cdr_log, tmp_path, value, message):
    log = read_log(cdr_log)
    parameters = {**log.parameters, "cylinder": {**log.parameters["cylinder"], "moving_mass": value}}
    bad = write_log(log, tmp_path / "bad.mcap", parameters=parameters)
    where = f"the parameters stored in {bad} [cylinder]"
    for command in (
        ["validate", str(bad), "--levels", "inverse"],  # (validate does not use the cylinder: still refused)
        ["replay", str(bad), "--out", str(tmp_path / "r")],
        ["identify", "friction", str(bad), "--out", str(tmp_path / "p.toml")],
        ["identify", "greybox", str(bad), "--fit", "sigma0", "--out", str(tmp_path / "p.toml")],
    ):
        _one_line(RUNNER.invoke(app, command), 1, where, message)


def test_a_nan_stored_in_a_sidecar_is_refused(cdr_log, tmp_path):
    log = read_log(cdr_log)
    csv = write_log(log, tmp_path / "run.csv", parameters=log.parameters)
    sidecar = tmp_path / "run.params.toml"
    text = sidecar.read_text()
    assert "moving_mass = 3.66" in text
    sidecar.write_text(text.replace("moving_mass = 3.66", "moving_mass = nan"))
    _one_line(RUNNER.invoke(app, ["validate", str(csv), "--levels", "inverse"]), 1, "cylinder.moving_mass nan kg")


def test_a_quantity_the_operation_does_not_give_is_a_broken_manifest(tmp_path):
    (tmp_path / "log.mcap").write_bytes(TRACKING.read_bytes())
    (tmp_path / "m.toml").write_text(
        '[[entry]]\nname = "e"\noperation = "validate"\nlogs = ["log.mcap"]\noptions = { levels = "inverse" }\n'
        '[entry.expect]\n"inverse.force.fit_percent" = { value = 96.9, abs = 0.1 }\n"inverse.force.fit" = 1\n'
    )
    result = RUNNER.invoke(app, ["check", str(tmp_path / "m.toml")])
    _one_line(result, 2, "validate gives no quantity 'inverse.force.fit'", "1 broken entries")

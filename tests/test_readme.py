"""The README's walk-through and Python API example, run as written on the shipped data."""

from __future__ import annotations

import contextlib
import io
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.logs import read_log

#: slow: the notebooks, the README walk and the cold start (pyproject.toml markers)
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _block(heading: str, language: str, index: int = 0) -> str:
    """The ``index``-th fenced ``language`` block of the section under ``heading``."""
    section = README.split(heading, 1)[1]
    section = re.split(r"\n#{2,3} ", section, maxsplit=1)[0]
    return re.findall(rf"```{language}\n(.*?)```", section, flags=re.S)[index]


def _commands(block: str) -> list[list[str]]:
    """Each ``lugretool ...`` command of a bash block, continuation lines joined."""
    text = block.replace("\\\n", " ")
    return [shlex.split(line)[1:] for line in text.splitlines() if line.startswith("lugretool ")]


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A scratch directory with the shipped ``datasets/`` beside it, as in a checkout."""
    (tmp_path / "datasets").symlink_to(ROOT / "datasets")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_python_api_example_runs(workdir):
    code = _block("## Python API", "python")
    output = io.StringIO()
    with contextlib.redirect_stdout(output):
        exec(compile(code, "README.md", "exec"), {})
    text = output.getvalue()
    assert "R^2" in text and "sigma1_hat" in text and "friction_hat" in text
    here = workdir / "api-example"
    assert (here / "api-plant.toml").exists() and (here / "replay-out" / "report.html").exists()
    # its own folder and names: nothing of the CLI workflow's (plant.toml, friction.toml) is touched
    assert sorted(p.name for p in workdir.iterdir()) == ["api-example", "datasets"]


def test_lab_workflow_runs_on_the_shipped_data(workdir):
    commands = _commands(_block("### A lab's workflow", "bash", 0))
    kinds = ["identify", "identify", "simulate", "identify", "simulate", "replay", "validate"]
    assert [c[0] for c in commands] == kinds
    runner = CliRunner()
    outputs = []
    for args in commands:
        result = runner.invoke(app, args)
        assert result.exit_code == 0, f"lugretool {' '.join(args)}: {result.output}"
        outputs.append(result.output)
    from lugretool.sim.findings import SHORT

    findings = [line for line in outputs[4].splitlines() if line.startswith(tuple(f"{n}: " for n in SHORT.values()))]
    # 45 s: one 15 s window per phase judges the first four findings; the monotonic rise needs
    # two adaptive windows and sigma2_hat's fall the paper's 270 s of adaptation
    assert len(findings) == 6
    assert all(re.search(r": (yes|no), ", line) for line in findings[:4]), findings
    assert all(": not judged: " in line for line in findings[4:]), findings
    for path in ("friction.toml", "plant.toml", "sim/report.html", "drift/report.html", "validation/report.html"):
        assert (workdir / path).exists(), path
    # the plant file ends with the bristles identified too (sigma0, sigma1 from the pre-sliding log)
    plant = (workdir / "plant.toml").read_text()
    assert re.search(r"^sigma0 = .*identified", plant, flags=re.M), plant
    assert re.search(r"^sigma1 = .*identified", plant, flags=re.M), plant


def test_emps_chain_runs_as_the_readme_says(workdir):
    """The EMPS walk: identify, validate (inverse and closed loop), simulate, with the figures of
    its table (published: A. Janot, M. Gautier, M. Brunot, "Data set and reference models of
    EMPS", 2019: IDIM-LS relative error 4.0834 %, simulated force 5.848 %)."""
    commands = _commands(_block("### A real axis, end to end: EMPS", "bash", 0))
    assert [c[0] for c in commands] == ["identify", "validate", "simulate"]
    runner = CliRunner()
    outputs = []
    for args in commands:
        result = runner.invoke(app, args)
        assert result.exit_code == 0, f"lugretool {' '.join(args)}: {result.output}"
        outputs.append(result.output)
    assert "[cylinder]" not in (workdir / "emps.toml").read_text()
    rows = {
        tuple(line.split()[1:3]): line.split() for line in outputs[1].splitlines() if line.startswith("log.parquet")
    }
    assert float(rows[("inverse", "force")][-1]) == pytest.approx(4.0834, abs=0.005)
    assert float(rows[("closed_loop", "force")][-1]) == pytest.approx(5.848, abs=0.05)
    assert float(rows[("closed_loop", "position")][-1]) <= 0.05
    assert "controller: datasets/emps/controller.toml, linear position law" in outputs[1]
    assert (workdir / "emps-sim" / "log.mcap").exists() and "rms tracking error" in outputs[2]


SEP = "=" * 80
HEADER = f"{SEP}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
TIME = f"{SEP}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
JOINT_STATE = (
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n" + HEADER + TIME
)
FLUID_PRESSURE = "std_msgs/Header header\nfloat64 fluid_pressure\nfloat64 variance\n" + HEADER + TIME


def test_rig_log_example_runs_on_a_ros2_log_of_the_tracking_run(workdir):
    """The replay example on a ROS 2 rig log made from the tracking dataset (16 s, no mode
    channel, no parameters, the run compensated from 4 s and adapted from 8 s): with the
    README's schedule it adapts; without it, it is an error naming both options."""
    from mcap_ros2.writer import Writer

    log = read_log(ROOT / "datasets" / "tracking" / "log.mcap")
    keep = slice(None, None, 2)  # 500 Hz, as a rig might record; replay resamples to 1 kHz
    stamps = log.time_ns[keep] - log.time_ns[0]
    with open(workdir / "rig-log.mcap", "wb") as f:
        writer = Writer(f)
        joint = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        pressure = writer.register_msgdef("sensor_msgs/msg/FluidPressure", FLUID_PRESSURE)
        scalar = writer.register_msgdef("std_msgs/msg/Float64", "float64 data\n")
        columns = {n: np.asarray(log[n])[keep] for n in ("position", "pressure_1", "pressure_2", "position_ref")}
        for i, t in enumerate(stamps.tolist()):
            header = {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": ""}
            message = {"header": header, "name": ["rod"], "position": [columns["position"][i]], "velocity": []}
            writer.write_message("/joint_states", joint, {**message, "effort": []}, log_time=t, publish_time=t)
            for topic, name in (("/p1", "pressure_1"), ("/p2", "pressure_2")):
                body = {"header": header, "fluid_pressure": columns[name][i], "variance": 0.0}
                writer.write_message(topic, pressure, body, log_time=t, publish_time=t)
            writer.write_message("/reference", scalar, {"data": columns["position_ref"][i]}, log_time=t, publish_time=t)
        writer.finish()
    block = _block("### A lab's workflow", "bash", 1)
    assert "'position=/joint_states.position[0]'" in block  # quoted for zsh
    args = _commands(block)[0]  # the replay; the validate beside it needs a valve command channel
    assert args[0] == "replay"
    runner = CliRunner()
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "monotonic drift: sigma0_hat, sigma1_hat, sigma2_hat" in result.output
    assert "shrunk from 15 s" in result.output
    without = [a for a in args if a not in ("--compensation-start", "4", "--adaptation-start", "8")]
    refused = runner.invoke(app, without)
    assert refused.exit_code == 1
    assert "--compensation-start" in refused.output and "--adaptation-start" in refused.output

"""``lugretool monitor``: a recording followed while it is written gives the outputs of an
offline ``replay`` of the finished file, byte for byte; alarms fire in the windows the offline
statistics say; a cut-off recording, a growing rosbag2 directory, Ctrl-C and the idle time.

The reference of every comparison is the offline replay (``replay_logs`` / ``replay_inputs``)
of the same file once written, and the reader's and ``logs recover``'s counts of a cut file."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.cli.monitor import stop_on_interrupt
from lugretool.commands.monitor import exit_code
from lugretool.errors import DamagedLogError, LogError
from lugretool.logs import read_log, recover_mcap, write_log
from lugretool.logs.mcap import scan_mcap
from lugretool.logs.mcap.write import McapChannelSpec, write_mcap_messages
from lugretool.monitor import MonitorView, load_rules, monitor_log, parse_rules
from lugretool.monitor.record import record
from lugretool.monitor.rules import RulesError
from lugretool.params import preset
from lugretool.replay import prepare_inputs, replay_inputs, replay_logs
from lugretool.report.replayreport import write_monitor_report, write_replay_report
from lugretool.sim.protocol import run_protocol

ROOT = Path(__file__).resolve().parents[2]
SETUP = preset("sobczyk2016")
#: one message of lugretool's CDR samples (22 float64 fields): 31-byte record head, CDR header
RECORD = 31 + 4 + 8 * 22
OUTPUTS = ("replay.json", "results_paper.mcap", "report.md", "report.html")


def _bench(tmp_path_factory, name: str, cutoff: float, duration: float) -> Path:
    """A simulated run (gain set 5, compensation from 1 s, adaptation from 2 s) whose log has
    one chunk per 100 ms of samples, as a recorder writes it."""
    base = preset("sobczyk2016")
    controller = dataclasses.replace(base.controller, compensation_start=1.0, adaptation_start=2.0)
    sensors = dataclasses.replace(base.plant.sensors, cutoff_frequency=cutoff)
    setup = dataclasses.replace(base, controller=controller, plant=dataclasses.replace(base.plant, sensors=sensors))
    d = tmp_path_factory.mktemp(name)
    run_protocol(setup, d / "sim", gain_sets=[5], duration=duration, seed=1)  # the logs, no report
    log = read_log(d / "sim" / "gain_set_5" / "log.mcap")
    return write_log(log, d / "log.mcap", chunk_size=RECORD * 100)


@pytest.fixture(scope="module")
def run6(tmp_path_factory):
    path = _bench(tmp_path_factory, "run6", 60.0, 6.0)
    # the live path compiled (or loaded from the cache) before a test follows a recording in real
    # time: on a cold CI machine a first compile (the observer, the differentiator carrying its
    # state) outlasts the 1.2 s recording, which is then seen in one or two polls
    monitor_log(path, SETUP)
    return path


def _monitored(log: Path, out: Path, **options):
    """monitor_log with the outputs written into ``out``, as the command writes them."""
    outcome = monitor_log(log, SETUP, **options)
    write_monitor_report(outcome, out)
    return outcome


def _same_results(live, log: Path, **options) -> None:
    """The monitor's results are those of replay_logs on the finished file, bit for bit (the
    files written from them then are too: the writers are deterministic, as the writer-process
    test shows on every output file)."""
    offline = replay_logs([log], SETUP, **options).results[str(log)]
    assert list(live.results) == list(offline)
    for law, result in offline.items():
        mine = live.results[law]
        arrays = [(mine.inputs.time_ns, result.inputs.time_ns), (mine.inputs.modes, result.inputs.modes)]
        arrays += [(mine.estimates[k], v) for k, v in result.estimates.items()]
        arrays.append((mine.measured_friction, result.measured_friction))
        for a, b in arrays:
            a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
            assert a.dtype == b.dtype and np.array_equal(a.view(np.uint8), b.view(np.uint8)), law
        assert (mine.windows, mine.drift, mine.by_mode) == (result.windows, result.drift, result.by_mode)
        assert (mine.inputs.notes, mine.notes) == (result.inputs.notes, result.notes)


def _same_outputs(a: Path, b: Path) -> None:
    """Every file of the two output directories, byte for byte (report, figures included)."""
    files = sorted(str(p.relative_to(a)) for p in a.rglob("*") if p.is_file())
    assert files == sorted(str(p.relative_to(b)) for p in b.rglob("*") if p.is_file())
    assert set(OUTPUTS) <= set(files)
    for name in files:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


class _Watch(MonitorView):
    """Counts the polls at which the observer had gone further than before."""

    def __init__(self):
        self.steps = 0
        self.processed = None
        self.phases: list[str] = []

    def status(self, status):
        if status.processed is not None and status.processed != self.processed:
            self.steps += 1
            self.processed = status.processed

    def phase(self, message):
        self.phases.append(message)


def test_a_recording_followed_while_a_writer_process_records_it_gives_the_offline_replay(run6, tmp_path):
    live = tmp_path / "recording.mcap"
    writer = subprocess.Popen(
        [sys.executable, "-m", "lugretool.monitor.record", str(run6), str(live), "--speed", "5"],
        cwd=ROOT,
    )
    try:
        watch = _Watch()
        outcome = _monitored(live, tmp_path / "monitor", view=watch, idle=30.0)
    finally:
        assert writer.wait(timeout=60) == 0
    assert outcome.stopped == "finished" and outcome.finished and outcome.live
    assert watch.steps >= 5  # it followed the file as it grew (60 chunks over 1.2 s)
    assert "60 complete chunks" in outcome.recording
    write_replay_report(replay_logs([live], SETUP), tmp_path / "replay")
    _same_outputs(tmp_path / "monitor", tmp_path / "replay")
    assert outcome.alarms == []


def _grown(final: Path, growing: Path, pieces: int = 150, seed: int = 0) -> threading.Thread:
    """A thread that writes ``final`` into ``growing`` in pieces cut at random bytes."""
    data = final.read_bytes()
    cuts = np.sort(np.random.default_rng(seed).integers(0, len(data), pieces)).tolist()

    def write():
        with open(growing, "wb") as f:
            last = 0
            for cut in [*cuts, len(data)]:
                f.write(data[last:cut])
                f.flush()
                last = cut
                time.sleep(0.002)

    thread = threading.Thread(target=write)
    thread.start()
    return thread


def _variants(run6: Path, d: Path) -> dict:
    """The same run as a rig would record it: without the derived channels, with jittered time
    stamps, and as three JSON topics at two rates (each with the options it needs)."""
    log = read_log(run6)
    keep = {k: v for k, v in log.columns.items() if k not in ("velocity", "acceleration", "velocity_ref", "mode")}
    out = {}
    write_log({"time_ns": log.time_ns, **keep}, d / "derived.mcap", log.parameters, chunk_size=RECORD * 50)
    out["derived"] = (d / "derived.mcap", {})
    t = log.time_ns + np.random.default_rng(2).integers(-300_000, 300_000, log.time_ns.size)
    t[0] = log.time_ns[0]
    write_log({"time_ns": t, **keep}, d / "jitter.mcap", log.parameters, chunk_size=RECORD * 50)
    out["jitter"] = (d / "jitter.mcap", {})
    c = log.columns
    messages = []
    for i in range(0, log.time_ns.size):
        stamp = int(log.time_ns[i]) + 10**9
        messages.append((0, stamp, stamp, f'{{"x":{float(c["position"][i])!r}}}'.encode()))
        if i % 2 == 0:  # pressures at 500 Hz, 0.3 ms late
            body = f'{{"a":{float(c["pressure_1"][i])!r},"b":{float(c["pressure_2"][i])!r}}}'
            messages.append((1, stamp + 300_000, stamp, body.encode()))
        messages.append((2, stamp + 100, stamp, f'{{"r":{float(c["position_ref"][i])!r}}}'.encode()))
    specs = [McapChannelSpec(topic, "json") for topic in ("/joint", "/pressures", "/reference")]
    with open(d / "topics.mcap", "wb") as f:
        write_mcap_messages(f, specs, messages, chunk_size=20_000)
    mapping = ["position=/joint.x", "pressure_1=/pressures.a", "pressure_2=/pressures.b", "position_ref=/reference.r"]
    out["topics"] = (d / "topics.mcap", {"mapping": mapping, "schedule": (1.0, 2.0)})
    return out


def test_a_rigs_recording_followed_in_pieces_gives_the_offline_replay_bit_for_bit(run6, tmp_path):
    """The differentiator, central differences, the control grid and the alignment of topics at
    two rates, each stepped over pieces cut at random bytes of the file."""
    for name, (final, options) in _variants(run6, tmp_path).items():
        growing = tmp_path / f"growing-{name}.mcap"
        thread = _grown(final, growing)
        outcome = monitor_log(growing, SETUP, idle=30.0, **options)
        thread.join()
        assert outcome.finished and outcome.live, name
        mapping = options.get("mapping")
        offline = replay_inputs(prepare_inputs(read_log(final, mapping), SETUP, schedule=options.get("schedule")))
        live = outcome.result
        assert live.inputs.notes == offline.inputs.notes, name
        for key, values in offline.estimates.items():
            assert np.array_equal(live.estimates[key].view(np.uint64), values.view(np.uint64)), (name, key)
        assert (live.windows, live.drift, live.by_mode) == (offline.windows, offline.drift, offline.by_mode)
        assert ("resampled" in " ".join(live.inputs.notes)) is (name == "jitter")


def test_the_drift_alarm_fires_in_the_window_the_offline_statistics_give(tmp_path_factory, tmp_path):
    """sigma1_hat on the bench with a 24 Hz differentiator (21 s of adaptation: four whole
    windows, so that replay keeps them at 5 s): its second adaptive 5 s window
    (7-12 s) has a mean 1.56 times the first's; with the preset's 60 Hz cutoff the ratio
    stays near 1.01. Rule: factor 1.2."""
    rules = parse_rules(
        {"rule": [{"name": "drift", "kind": "rise", "estimate": "sigma1_hat", "factor": 1.2}]}, "rules.toml"
    )
    for cutoff, fires in ((24.0, True), (60.0, False)):
        log = _bench(tmp_path_factory, f"drift{int(cutoff)}", cutoff, 23.0)
        alarms = tmp_path / f"alarms{int(cutoff)}.jsonl"
        outcome = monitor_log(log, SETUP, rules=rules, alarms=alarms, window=5.0)
        offline = replay_inputs(prepare_inputs(read_log(log), SETUP), window=5.0)
        adaptive = [w for w in offline.windows if w["mode"] == 2]
        means = [w["sigma1_hat"]["mean"] for w in adaptive]
        ratios = [b / a for a, b in zip(means[:-1], means[1:], strict=True)]
        expected = [(w, r) for w, r in zip(adaptive[1:], ratios, strict=True) if r > 1.2][:1]
        assert bool(expected) is fires
        lines = [json.loads(line) for line in alarms.read_text().splitlines()] if alarms.exists() else []
        assert len(outcome.alarms) == len(lines) == len(expected) == (1 if fires else 0)
        table = outcome.to_pandas()  # the result's methods: the alarms as a table, JSON, text
        assert list(table["rule"]) == [a.rule for a in outcome.alarms] and list(table["law"]) == ["paper"] * len(lines)
        assert outcome.summary().splitlines()[-1] == ("1 alarm fired" if fires else "no alarm fired")
        if fires:
            window, ratio = expected[0]
            assert (window["start"], window["stop"]) == pytest.approx((7.0, 11.999), abs=1e-9)
            assert ratio == pytest.approx(1.565, abs=0.01)
            assert lines[0]["window"] == [window["start"], window["stop"]]
            assert lines[0]["value"] == ratio and lines[0]["threshold"] == 1.2 and lines[0]["rule"] == "drift"
            assert exit_code(outcome) == 1
        else:
            assert max(ratios) < 1.02 and exit_code(outcome) == 0


def _fake_time():
    """A clock that moves only when slept on: the idle time passes at once."""
    now = [0.0]
    return (lambda: now[0]), (lambda s: now.__setitem__(0, now[0] + s))


def test_a_recorder_that_died_leaves_a_cut_chunk_and_the_monitor_uses_every_complete_one(run6, tmp_path):
    cut = tmp_path / "crashed.mcap"
    record(run6, cut, speed=1e9, stop_after=35)  # 35 chunks of 100 samples, then half a chunk
    clock, sleep = _fake_time()
    outcome = monitor_log(cut, SETUP, idle=2.0, clock=clock, sleep=sleep)
    assert outcome.stopped == "idle" and not outcome.finished and outcome.live
    scan = scan_mcap(cut)
    recovered = recover_mcap(cut, tmp_path / "recovered.mcap")
    assert scan.message_count == recovered["messages"] == 3500 and recovered["chunks"] == 35
    assert outcome.recording == (
        f"{cut}: cut off (no footer); 3500 messages from 35 complete chunks "
        f"(readable up to byte {recovered['end_offset']} of {recovered['file_size']})"
    )
    _same_results(outcome, cut)


def test_a_rosbag2_directory_whose_splits_appear_over_time(run6, tmp_path):
    log = read_log(run6)
    parts = tmp_path / "parts"
    parts.mkdir()
    n = log.time_ns.size
    splits = []
    for i, (a, b) in enumerate(((0, 2000), (2000, 4000), (4000, n))):
        columns = {"time_ns": log.time_ns[a:b], **{k: v[a:b] for k, v in log.columns.items()}}
        splits.append(write_log(columns, parts / f"bag_{i}.mcap", log.parameters, chunk_size=RECORD * 100))
    bag = tmp_path / "bag"
    metadata = (
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  relative_file_paths:\n"
        + "".join(f"    - bag_{i}.mcap\n" for i in range(3))
        + "  message_count: 6000\n"
    )

    def recorder():
        time.sleep(0.2)
        bag.mkdir()
        for i, split in enumerate(splits):
            record(split, bag / f"bag_{i}.mcap", speed=8.0)
        half = len(metadata) // 2
        with open(bag / "metadata.yaml", "w") as f:  # written at the end, and not at once
            f.write(metadata[:half])
            f.flush()
            time.sleep(0.3)
            f.write(metadata[half:])

    thread = threading.Thread(target=recorder)
    thread.start()
    watch = _Watch()
    outcome = monitor_log(bag, SETUP, view=watch, idle=30.0)
    thread.join()
    assert outcome.stopped == "finished" and outcome.finished and outcome.live
    assert watch.steps >= 3  # at least once per split while they were written (0.25 s each)
    _same_results(outcome, bag)


def test_ctrl_c_writes_what_was_read_and_exits_130(run6, tmp_path):
    """The command's first Ctrl-C only asks the loop to stop (``stop``); what was read is used."""
    cut = tmp_path / "running.mcap"
    record(run6, cut, speed=1e9, stop_after=40)
    clock, advance = _fake_time()
    polls = [0]

    def sleep(seconds):
        advance(seconds)
        polls[0] += 1
        if polls[0] == 3:
            signal.raise_signal(signal.SIGINT)  # what Ctrl-C sends

    before = signal.getsignal(signal.SIGINT)
    with stop_on_interrupt() as asked:
        outcome = monitor_log(cut, SETUP, clock=clock, sleep=sleep, stop=asked)
        with pytest.raises(KeyboardInterrupt):  # a second Ctrl-C stops at once
            signal.raise_signal(signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before
    assert outcome.interrupted and exit_code(outcome) == 130
    assert outcome.result.time.size == 4000  # every message read (40 chunks of 100)


def test_a_damaged_chunk_stops_the_monitor_as_it_stops_replay_and_ignore_crc_reads_past_it(run6, tmp_path):
    """A byte flipped inside the 20th chunk: without ignore_crc the monitor stops with replay's
    error; with it, it reads what replay --ignore-crc reads, with the same notice."""
    data = bytearray(run6.read_bytes())
    chunk = scan_mcap(run6).chunks[20]
    data[chunk.start + chunk.length // 2] ^= 0xFF
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    with pytest.raises(DamagedLogError) as offline:
        replay_logs([damaged], SETUP)
    with pytest.raises(DamagedLogError) as live:
        monitor_log(damaged, SETUP, idle=5.0)
    assert live.value.problem == offline.value.problem and "CRC mismatch" in live.value.problem
    outcome = monitor_log(damaged, SETUP, idle=5.0, ignore_crc=True)
    _same_results(outcome, damaged, ignore_crc=True)
    expected = read_log(damaged, ignore_crc=True).notices
    assert [n.message for n in outcome.notices if n.kind == "recording"] == [
        n.message for n in expected if n.kind == "recording" and "CRC" in n.message
    ]


def test_several_laws_side_by_side_are_replays_with_compare(run6, tmp_path):
    """laws= (the command's --compare) gives replay_logs' result of each law, and the alarms
    of each law's observer."""
    rules = parse_rules({"rule": [{"name": "gap", "kind": "friction_gap", "level": 1.0}]}, "rules.toml")
    laws = ["paper", "leakage", "projection"]
    options = {"leakage_rate": 0.5, "upper_bounds": (2e4, 500.0, 200.0)}
    outcome = monitor_log(run6, SETUP, laws=laws, rules=rules, window=1.0, idle=5.0, **options)
    _same_results(outcome, run6, laws=laws, window=1.0, **options)
    assert {a.law for a in outcome.alarms} == set(laws)


def test_monitor_takes_every_option_of_replay_but_where_the_tasks_run():
    """The same mapping, unit, schedule, law and --out options as replay, with the same help;
    one recording is followed in this process (no --jobs, --scheduler, --workers)."""
    import typer

    commands = typer.main.get_command(app).commands
    replay, monitor = (
        {p.opts[0]: p.help for p in commands[name].params if p.opts[0].startswith("--")}
        for name in ("replay", "monitor")
    )
    shared = set(replay) - {"--jobs", "--scheduler", "--workers"}
    assert shared <= set(monitor)
    assert all(monitor[name] == replay[name] for name in shared - {"--out"})
    assert set(monitor) - shared == {"--rules", "--alarms", "--idle"}


def test_the_idle_time_ends_a_recording_that_never_appears(tmp_path):
    clock, sleep = _fake_time()
    with pytest.raises(LogError, match=r"nothing\.mcap: no such file or directory \(it did not appear"):
        monitor_log(tmp_path / "nothing.mcap", SETUP, idle=5.0, clock=clock, sleep=sleep)
    assert clock() >= 5.0


def test_the_example_rules_file_reads_and_bad_rules_name_the_rule_and_key():
    rules = load_rules(ROOT / "examples" / "monitor" / "rules.toml")
    assert [r.kind for r in rules] == ["rise", "at_bound", "saturation", "friction_gap", "tracking_error"]
    assert rules[0].threshold == 1.2 and rules[4].modes == (0, 1, 2) and rules[4].threshold == 0.01
    bad = [
        ({"rule": [{"name": "a", "kind": "rise", "estimate": "sigma1_hat"}]}, "rule 'a': kind 'rise' needs 'factor'"),
        ({"rule": [{"name": "a", "kind": "drift"}]}, "kind 'drift' is not one of"),
        ({"rule": [{"name": "a", "kind": "saturation", "share": 2.0}]}, "share must be a finite number >= 0 and <= 1"),
        ({"rule": [{"name": "a", "kind": "at_bound", "estimate": "z_hat"}]}, "estimate 'z_hat' is not one of"),
        ({"rule": [{"name": "a", "kind": "friction_gap", "level": 1.0, "lvl": 2}]}, "unknown key 'lvl'"),
        ({"rules": []}, "unknown key 'rules'"),
    ]
    for data, message in bad:
        with pytest.raises(RulesError, match=message.replace("(", r"\(")):
            parse_rules(data, "rules.toml")


def test_the_command_prints_alarms_and_exits_1(run6, tmp_path):
    rules = tmp_path / "rules.toml"
    rules.write_text('[[rule]]\nname = "gap"\nkind = "friction_gap"\nlevel = 1.0\n')
    alarms = tmp_path / "alarms.jsonl"
    args = ["monitor", str(run6), "--out", str(tmp_path / "out"), "--rules", str(rules), "--alarms", str(alarms)]
    result = CliRunner().invoke(app, [*args, "--window", "1"])
    assert result.exit_code == 1, result.output
    assert "alarm: gap at t = " in result.output and "1 alarm fired" in result.output
    assert "finished; 6000 messages from 60 complete chunks" in result.output
    assert json.loads(alarms.read_text().splitlines()[0])["rule"] == "gap"
    refused = CliRunner().invoke(app, ["monitor", str(run6), "--out", str(tmp_path / "o2"), "--alarms", str(run6)])
    assert refused.exit_code == 2 and "inputs are never overwritten" in refused.output
    bag = tmp_path / "bag-to-come"  # rosbag2 has not made it yet: an output inside would join it
    refused = CliRunner().invoke(app, ["monitor", str(bag), "--out", str(bag / "out")])
    assert refused.exit_code == 2 and "lies inside the recording" in refused.output


def test_the_status_line_is_drawn_on_a_terminal_and_left_out_on_a_pipe():
    import io

    from lugretool.cli.monitor import ConsoleView
    from lugretool.monitor.live import LiveStatus
    from lugretool.monitor.status import format_status

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    status = LiveStatus(12.34, 12.0, 0.34, {"sigma0_hat": 4500.0, "sigma1_hat": 93.1, "sigma2_hat": 89.9}, 2, 1)
    line = format_status(status)
    assert line == (
        "recorded 12.3 s | processed 12.0 s | lag 0.34 s | sigma0_hat 4500 N/m | sigma1_hat 93.1 N s/m | "
        "sigma2_hat 89.9 N s/m | adaptive | 1 alarm"
    )
    clock = iter([0.0, 0.1, 1.0])
    for err in (Terminal(), io.StringIO()):
        view = ConsoleView(io.StringIO(), err, clock=lambda: next(clock, 2.0))
        view.phase("following rec.mcap")
        for _ in range(3):
            view.status(status)
        view.phase("recording finished")
        text = err.getvalue()
        if isinstance(err, Terminal):  # drawn at 0 s and 1 s, not at 0.1 s (4 redraws a second at most)
            assert text.count("\r\x1b[2K" + line[:40]) == 2
        else:
            assert text == "following rec.mcap\nrecording finished\n"

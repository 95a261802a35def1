"""Validation: a plant scored on recorded runs (inverse model, pressure model, closed loop)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from lugretool.check import check
from lugretool.cli import app
from lugretool.commands.simulate import simulate_command
from lugretool.commands.validate import validate_command
from lugretool.control import plant_vector, valve_arrays
from lugretool.errors import LogError, UsageError
from lugretool.logs import BenchLog, iter_raw_messages, read_log, write_log
from lugretool.model.pneumatics import chamber_pressure_rates
from lugretool.model.valve import chamber_flows
from lugretool.params import preset, save_setup
from lugretool.report.validatereport import VALIDATION_TOPIC
from lugretool.validate import validate
from lugretool.validate.inverse import friction_along, predict_force
from lugretool.validate.pressure import predict_pressures
from lugretool.validate.runs import validation_setup


@pytest.fixture(scope="module")
def simulated_log(tmp_path_factory):
    """A 6 s tracking run of gain set 5 on the preset bench (noise on, seed 3), compensating
    from 1 s and adapting from 2 s, so that all three modes are in it."""
    base = preset("sobczyk2016")
    controller = dataclasses.replace(base.controller, compensation_start=1.0, adaptation_start=2.0)
    directory = tmp_path_factory.mktemp("validate")
    controller_file = directory / "controller.toml"
    save_setup(dataclasses.replace(base, controller=controller), controller_file, groups=("controller",))
    simulate_command(directory / "sim", gain_set="5", duration=6.0, controller_file=controller_file, seed=3)
    return directory / "sim" / "gain_set_5" / "log.mcap"


def _scaled_valve(plant, factor):
    valve = plant.valve
    changes = {
        n: dataclasses.replace(getattr(valve, n), max_flow=factor * getattr(valve, n).max_flow)
        for n in ("fill_1", "exhaust_1", "fill_2", "exhaust_2")
    }
    return dataclasses.replace(plant, valve=dataclasses.replace(valve, **changes))


def _fits(result):
    return {(r["level"], r["channel"]): r["fit_percent"] for r in result.rows()}


def _tracking_rmse_gap(wrong, right):
    """(RMSE of ``wrong`` - RMSE of ``right``) / std of the measured tracking error: what
    fit % differences were, for the tracking error, which has an RMSE only (its mean is ~0)."""
    level = right.levels["closed_loop"]
    measured = level.measured["tracking_error"][right.time >= right.time[0] + right.init_window]
    gap = wrong.levels["closed_loop"].scores["tracking_error"].rmse - level.scores["tracking_error"].rmse
    return gap / np.std(measured)


def _setup_for(log, plant):
    from lugretool.validate.runs import validation_setup

    setup, _, _ = validation_setup(log, preset("sobczyk2016").replace(plant=plant), "test", None)
    return setup


def test_a_log_validates_against_the_plant_it_was_simulated_from(simulated_log):
    """Issue 10 acceptance: fit >= 99 % on position and on pressures against the same plant."""
    log = read_log(simulated_log)
    plant = preset("sobczyk2016").plant
    fits = _fits(validate(log, _setup_for(log, plant)))
    assert fits[("closed_loop", "position")] >= 99.0
    for channel in ("pressure_1", "pressure_2"):
        assert fits[("pressure", channel)] >= 99.0
        assert fits[("closed_loop", channel)] >= 99.0
    # with ideal sensors the re-simulated loop still predicts the position
    quiet = _fits(validate(log, _setup_for(log, plant), levels=("closed_loop",), noise="off"))
    assert quiet[("closed_loop", "position")] >= 99.0
    assert quiet[("closed_loop", "position")] < fits[("closed_loop", "position")]


def test_a_wrong_plant_scores_clearly_lower(simulated_log):
    log = read_log(simulated_log)
    plant = preset("sobczyk2016").plant
    right_result = validate(log, _setup_for(log, plant))
    right = _fits(right_result)
    f = plant.friction
    heavy = dataclasses.replace(
        plant,
        friction=dataclasses.replace(
            f, coulomb_friction=1.5 * f.coulomb_friction, static_friction=1.5 * f.static_friction
        ),
    )
    wrong_result = validate(log, _setup_for(log, heavy))
    wrong = _fits(wrong_result)
    # 50 % more Coulomb and static friction: about 30 N of a +-150 N force
    assert wrong[("inverse", "force")] < right[("inverse", "force")] - 10.0
    # the tracking error has no fit % (its mean is about zero): its RMSE grows by more than a
    # tenth of the measured error's spread (what a 10-point lower fit was)
    assert math.isnan(wrong[("closed_loop", "tracking_error")])
    assert _tracking_rmse_gap(wrong_result, right_result) > 0.1
    # the pressure model does not depend on friction
    assert wrong[("pressure", "pressure_1")] == pytest.approx(right[("pressure", "pressure_1")], abs=1e-9)
    slow = _fits(validate(log, _setup_for(log, _scaled_valve(plant, 0.7))))
    for channel in ("pressure_1", "pressure_2"):
        assert slow[("pressure", channel)] < right[("pressure", channel)] - 5.0
        assert slow[("closed_loop", channel)] < right[("closed_loop", channel)] - 5.0


def test_lugre_inverse_model_at_constant_velocity_matches_the_closed_form():
    """Original LuGre at constant v0 > 0 from z = 0 (docs/model.md eqs. 7-9): zd = v0 (1 - z/g)
    gives z = g (1 - e), e = exp(-v0 t / g), and f = sigma0 g (1 - e) + sigma1 v0 e + sigma2 v0
    with g = (Fc + (Fs - Fc) exp(-(v0/vs)^2)) / sigma0."""
    plant = preset("sobczyk2016").plant
    f = plant.friction
    assert f.model == "lugre"
    v0 = 0.01  # half a Stribeck velocity: the hump matters
    time = np.arange(4001) * 1e-3
    g = (
        f.coulomb_friction + (f.static_friction - f.coulomb_friction) * math.exp(-((v0 / f.stribeck_velocity) ** 2))
    ) / f.sigma0
    e = np.exp(-v0 * time / g)
    expected = f.sigma0 * g * (1 - e) + f.sigma1 * v0 * e + f.sigma2 * v0
    got = friction_along(plant, time, np.full(time.size, v0), "lugre", substeps=4)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)
    # g / v0 = 0.145 s, so 4 s are 28 time constants: the steady value is the static map
    assert got[-1] == pytest.approx(g * f.sigma0 + f.sigma2 * v0, rel=1e-9)


def test_static_inverse_model_on_a_constant_acceleration_ramp():
    """y = a0 t^2 / 2: v = a0 t, so F = M a0 + Fc + (Fs - Fc) exp(-(v/vs)^2) + sigma2 v for v > 0."""
    plant = preset("sobczyk2016").plant
    f, mass = plant.friction, plant.cylinder.moving_mass
    a0 = 0.4
    time = np.arange(1, 501) * 1e-3
    velocity = a0 * time
    expected = (
        mass * a0
        + f.coulomb_friction
        + (f.static_friction - f.coulomb_friction) * np.exp(-((velocity / f.stribeck_velocity) ** 2))
        + f.sigma2 * velocity
    )
    got = predict_force(plant, time, velocity, np.full(time.size, a0), "static")
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    # first sample: v = 4e-4 m/s, far below vs: nearly the static friction
    assert got[0] == pytest.approx(3.66 * 0.4 + 75.0 - 10.7 * (0.02**2) + 89.9 * 4e-4, rel=1e-3)


def test_inverse_level_on_a_synthetic_constant_speed_log():
    """A log moving at 0.05 m/s whose A (p1 - p2) is exactly the LuGre force of the closed form:
    the inverse level predicts it (after the window) to the differentiation's accuracy."""
    plant = preset("sobczyk2016").plant
    f = plant.friction
    v0 = 0.05
    time = np.arange(3000) * 1e-3
    g = (
        f.coulomb_friction + (f.static_friction - f.coulomb_friction) * math.exp(-((v0 / f.stribeck_velocity) ** 2))
    ) / f.sigma0
    e = np.exp(-v0 * time / g)
    force = f.sigma0 * g * (1 - e) + f.sigma1 * v0 * e + f.sigma2 * v0
    p2 = np.full(time.size, 3e5)
    p1 = p2 + force / plant.cylinder.area
    columns = {"position": 0.2 + v0 * time, "pressure_1": p1, "pressure_2": p2}
    log = BenchLog(np.rint(time * 1e9).astype(np.int64), columns, source="synthetic.csv")
    result = validate(log, preset("sobczyk2016"), init_window=0.0)
    assert set(result.levels) == {"inverse", "pressure", "closed_loop"}
    assert result.levels["inverse"].ran and not result.levels["pressure"].ran
    assert "valve_command" in result.levels["pressure"].skipped
    assert "position_ref" in result.levels["closed_loop"].skipped
    scores = result.levels["inverse"].scores["force"]
    # the force rises from (sigma1 + sigma2) v0 = 12.0 N to 67.9 N within 0.1 s; the zero-phase
    # derivatives of a ramp are exact but for rounding
    assert force[0] == pytest.approx((150.0 + 89.9) * 0.05, rel=1e-12)
    assert scores.fit_percent > 99.999
    assert scores.rmse < 1e-4
    # after 0.5 s the force is constant to 1e-8 N: its fit says nothing, its RMSE still does
    late = validate(log, preset("sobczyk2016"), init_window=0.5).levels["inverse"].scores["force"]
    assert late.rmse < 1e-4 and late.relative_error < 1e-4


def _reference_pressures(plant, time, position, command, p0):
    """solve_ivp (DOP853, rtol 1e-12) over each sample interval, position linear in it and the
    command held: the same inputs the pressure model takes, an independent integrator."""
    pv = plant_vector(plant)
    max_flow, fp, fu = valve_arrays(plant.valve)
    state = np.array(p0, dtype=float)
    out = [state.copy()]
    for k in range(time.size - 1):
        dt = time[k + 1] - time[k]
        v = (position[k + 1] - position[k]) / dt

        def rhs(s, x, k=k, v=v):
            y = position[k] + v * s
            q1, q2 = chamber_flows(
                command[k], x[0], x[1], max_flow, fp, fu, pv.supply_pressure, pv.atmospheric_pressure
            )
            return chamber_pressure_rates(
                y,
                v,
                x[0],
                x[1],
                q1,
                q2,
                pv.area,
                pv.stroke,
                pv.dead_volume_1,
                pv.dead_volume_2,
                pv.heat_ratio,
                pv.gas_constant,
                pv.temperature,
            )

        solution = solve_ivp(rhs, (0.0, dt), state, method="DOP853", rtol=1e-12, atol=1e-6)
        assert solution.success
        state = solution.y[:, -1]
        out.append(state.copy())
    return np.array(out)


def test_pressure_model_matches_solve_ivp():
    plant = preset("sobczyk2016").plant
    time = np.arange(301) * 1e-3
    position = 0.5 + 0.1 * np.sin(6.0 * time)
    command = 0.4 * np.sin(25.0 * time) + 0.1  # crosses the dead zone both ways
    p0 = (3.5e5, 4.2e5)
    p1, p2 = predict_pressures(plant, time, position, command, p0, substeps=16)
    expected = _reference_pressures(plant, time, position, command, p0)
    assert np.ptp(expected[:, 0]) > 1e5  # the pressures really move
    np.testing.assert_allclose(p1, expected[:, 0], rtol=1e-9)
    np.testing.assert_allclose(p2, expected[:, 1], rtol=1e-9)


def test_cli_writes_report_json_and_predictions_mcap(simulated_log, tmp_path):
    out = tmp_path / "out"
    args = ["validate", str(simulated_log), "--out", str(out), "--min-fit", "50", "--figures", "png"]
    done = CliRunner().invoke(app, args)
    assert done.exit_code == 0, done.output
    assert "closed_loop" in done.stdout and "pressure_1" in done.stdout
    log = read_log(simulated_log)
    result = validate(log, validation_setup(log, preset("sobczyk2016"), "preset", None)[0])
    data = json.loads((out / "validation.json").read_text())
    assert data["init_window"] == 1.0 and data["min_fit"] == 50.0
    by_channel = {(r["level"], r["channel"]): r for r in data["channels"]}
    assert set(by_channel) == set(_fits(result))
    for row in result.rows():
        assert by_channel[(row["level"], row["channel"])]["rmse"] == pytest.approx(row["rmse"], rel=1e-15)
    messages = [m for m in iter_raw_messages(out / "predictions.mcap") if m.topic == VALIDATION_TOPIC]
    assert [m.log_time for m in messages] == log.time_ns.tolist()
    # ROS 2 CDR with a ros2msg schema, profile ros2 and metadata, as the logs: one nested message
    # per level, decoded here by the stock decoder
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    frame = result.to_pandas()
    with open(out / "predictions.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        (schema,) = reader.get_summary().schemas.values()
        assert schema.encoding == "ros2msg" and schema.name.startswith("lugretool_msgs/msg/Validation")
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["lugretool.log"]["log"] == str(simulated_log)
        decoded = reader.iter_decoded_messages()
        sample = next(message for index, (_, _, _, message) in enumerate(decoded) if index == 2500)
    assert sample.closed_loop.position == frame["closed_loop.position.predicted"].iloc[2500]
    assert sample.pressure.pressure_1 == frame["pressure.pressure_1.predicted"].iloc[2500]
    fields = {f"{level}.{channel}" for level in sample.__slots__ for channel in getattr(sample, level).__slots__}
    assert fields == {f"{level}.{channel}" for level, channel in _fits(result)}
    for name in ("report.html", "report.md", "figures/closed_loop.png"):
        assert (out / name).stat().st_size > 0
    # one interactive figure per level that ran, the static one linked from both pages
    html = (out / "report.html").read_text()
    assert html.count("data-figure=") == len({level for level, _ in _fits(result)})
    assert (
        "<a href='figures/closed_loop.png'>" in html and "](figures/closed_loop.png)" in (out / "report.md").read_text()
    )


def test_min_fit_gate_exits_1_naming_the_channel(simulated_log):
    runner = CliRunner()
    # the inverse force fit is about 97 %: a 99.9 % gate fails and names the channel
    gated = runner.invoke(app, ["validate", str(simulated_log), "--levels", "inverse", "--min-fit", "99.9"])
    assert gated.exit_code == 1
    assert "inverse force fit" in gated.stderr and "is below the minimum of 99.9 %" in gated.stderr
    passed = runner.invoke(app, ["validate", str(simulated_log), "--levels", "inverse", "--min-fit", "90"])
    assert passed.exit_code == 0, passed.output
    # --gate: only the pressures (99.8 %) are held to 99 %, the force (96.6 %) is reported only
    options = ["validate", str(simulated_log), "--levels", "inverse,pressure", "--min-fit", "99"]
    assert runner.invoke(app, options).exit_code == 1
    gated = runner.invoke(app, [*options, "--gate", "pressure.pressure_1,pressure_2"])
    assert gated.exit_code == 0, gated.output
    unknown = runner.invoke(app, [*options, "--gate", "closed_loop.position"])
    assert unknown.exit_code == 2 and "'closed_loop.position' is not scored" in unknown.stderr


def test_missing_channel_is_a_one_line_error_naming_it(tmp_path):
    time = np.arange(2000) * 1e-3
    path = write_log(
        {"time": time, "position": 0.5 + 0.01 * time, "pressure_1": np.full(2000, 3e5)}, tmp_path / "x.csv"
    )
    runner = CliRunner()
    done = runner.invoke(app, ["validate", str(path), "--levels", "pressure"])
    assert done.exit_code == 1
    lines = done.stderr.strip().splitlines()  # the phase's label, then the one-line error
    assert len(lines) == 2 and lines[0] == "validating" and "valve_command" in lines[1] and str(path) in lines[1]
    # no level can run: each reason is named
    with pytest.raises(LogError, match="'pressure_2'.*'valve_command'.*'position_ref'"):
        validate(read_log(path), preset("sobczyk2016"))
    no_position = write_log({"time": time, "pressure_1": np.full(2000, 3e5)}, tmp_path / "y.csv")
    done = runner.invoke(app, ["validate", str(no_position)])
    assert done.exit_code == 1 and "'position'" in done.stderr
    assert done.stderr.strip().splitlines()[:-1] == ["validating"]  # the phase's label, then the error
    with pytest.raises(UsageError, match="init window 5 s leaves no samples"):
        validate(read_log(path), preset("sobczyk2016"), init_window=5.0)


def test_check_runs_the_validate_operation(simulated_log, tmp_path):
    manifest = tmp_path / "manifest.toml"
    manifest.write_text(
        f"""
[[entry]]
name = "v"
operation = "validate"
logs = ["{simulated_log.as_posix()}"]
options = {{ levels = "pressure,closed_loop" }}
[entry.expect]
"closed_loop.position.fit_percent" = {{ value = 100.0, abs = 1.0, source = "acceptance" }}
"pressure.pressure_2.fit_percent" = {{ value = 100.0, abs = 1.0, source = "acceptance" }}
"""
    )
    outcome = check(manifest, allow_outside=True)  # the log lies in the fixture's own folder
    assert outcome.exit_code == 0, (outcome.errors, outcome.verdicts)
    assert "inverse.force.fit_percent" not in outcome.results["v"]


def test_blocked_piston_log_runs_the_pressure_model_only():
    """datasets/valve-test/log.mcap: the preset bench with the piston blocked at 0.5 m (its
    README). Its position only holds sensor noise (0.15 mm span), so the inverse model, whose
    force would be the stop's, is left out, and so is the closed loop of an open-loop run."""
    path = Path(__file__).resolve().parents[2] / "datasets" / "valve-test" / "log.mcap"
    result = validate_command([path]).results[str(path)]
    fits = _fits(result)
    assert set(fits) == {("pressure", "pressure_1"), ("pressure", "pressure_2")}
    assert min(fits.values()) >= 99.0
    assert "moving piston" in result.levels["inverse"].skipped
    assert "valve-test run" in result.levels["closed_loop"].skipped


def test_a_log_at_another_rate_is_simulated_on_the_control_grid(simulated_log, tmp_path):
    """Every other sample of the 1 kHz log (500 Hz): the loop runs at its 1 ms period on the
    reference interpolated between the logged samples, and is sampled back at the log's own time
    stamps. The position is still predicted (the common-mode pressure, which the loop does not
    hold, is not: the interpolated reference differs by up to 1e-6 m from the recorded one)."""
    log = read_log(simulated_log)
    half = BenchLog(log.time_ns[::2], {k: v[::2] for k, v in log.columns.items()}, "half", parameters=log.parameters)
    result = validate(half, _setup_for(log, preset("sobczyk2016").plant))
    assert any("interpolated onto the control period" in note for note in result.levels["closed_loop"].notes)
    fits = _fits(result)
    assert fits[("closed_loop", "position")] >= 99.0
    assert result.levels["closed_loop"].predicted["position"].size == half.time_ns.size
    # the pressure model holds each logged command for 2 ms, but the controller changed it
    # every 1 ms: half of the commands applied are missing, and the pressures drift off
    full = _fits(validate(log, _setup_for(log, preset("sobczyk2016").plant), levels=("pressure",)))
    assert fits[("pressure", "pressure_1")] < full[("pressure", "pressure_1")] - 5.0


def test_controller_file_and_several_logs(simulated_log, tmp_path):
    """--controller replaces the controller the log carries (gain set 5, lambda 90 1/s, KD 30
    N s/m) in the closed loop; the preset's (gain set 1 of Table 1) is another loop."""
    log = read_log(simulated_log)
    own = validation_setup(log, preset("sobczyk2016"), "preset", None)[0]
    same_file, other_file = tmp_path / "same.toml", tmp_path / "other.toml"
    save_setup(own, same_file, groups=("controller",))
    other = dataclasses.replace(preset("sobczyk2016").controller, compensation_start=1.0, adaptation_start=2.0)
    assert (other.sliding_gain, other.damping_gain) != (own.controller.sliding_gain, own.controller.damping_gain)
    save_setup(dataclasses.replace(own, controller=other), other_file, groups=("controller",))
    # two logs (the same one twice) go to one directory each
    two = validate_command([simulated_log, simulated_log], out=tmp_path / "two", levels="pressure")
    for stem in ("1_log", "2_log"):
        assert (tmp_path / "two" / stem / "validation.json").exists()
    assert len(two.results) == 2
    outcome = validate_command([simulated_log], levels="closed_loop")
    assert any(s.startswith("controller: the log's parameters, gain set 5") for s in outcome.sources), outcome.sources
    first = next(iter(outcome.results.values()))
    position = first.levels["closed_loop"].predicted["position"]
    same = validate_command([simulated_log], controller_file=same_file, levels="closed_loop")
    assert any(s.startswith(f"controller: {same_file}, gain set 5") for s in same.sources), same.sources
    np.testing.assert_array_equal(
        next(iter(same.results.values())).levels["closed_loop"].predicted["position"], position
    )
    changed = validate_command([simulated_log], controller_file=other_file, levels="closed_loop")
    assert _tracking_rmse_gap(next(iter(changed.results.values())), first) > 0.1


def test_validation_setup_takes_the_physical_plant_from_the_file(simulated_log, tmp_path):
    """The plant file gives cylinder, air, valve and friction; the log (written by simulate)
    gives how it was recorded and controlled: sensors, controller, simulation settings."""
    log = read_log(simulated_log)
    base = preset("sobczyk2016")
    friction = dataclasses.replace(base.plant.friction, coulomb_friction=50.0)
    sensors = dataclasses.replace(base.plant.sensors, cutoff_frequency=20.0)
    plant = base.replace(plant=dataclasses.replace(base.plant, friction=friction, sensors=sensors))
    setup, sources, where = validation_setup(log, plant, "plant.toml", None)
    assert setup.plant.friction.coulomb_friction == 50.0
    assert setup.plant.sensors.cutoff_frequency == log.parameters["sensors"]["cutoff_frequency"] == 60.0
    assert setup.controller.sliding_gain == log.parameters["controller"]["sliding_gain"] == 90.0
    assert where == "the log's parameters" and "sensors from the log's parameters" in sources
    bare = BenchLog(log.time_ns, dict(log.columns), "bare")  # carries no parameters
    setup, sources, where = validation_setup(bare, plant, "plant.toml", None)
    assert setup.plant.sensors.cutoff_frequency == 20.0
    # plant.toml holds no controller: the preset's gain set 1 is used, and the line says so
    assert where == "preset sobczyk2016 (neither the log nor plant.toml carries one)"


def test_inverse_level_prefers_a_force_channel():
    """With a force channel, the inverse model is compared with it, not with A (p1 - p2)."""
    plant = preset("sobczyk2016").plant
    time = np.arange(2000) * 1e-3
    velocity = np.full(time.size, 0.3)  # 15 vs: the Stribeck hump has gone, exp(-225) = 0
    force = friction_along(plant, time, velocity, "static")
    assert force[0] == pytest.approx(64.3 + 89.9 * 0.3, rel=1e-12)
    columns = {"position": 0.1 + 0.3 * time, "force": force, "pressure_1": np.full(time.size, 4e5)}
    columns["pressure_2"] = columns["pressure_1"]  # A (p1 - p2) = 0 would fit nothing
    log = BenchLog(np.rint(time * 1e9).astype(np.int64), columns, source="forced.csv")
    result = validate(log, preset("sobczyk2016"), levels=("inverse",), friction="static", init_window=0.0)
    scores = result.levels["inverse"].scores["force"]
    # 90 N of force, matched but for the rounding in the derivatives of the ramp
    assert scores.rmse < 1e-4
    assert "the force channel" in result.levels["inverse"].notes[0]


def test_validate_says_which_controller_and_schedule_and_takes_the_schedule_options(simulated_log, tmp_path):
    """Issue 26: the controller and the schedule, and where they came from, in the terminal
    lines and validation.json; --compensation-start/--adaptation-start replace the mode channel."""
    outcome = validate_command([simulated_log], levels="closed_loop")
    line = next(s for s in outcome.sources if s.startswith("controller: "))
    assert line == (
        "controller: the log's parameters, gain set 5 (lambda 90 1/s, KD 30 N s/m); "
        "schedule from the log's mode channel"
    )
    given = validate_command(
        [simulated_log], levels="closed_loop", compensation_start=2.0, adaptation_start=3.0, out=tmp_path / "v"
    )
    line = next(s for s in given.sources if s.startswith("controller: "))
    assert line.endswith("schedule 2/3 s (given: --compensation-start/--adaptation-start)")
    level = next(iter(given.results.values())).levels["closed_loop"]
    assert "Schedule given: compensation 2 s, adaptation 3 s" in level.notes
    # the loop adapts a second later than the recording did: the prediction differs
    first = next(iter(outcome.results.values())).levels["closed_loop"]
    assert np.max(np.abs(level.predicted["sigma0_hat"] - first.predicted["sigma0_hat"])) > 0
    data = json.loads((tmp_path / "v" / "validation.json").read_text())
    assert line in data["sources"]
    with pytest.raises(UsageError, match="--compensation-start"):
        validate_command([simulated_log], compensation_start=5.0, adaptation_start=3.0)

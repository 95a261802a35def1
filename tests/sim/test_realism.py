"""Bench realism terms: servovalve spool dynamics, loop delay and pressure quantization.

Each is held to the scipy solve_ivp reference (lugretool.sim.reference, DOP853 at rtol 1e-11)
on the same command sequence, or to a result derived by hand.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from lugretool.errors import ParameterError, SimulationError
from lugretool.model.valve import spool_motion, spool_rates, spool_regime
from lugretool.params import load_setup, preset, save_setup
from lugretool.sim import scenarios
from lugretool.sim.inputs import initial_plant_state
from lugretool.sim.reference import reference_trajectory
from lugretool.sim.run import replace_substeps, simulate


def _realistic(setup, frequency=40.0, damping=0.6, rate_limit=25.0, delay=2, pressure_step=100.0):
    valve = dataclasses.replace(
        setup.plant.valve, spool_frequency=frequency, spool_damping=damping, spool_rate_limit=rate_limit
    )
    sensors = dataclasses.replace(setup.plant.sensors, loop_delay=delay, pressure_resolution=pressure_step)
    return dataclasses.replace(setup, plant=dataclasses.replace(setup.plant, valve=valve, sensors=sensors))


@pytest.fixture(scope="module")
def setup():
    return preset("sobczyk2016")


def test_realism_terms_match_solve_ivp_reference(setup):
    """Spool (40 Hz, zeta 0.6, 25 /s rate limit), 2-period delay and 100 Pa pressure steps all
    on, at the default 2 substeps: the kernel's plant stays within 2e-8 m of the reference over
    1 s (1.8e-9 m measured).

    The spool makes the flows cross the valve's dead-zone kinks and the rate limit within a
    step, and the piston reverses; the kernel steps to each crossing and reversal and moves the
    spool exactly, so RK4 keeps its order (stepping straight across them it was 5.5e-4 m here).
    """
    bench = _realistic(setup)
    assert bench.simulation.substeps == 2
    scenario = scenarios.tracking(duration=1.0)
    result = simulate(bench, scenario, seed=5)
    states = reference_trajectory(bench, result["valve_command"], initial_plant_state(bench, scenario.initial_position))
    assert np.max(np.abs(states[:-1, 0] - result["true_position"])) < 2e-8
    assert np.max(np.abs(states[:-1, 2] - result["true_pressure_1"])) < 0.05
    assert np.max(np.abs(states[:-1, 3] - result["true_pressure_2"])) < 0.05
    # the run is not trivial: the piston moves and reverses, and the spool's rate limit is reached
    assert np.ptp(result["true_position"]) > 0.1
    assert np.any(np.diff(np.sign(states[:, 1])) != 0)
    assert np.max(np.abs(np.diff(states[:, 5]))) / bench.controller.control_period == pytest.approx(25.0, rel=1e-3)
    # the realism changes the run: a valve that follows the command at once tracks differently
    instant = simulate(setup, scenario, seed=5)
    assert np.max(np.abs(instant["true_position"] - result["true_position"])) > 1e-4


def test_spool_without_rate_limit_matches_reference(setup):
    """Spool alone (25 Hz, zeta 0.4: underdamped, overshoots past full opening), no delay, no
    quantization, 4 substeps: within 2e-8 m (2.7e-9 m measured). At the default 2 it is 3.1e-8 m:
    RK4's smooth truncation of the opening, which moves at up to 200 /s here."""
    bench = replace_substeps(_realistic(setup, 25.0, 0.4, math.inf, 0, 0.0), 4)
    scenario = scenarios.tracking(duration=1.0)
    result = simulate(bench, scenario, seed=2)
    states = reference_trajectory(bench, result["valve_command"], initial_plant_state(bench, scenario.initial_position))
    assert np.max(np.abs(states[:-1, 0] - result["true_position"])) < 2e-8
    assert np.max(np.abs(states[:-1, 5])) > 1.0  # the spool moves, beyond full opening


def test_spool_rates_by_hand():
    """x'' = wn^2 (u - x) - 2 zeta wn x'; at the rate limit a further push is cut to 0."""
    wn = 2.0 * math.pi * 50.0
    assert spool_rates(1.0, 0.0, 0.0, wn, 0.7, math.inf) == (0.0, wn * wn)
    assert spool_rates(3.0, 0.5, 0.0, wn, 0.7, math.inf) == (0.0, wn * wn * 0.5)  # command clipped to 1
    rate, accel = spool_rates(0.0, 0.0, 2.0, wn, 0.7, math.inf)
    assert (rate, accel) == (2.0, pytest.approx(-2.0 * 0.7 * wn * 2.0))
    assert spool_rates(1.0, 0.0, 10.0, wn, 0.7, 10.0) == (10.0, 0.0)
    assert spool_rates(-1.0, 0.0, 10.0, wn, 0.7, 10.0)[1] < 0.0  # braking is not limited
    assert spool_rates(-1.0, 0.0, -12.0, wn, 0.7, 10.0) == (-10.0, 0.0)


def test_loop_delay_shifts_the_applied_command_by_whole_periods(setup):
    """Open loop (piston blocked): with a delay of d periods the valve sees nothing for d
    periods, then the same commands, so the true pressures are the undelayed ones d samples
    later, exactly (the same arithmetic on the same inputs)."""
    scenario = scenarios.valve_test(commands=(0.4, 0.7))
    base = simulate(setup, scenario, noise=False)
    for delay in (1, 3):
        delayed = simulate(_realistic(setup, math.inf, 0.7, math.inf, delay, 0.0), scenario, noise=False)
        np.testing.assert_array_equal(delayed["valve_command"], base["valve_command"])
        for name in ("true_pressure_1", "true_pressure_2"):
            np.testing.assert_array_equal(delayed[name][delay:], base[name][:-delay])
            np.testing.assert_array_equal(delayed[name][: delay + 1], base[name][0])


def test_delay_survives_the_chunks_of_a_long_run(setup, monkeypatch):
    """The commands in flight carry over from one kernel call to the next."""
    import lugretool.sim.run as run

    bench = _realistic(setup, 60.0, 0.7, math.inf, 3, 0.0)
    scenario = scenarios.tracking(duration=0.5)
    whole = simulate(bench, scenario, seed=4)
    monkeypatch.setattr(run, "CHUNK_SECONDS", 0.0137)
    chunked = simulate(bench, scenario, seed=4)
    for name in ("true_position", "true_pressure_1", "valve_command"):
        np.testing.assert_array_equal(chunked[name], whole[name])


def test_pressure_quantization(setup):
    """Measured pressure = step * round((true + 300 Pa * draw) / step), the draws being the
    run's standard normal generator (columns: position, pressure 1, pressure 2)."""
    step = 250.0
    bench = _realistic(setup, math.inf, 0.7, math.inf, 0, step)
    scenario = scenarios.tracking(duration=1.0)
    result = simulate(bench, scenario, seed=7)
    draws = np.random.default_rng(7).standard_normal((scenario.times.size, 3))
    for column, name in ((1, "pressure_1"), (2, "pressure_2")):
        expected = step * np.round((result[f"true_{name}"] + 300.0 * draws[:, column]) / step)
        np.testing.assert_array_equal(result[name], expected)
    ideal = simulate(bench, scenario, noise=False)
    np.testing.assert_array_equal(ideal["pressure_1"], ideal["true_pressure_1"])


@pytest.mark.parametrize(
    ("group", "line", "message"),
    [
        ("valve", "spool_frequency = 0.0", "valve.spool_frequency 0 Hz must be a number > 0 (inf = off)"),
        ("valve", "spool_damping = 0.0", "valve.spool_damping 0 must be a finite number > 0"),
        ("valve", "spool_rate_limit = -1.0", "valve.spool_rate_limit -1 1/s must be a number > 0"),
        ("sensors", "loop_delay = 1.5", "[sensors] loop_delay must be an integer, got 1.5"),
        ("sensors", "loop_delay = -1", "sensors.loop_delay -1 periods must be an integer in 0..10000"),
        ("sensors", "pressure_resolution = -5.0", "sensors.pressure_resolution -5 Pa must be a finite number >= 0"),
    ],
)
def test_bad_realism_values_name_the_file_and_field(setup, tmp_path, group, line, message):
    path = save_setup(setup, tmp_path / "bench.toml", groups=(group,))
    key = line.split(" = ")[0]
    lines = [line if old.startswith(f"{key} = ") else old for old in path.read_text().splitlines()]
    assert line in lines
    path.write_text("\n".join(lines))
    with pytest.raises(ParameterError) as info:
        load_setup(path)
    assert message in str(info.value)
    assert str(path) in str(info.value)


def test_files_without_the_realism_keys_load_with_them_off(setup, tmp_path):
    """A parameter file written before these keys existed: the terms are off; and a file with
    them on reads back exactly."""
    path = save_setup(setup, tmp_path / "old.toml", groups=("valve", "sensors"))
    old = "\n".join(
        line
        for line in path.read_text().splitlines()
        if not line.startswith(("spool_", "loop_delay", "pressure_resolution"))
    )
    path.write_text(old)
    loaded = load_setup(path)
    assert loaded.plant.valve.spool_frequency == math.inf
    assert loaded.plant.valve.spool_rate_limit == math.inf
    assert loaded.plant.sensors.loop_delay == 0
    assert loaded.plant.sensors.pressure_resolution == 0.0
    assert loaded == setup
    bench = _realistic(setup)
    save_setup(bench, tmp_path / "bench.toml")
    assert load_setup(tmp_path / "bench.toml") == bench


def test_a_spool_too_fast_for_the_step_asks_for_substeps(setup):
    """wn h = 2 pi 1000 Hz * 0.5 ms = 3.1: the spool settles within a step, which the RK4
    stages (at 0, h/2 and h) cannot resolve; at 3 substeps (2.09) it runs."""
    fast = _realistic(setup, 1000.0, 0.7, math.inf, 0, 0.0)
    with pytest.raises(
        SimulationError,
        match=r"valve.spool_frequency 1000 Hz is too fast for 2 RK4 substeps.*simulation.substeps to at least 3",
    ):
        simulate(fast, scenarios.tracking(duration=0.1))
    simulate(replace_substeps(fast, 3), scenarios.tracking(duration=0.1))


@pytest.mark.parametrize("damping", [0.4, 1.0, 2.5])
def test_spool_motion_is_the_exact_solution_of_spool_rates(damping):
    """spool_motion against solve_ivp of spool_rates (the equation it solves) at rtol 1e-12:
    under-, critically and over-damped, from a moving spool."""
    wn, ub, x0, v0, t = 2 * math.pi * 30.0, 0.7, -0.2, 15.0, 0.012
    ref = solve_ivp(
        lambda _t, s: spool_rates.py_func(ub, s[0], s[1], wn, damping, math.inf),
        (0.0, t),
        [x0, v0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
    )
    x, v = spool_motion.py_func(ub, x0, v0, t, wn, damping, math.inf)
    assert x == pytest.approx(ref.y[0, -1], abs=1e-11)
    assert v == pytest.approx(ref.y[1, -1], abs=1e-9)


def test_spool_motion_at_the_rate_limit_by_hand():
    # held at +5 /s while the acceleration pushes further: xs = x0 + 5 t, derived by hand
    wn = 2 * math.pi * 40.0
    assert spool_motion.py_func(1.0, -0.5, 5.0, 0.01, wn, 0.6, 5.0) == (-0.5 + 5.0 * 0.01, 5.0)
    # at the limit but decelerating (the command is behind the spool): the linear solution
    x, v = spool_motion.py_func(-1.0, 0.5, 5.0, 0.001, wn, 0.6, 5.0)
    assert v < 5.0 and x < 0.5 + 5.0 * 0.001


def test_spool_regime_changes_at_each_kink(setup):
    """The pieces of spool_regime: sign of xs, each running process's dead-zone edge (the root
    of its command cubic), |xs| = 1, and the rate limit."""
    from lugretool.model.valve import cubic_row

    valve = setup.plant.valve
    fu = np.array([p.command_cubic for p in (valve.fill_1, valve.exhaust_1, valve.fill_2, valve.exhaust_2)])
    wn, limit = 2 * math.pi * 40.0, 25.0

    def regime(xs, xr=0.0, command=0.0):
        return spool_regime.py_func(command, xs, xr, wn, 0.6, limit, fu)

    edge = brentq(lambda m: cubic_row.py_func(fu, 0, m), 0.0, 0.5)  # fill_1's dead-zone edge
    assert regime(edge * 0.999) != regime(edge * 1.001)
    assert regime(0.0) != regime(1e-9) != regime(-1e-9)
    assert regime(0.999) != regime(1.0)
    assert regime(0.5, limit, 1.0) != regime(0.5, limit * 0.999, 1.0)  # held at the limit, or not
    assert regime(0.5, limit, 0.0) == regime(0.5, limit * 0.999, 0.0)  # decelerating: not held


def test_a_fast_spool_keeps_rk4s_fourth_order(setup):
    """A free 100 Hz spool (zeta 0.7, no rate limit) at 2 substeps: its opening moves so fast
    within a 0.5 ms step that RK4's smooth truncation is 1e-6 m over 1 s. Halving the step
    divides it by about 2^4 = 16 (21.6 measured; 4 if a kink were stepped across), and 8 substeps
    bring it within 2e-8 m (1.3e-9 m measured)."""
    scenario = scenarios.tracking(duration=1.0)
    errors = []
    for substeps in (2, 4, 8):
        bench = replace_substeps(_realistic(setup, 100.0, 0.7, math.inf, 0, 0.0), substeps)
        result = simulate(bench, scenario, seed=5)
        states = reference_trajectory(
            bench, result["valve_command"], initial_plant_state(bench, scenario.initial_position)
        )
        errors.append(np.max(np.abs(states[:-1, 0] - result["true_position"])))
    assert errors[0] / errors[1] > 10.0, errors
    assert errors[2] < 2e-8, errors

"""The closed loop of a force-driven axis (lugretool.sim.axisloop) against an exact solution.

The reference solution integrates the same loop exactly: over each control period the drive
force is constant, so M v' = u - Fv v - Fc sign(v) is linear in each direction and solved in
closed form, with an event where v reaches 0 and the mass sticking while |u| <= Fc (Coulomb +
viscous, Fs = Fc). The reference is the first 3 s of the EMPS estimation set (qg of
DATA_EMPS.mat; A. Janot, M. Gautier, M. Brunot, "Data set and reference models of EMPS", 2019),
the plant its published IDIM-LS values, the controller its law (6) with the FIR velocity of
section 2.2 and a unit loop delay.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from lugretool.params.axis import ForcePlant, Mechanics, PositionController, StaticFriction
from lugretool.sim.axisloop import simulate_axis_loop

DATA = Path(__file__).resolve().parents[1] / "data" / "emps" / "DATA_EMPS.mat"
M, FV, FC, OFFSET = 95.1089, 203.5034, 20.3935, -3.1648  # the published IDIM-LS values
PLANT = ForcePlant(Mechanics(M, OFFSET), StaticFriction(coulomb_friction=FC, static_friction=FC, sigma2=FV))
CONTROLLER = PositionController("position_pd", 160.18, 243.45, 35.15065188248547, 10.0, 1e-3, (0.5, 0.5), 1)


@pytest.fixture(scope="module")
def reference():
    return np.asarray(scipy.io.loadmat(DATA)["qg"], float).ravel()[:3000]


def _exact_interval(x, v, u, h):
    """(x, v) after h [s] under the constant net force u [N], exactly."""
    rest = h
    while rest > 0:
        if v == 0.0:
            if abs(u) <= FC:
                return x, 0.0  # sticks for the rest of the period: friction balances u
            s = 1.0 if u > 0 else -1.0
        else:
            s = 1.0 if v > 0 else -1.0
        a = FV / M
        v_inf = (u - s * FC) / FV
        if v != 0.0 and s * v_inf < 0:  # decelerating towards v = 0: when does it get there?
            t_zero = -math.log(-v_inf / (v - v_inf)) / a
            if t_zero < rest:
                x += v_inf * t_zero + (v - v_inf) * (1 - math.exp(-a * t_zero)) / a
                v, rest = 0.0, rest - t_zero
                continue
        decay = math.exp(-a * rest)
        x += v_inf * rest + (v - v_inf) * (1 - decay) / a
        v = v_inf + (v - v_inf) * decay
        rest = 0.0
    return x, v


def _exact_loop(reference, delay=1):
    c = CONTROLLER
    x = v = 0.0
    previous_q = previous_filtered = 0.0
    pending = [0.0] * (delay + 1)
    positions, commands = [], []
    for qr in reference:
        filtered = 0.5 * x + 0.5 * previous_q
        command = c.position_gain * c.velocity_gain * (qr - x) - c.velocity_gain * (filtered - previous_filtered) / 1e-3
        command = min(max(command, -c.command_limit), c.command_limit)
        previous_q, previous_filtered = x, filtered
        pending[delay] = command
        applied = pending[0]
        pending[:delay] = pending[1:]
        positions.append(x)
        commands.append(applied)
        x, v = _exact_interval(x, v, c.output_gain * applied - OFFSET, 1e-3)
    return np.array(positions), np.array(commands)


def test_rk4_loop_converges_to_the_exact_solution(reference):
    exact_q, exact_nu = _exact_loop(reference)
    errors = {}
    for substeps in (10, 40):
        run = simulate_axis_loop(PLANT, CONTROLLER, reference, substeps=substeps)
        errors[substeps] = (np.max(np.abs(run.position - exact_q)), np.max(np.abs(run.command - exact_nu)))
    # 10 steps per period: within 0.1 um and 10 mV of the exact loop (measured 8.7e-8 m and
    # 5.3 mV over the whole 24.8 s set)
    assert errors[10][0] < 1e-7 and errors[10][1] < 0.01
    # first order at the reversals (sign(v) is stepped through): 4x the steps, about 4x smaller
    assert errors[40][0] < 0.5 * errors[10][0] and errors[40][1] < 0.5 * errors[10][1]
    assert np.max(np.abs(exact_nu)) > 1.0  # the loop does work: volts, not noise


def test_loop_law_and_delay_by_hand():
    """A step of 1 mm from rest: nu_0 = kp kv 1e-3 = 39.0 V, saturated at 10 V, applied one
    period later (0 V over the first); with no delay it is applied at once."""
    step = np.full(5, 1e-3)
    plant = dataclasses.replace(PLANT, mechanics=Mechanics(M, 0.0))  # no force at all in period 0
    run = simulate_axis_loop(plant, CONTROLLER, step)
    assert run.command[0] == 0.0 and run.command[1] == 10.0
    assert run.force[1] == pytest.approx(10.0 * 35.15065188248547, rel=1e-15)
    assert run.position[1] == 0.0  # nothing moved in the first period: no force then
    undelayed = simulate_axis_loop(plant, dataclasses.replace(CONTROLLER, loop_delay=0), step)
    assert undelayed.command[0] == 10.0


def test_an_external_force_acts_as_a_negative_offset(reference):
    """M a = gtau nu + F_ext - f(v) - offset: a constant external force of 5 N moves the axis as
    an offset of -5 N more does."""
    pushed = simulate_axis_loop(PLANT, CONTROLLER, reference[:500], external_force=np.full(500, 5.0))
    shifted = dataclasses.replace(PLANT, mechanics=Mechanics(M, OFFSET - 5.0))
    same = simulate_axis_loop(shifted, CONTROLLER, reference[:500])
    np.testing.assert_allclose(pushed.position, same.position, rtol=0, atol=1e-15)
    assert np.max(np.abs(pushed.position - simulate_axis_loop(PLANT, CONTROLLER, reference[:500]).position)) > 1e-7


def test_simulate_runs_a_force_driven_plant_with_its_controller(tmp_path):
    from lugretool.commands.simulate import simulate_command
    from lugretool.errors import UsageError
    from lugretool.logs import read_log
    from lugretool.params.axis import save_force_plant

    plant_file = save_force_plant(PLANT, tmp_path / "emps.toml")
    controller_file = Path(__file__).resolve().parents[2] / "datasets" / "emps" / "controller.toml"
    outcome = simulate_command(
        tmp_path / "run", plant_file=plant_file, controller_file=controller_file, trajectory="step", duration=2.0
    )
    log = read_log(tmp_path / "run" / "log.mcap")
    assert {"position", "position_ref", "force"} <= set(log.columns) and len(log) == 2000
    error = log["position"] - log["position_ref"]
    # metrics.json and the terminal line come from the same run as the log
    assert f"rms tracking error {1e3 * np.sqrt(np.mean(error**2)):.4g} mm" in outcome.lines[0]
    assert np.max(np.abs(log["force"])) <= 10.0 * CONTROLLER.output_gain + 1e-9  # the 10 V saturation
    with pytest.raises(UsageError, match="give --controller a position controller file"):
        simulate_command(tmp_path / "bad", plant_file=plant_file)

"""The simulator against independent solutions of the same equations."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gear_env import (
    ConstantLoad,
    SawtoothLoad,
    Scenario,
    Sensor,
    SolverSettings,
    ToothBreakage,
    ToothCrack,
    Transmission,
    simulate,
    simulate_batch,
)
from gear_env.physics.dynamics import ModalForm, damping_matrix, mass_matrix, stiffness_matrix, torque_direction
from gear_env.physics.exact import exact_velocities
from gear_env.physics.mesh import MeshStiffness
from gear_env.physics.params import Gearbox


def test_exact_propagation_equals_solve_ivp_restarted_at_each_switch():
    """Physical-coordinate ODE, tight tolerances, integrated between stiffness switches.

    Constant mesh rate (phase linear in t) and a torque ramp (linear): 6 ms,
    about 5 switches. solve_ivp at rtol 1e-11 is the reference.
    """
    g = Gearbox()
    mf = ModalForm.from_gearbox(g)
    mesh = MeshStiffness.from_gearbox(g)
    m, c, e = mass_matrix(g), damping_matrix(g), torque_direction(g)
    minv = np.linalg.inv(m)
    rate, phase0 = 435.0, 0.37  # mesh cycles per second, phase at t = 0
    torque = lambda t: 15.0 + 800.0 * t  # noqa: E731
    t_nodes = np.linspace(0.0, 0.006, 601)
    eta0 = mf.static_deflection(mesh.mean, torque(0.0))
    v_exact = exact_velocities(g, mesh, t_nodes, phase0 + rate * t_nodes, torque(t_nodes), eta0)

    breaks = np.arange(0, 4) [:, None] + mesh.breaks[None, :-1]
    t_switch = np.sort((breaks.ravel() - phase0) / rate)
    t_switch = t_switch[(t_switch > 0) & (t_switch < t_nodes[-1])]
    edges = np.concatenate([[0.0], t_switch, [t_nodes[-1]]])
    y = np.concatenate([mf.shapes @ eta0, np.zeros(8)])
    v_ref = np.empty((t_nodes.size, 4))
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        kg = mesh.sample(phase0 + rate * 0.5 * (a + b))
        k = stiffness_matrix(g, kg)

        def rhs(t, y, k=k):
            return np.concatenate([y[8:], minv @ (e * torque(t) - c @ y[8:] - k @ y[:8])])

        inside = (t_nodes >= a) & (t_nodes <= b)
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-11, atol=1e-15, t_eval=t_nodes[inside])
        v_ref[inside] = sol.y[8:][[0, 1, 4, 5]].T
        y = sol.y[:, -1] if sol.t[-1] == b else solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-11,
                                                           atol=1e-15).y[:, -1]
    scale = np.abs(v_ref).max(axis=0)
    err = np.abs(v_exact - v_ref).max(axis=0) / scale
    assert err.max() < 1e-7, err


def test_newmark_at_the_default_step_is_within_1_percent_of_exact():
    """Sawtooth case, 0.1 s after 0.02 s of warm-up: measured 0.71 % relative RMS at the default step."""
    runs = {}
    for method in ("newmark", "exact"):
        solver = SolverSettings(method=method, warmup_s=0.02, start="static", contact=False)
        runs[method] = simulate(Scenario(load=SawtoothLoad(), duration_s=0.1, solver=solver)).acceleration
    err = np.linalg.norm(runs["newmark"] - runs["exact"], axis=1) / np.linalg.norm(runs["exact"], axis=1)
    assert np.all(err < 0.01), err
    assert np.all(err > 1e-4), "a vanishing error would mean the two routes are not independent"


def test_error_falls_at_second_order_with_the_tolerance():
    errors = []
    for tol in (4e-4, 1e-4):
        runs = {}
        for method in ("newmark", "exact"):
            solver = SolverSettings(method=method, warmup_s=0.01, max_frequency_error=tol, start="static",
                                    contact=False)
            runs[method] = simulate(Scenario(duration_s=0.05, solver=solver)).channel("y1")
        errors.append(np.linalg.norm(runs["newmark"] - runs["exact"]) / np.linalg.norm(runs["exact"]))
    # The frequency error scales with dt^2, so 4x tighter is 2x finer and ~4x smaller error.
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.3)


def _exact_on_grid(scenario: Scenario, factor: int, monkeypatch) -> np.ndarray:
    """The exact solver sampled at ``factor`` x the sensor rate instead of its 4 x."""
    with monkeypatch.context() as m:
        m.setattr(Scenario, "steps_per_sample", property(lambda self: factor))
        return simulate(scenario).acceleration


@pytest.mark.parametrize("fault", [None, ToothCrack(severity=0.5), ToothBreakage(severity=1.0)])
def test_exact_solution_does_not_depend_on_its_grid(fault, monkeypatch):
    """The propagation is exact at any step; only the output's cell means and their filtering see the grid.

    Sampled at 4 x the sensor rate (the default) the output is within 0.3 % RMS of the same
    solution at 64 x (measured 0.08-0.19 % on six scenarios), and the difference falls at second
    order (4 x per halving). The broken tooth has Kg = 0 on a segment, where real eigenvalues appear.
    """
    s = Scenario(load=SawtoothLoad(), fault=fault, duration_s=0.1,
                 solver=SolverSettings(method="exact", warmup_s=0.02, contact=False))
    assert s.steps_per_sample == 4
    ref = _exact_on_grid(s, 64, monkeypatch)
    err = [np.linalg.norm(_exact_on_grid(s, f, monkeypatch) - ref) / np.linalg.norm(ref) for f in (4, 8)]
    np.testing.assert_array_equal(_exact_on_grid(s, 4, monkeypatch), simulate(s).acceleration)
    assert err[0] < 3e-3, err
    assert err[0] / err[1] == pytest.approx(4.0, rel=0.35), err


def test_exact_and_newmark_agree_on_a_broken_tooth():
    """Kg = 0 on the single-pair zone of the broken tooth: Newmark at the default step (0.71 % on the
    healthy sawtooth) and the exact solver stay within 2 %."""
    runs = {}
    for method in ("newmark", "exact"):
        solver = SolverSettings(method=method, warmup_s=0.02, start="static", contact=False)
        s = Scenario(load=SawtoothLoad(), fault=ToothBreakage(severity=1.0), duration_s=0.1, solver=solver)
        runs[method] = simulate(s).acceleration
    err = np.linalg.norm(runs["newmark"] - runs["exact"], axis=1) / np.linalg.norm(runs["exact"], axis=1)
    assert np.all(err < 0.02), err


_STIFF = dict(block1_mass_kg=1.8 * 0.7, block2_mass_kg=2.5 * 0.7, pinion_inertia_kg_m2=2.7e-4 * 0.7,
              wheel_inertia_kg_m2=0.0027 * 0.7, bearing_stiffness_x1_N_per_m=2e8, bearing_stiffness_y1_N_per_m=2e8,
              bearing_stiffness_x2_N_per_m=2e8, bearing_stiffness_y2_N_per_m=2e8,
              mesh_stiffness_max_N_per_m=2.5e8 * 1.3, mesh_stiffness_min_N_per_m=1.25e8 * 1.3, contact_ratio=1.75,
              mesh_damping_ratio=0.02)
_SOFT = dict(block1_mass_kg=1.8 * 1.4, block2_mass_kg=2.5 * 1.4, bearing_stiffness_x1_N_per_m=5e7,
             bearing_stiffness_y1_N_per_m=5e7, bearing_stiffness_x2_N_per_m=5e7, bearing_stiffness_y2_N_per_m=5e7,
             mesh_stiffness_max_N_per_m=1.25e8 * 0.75 * 1.5, mesh_stiffness_min_N_per_m=1.25e8 * 0.75,
             contact_ratio=1.45, mesh_damping_ratio=0.1)


@pytest.mark.parametrize("fs", [2000.0, 5000.0, 12800.0, 20000.0])
@pytest.mark.parametrize("structure", [{}, _STIFF, _SOFT], ids=["paper", "stiff corner", "soft corner"])
@pytest.mark.parametrize("contact", [False, True], ids=["linear mesh", "contact law"])
def test_the_exact_grid_is_converged_for_any_sensor_rate_and_the_presets_corners(fs, structure, contact, monkeypatch):
    """The grid is EXACT_GRID_PER_MODE x max_mode_Hz (16 kHz) or 4 x the sensor rate: within 0.5 % RMS of the
    same solution on a 4 x finer grid (whose own error is about 16 x smaller), for sensor rates from 2 kHz and the
    realistic preset's stiffest and softest gear stages (its masses and stiffness ranges' ends). At a 2 kHz sensor
    the old fixed 4 x grid was 5.7 % off. The linear mesh under the sawtooth; the contact law (the default)
    under a constant 20 N m, the paper's stage with the preset's lowest mesh damping ratio, 0.02 (measured
    0.01-0.09 %). Undamped (the paper's own, which the preset never draws) its mesh parts 5-8 % of the time
    there and the parting gears rattle: 0.05-0.8 % off (see the next test)."""
    g = Gearbox(**(({"mesh_damping_ratio": 0.02} if contact else {}) | structure))
    s = Scenario(transmission=Transmission(gearbox=g), load=ConstantLoad(20.0) if contact else SawtoothLoad(),
                 fault=ToothCrack(severity=0.5), duration_s=0.1,
                 sensor=Sensor(sample_rate_Hz=fs, channels=("y1", "x2")),
                 solver=SolverSettings(method="exact", warmup_s=0.02, contact=contact))
    factor = s.steps_per_sample
    assert factor * fs >= 5 * 16000.0 and factor % 4 == 0
    ref = _exact_on_grid(s, 4 * factor, monkeypatch)
    err = np.linalg.norm(simulate(s).acceleration - ref, axis=1) / np.linalg.norm(ref, axis=1)
    assert np.all(err < 5e-3), err


@pytest.mark.parametrize("fs", [2000.0, 20000.0])
def test_rattling_gears_part_from_the_finer_grid_but_keep_its_statistics(fs, monkeypatch):
    """Under the sawtooth the paper's stage (mesh damping 0.05) parts 13 % of the time and strikes back. Over
    the first 20 ms the default grid is within 1.5 % RMS of a 4 x finer one (measured 0.44 % at 2 kHz,
    0.96 % at 20 kHz, falling at second order: the impacts' broadband content in the output's cell means)
    and the two RMS levels over 0.1 s agree within 0.2 % (measured 0.04-0.06 %); pointwise, the impacts
    amplify any difference (0.5-0.7 % over 0.1 s here; without mesh damping the trajectories part entirely,
    docs/contact.md)."""
    s = Scenario(transmission=Transmission(gearbox=Gearbox(mesh_damping_ratio=0.05)), load=SawtoothLoad(),
                 fault=ToothCrack(severity=0.5), duration_s=0.1, sensor=Sensor(sample_rate_Hz=fs, channels=("y1",)),
                 solver=SolverSettings(method="exact", warmup_s=0.02))
    run = simulate(s)
    ref = _exact_on_grid(s, 4 * s.steps_per_sample, monkeypatch)[0]
    a = run.acceleration[0]
    early = slice(0, int(0.02 * fs))
    assert np.linalg.norm(a[early] - ref[early]) / np.linalg.norm(ref[early]) < 1.5e-2
    assert abs(np.sqrt(np.mean(a**2) / np.mean(ref**2)) - 1.0) < 2e-3
    assert (run.mesh_force_N == 0.0).mean() > 0.05  # the gears do part


def test_a_gearbox_above_the_grids_mode_is_refused():
    stiff = Gearbox(mesh_stiffness_max_N_per_m=2.5e10, mesh_stiffness_min_N_per_m=1.25e10)
    with pytest.raises(ValueError, match=r"highest eigenfrequency at 56748 Hz \(Kg = Kgmax\), above "
                                         r"SolverSettings.max_mode_Hz = 16000 Hz"):
        Scenario(transmission=Transmission(gearbox=stiff), solver=SolverSettings(method="exact"))
    s = Scenario(transmission=Transmission(gearbox=stiff), solver=SolverSettings(method="exact", max_mode_Hz=6e4))
    assert s.steps_per_sample * s.sensor.sample_rate_Hz >= 3e5


def test_a_newmark_batch_must_share_its_step():
    a = Scenario(duration_s=0.01, solver=SolverSettings(method="newmark", warmup_s=0.005))
    stiffer = Gearbox(mesh_stiffness_max_N_per_m=5e8, mesh_stiffness_min_N_per_m=2.5e8)
    b = Scenario(**vars(a) | {"transmission": Transmission(gearbox=stiffer)})
    assert a.steps_per_sample != b.steps_per_sample
    with pytest.raises(ValueError, match=r"scenarios\[1\] needs \d+ internal steps per sample and scenarios\[0\] \d+"):
        simulate_batch([a, b])


@pytest.mark.parametrize("fault", [None, ToothCrack(severity=0.5)])
def test_the_steady_start_leaves_no_start_up_transient(fault):
    """Constant load, manufacturing errors (period lcm(Z1, Z2) = 40 mesh cycles) and a lightly damped gear stage
    (its slowest mode decays in 0.19 s), with the contact law (the default): started steady 0.01 s before
    t = 0, the output is within 1e-3 RMS of a static start 2 s before (whose transient has decayed to e^-10 by
    then; measured 3.0e-4-4.4e-4: the periodic state is found on the period's own nodes, whose grid differs
    from the run's). A static start 0.01 s before is 8-9 % off: the artefact the steady start removes. With
    the linear mesh the steady start is within 7e-5."""
    from gear_env.physics.errors import ManufacturingErrors

    rng = np.random.default_rng(0)
    errors = ManufacturingErrors(pinion_runout_m=5e-6, wheel_runout_m=8e-6, profile_errors_m=(1e-6,),
                                 profile_phases_rad=(0.3,), pinion_pitch_errors_m=tuple(rng.normal(0, 2e-6, 20)))
    base = dict(load=ConstantLoad(18.0), fault=fault, errors=errors, duration_s=0.1,
                sensor=Sensor(channels=("y1", "x2")))
    ref = simulate(Scenario(**base, solver=SolverSettings(method="exact", warmup_s=2.0, start="static"))).acceleration
    rms = np.sqrt(np.mean(ref**2, axis=1))

    def off(start: str) -> np.ndarray:
        run = simulate(Scenario(**base, solver=SolverSettings(method="exact", warmup_s=0.01, start=start)))
        return np.sqrt(np.mean((run.acceleration - ref) ** 2, axis=1)) / rms

    assert np.all(off("steady") < 1e-3)
    assert np.all(off("auto") == off("steady"))  # the exact solver's default
    assert np.all(off("static") > 1e-2)
    linear = SolverSettings(method="exact", warmup_s=2.0, start="static", contact=False)
    ref = simulate(Scenario(**base, solver=linear)).acceleration
    run = simulate(Scenario(**base, solver=replace(linear, warmup_s=0.01, start="steady"))).acceleration
    assert np.all(np.sqrt(np.mean((run - ref) ** 2, axis=1)) < 1e-4 * np.sqrt(np.mean(ref**2, axis=1)))


def test_the_contact_law_starts_steady_on_the_clean_task():
    """The paper's stage as the clean task has it (no errors, no mesh damping: Kg's period is one mesh cycle,
    over which I - Phi is nearly singular on the 537 Hz mode), 15 N m: started steady 0.01 s before t = 0
    the output is within 1e-3 RMS of a static start 2 s before (measured 7.6e-5; sought over one cycle the
    quasi-Newton step overshot and left 4 % of the mode ringing)."""
    base = dict(load=ConstantLoad(15.0), duration_s=0.1, sensor=Sensor(channels=("y1",)))
    ref = simulate(Scenario(**base, solver=SolverSettings(warmup_s=2.0, start="static"))).acceleration
    run = simulate(Scenario(**base, solver=SolverSettings(warmup_s=0.01))).acceleration
    assert np.sqrt(np.mean((run - ref) ** 2)) < 1e-3 * np.sqrt(np.mean(ref**2))


def test_newmark_starts_steady_from_the_exact_periodic_state():
    """Newmark started in the linear mesh's periodic state (the exact propagator's, converted to its modal
    coordinates) 0.01 s before t = 0 is within 1e-3 RMS of Newmark started static 2 s before (measured 1.2e-4:
    the difference between the exact and Newmark's periodic solutions, decaying); static 0.01 s before is 8 %
    off."""
    from gear_env.physics.errors import ManufacturingErrors

    rng = np.random.default_rng(0)
    errors = ManufacturingErrors(pinion_runout_m=5e-6, wheel_runout_m=8e-6, profile_errors_m=(1e-6,),
                                 profile_phases_rad=(0.3,), pinion_pitch_errors_m=tuple(rng.normal(0, 2e-6, 20)))
    base = dict(load=ConstantLoad(18.0), errors=errors, duration_s=0.1, sensor=Sensor(channels=("y1", "x2")))
    newmark = SolverSettings(method="newmark", contact=False)
    ref = simulate(Scenario(**base, solver=replace(newmark, warmup_s=2.0, start="static"))).acceleration
    rms = np.sqrt(np.mean(ref**2, axis=1))

    def off(start: str) -> np.ndarray:
        run = simulate(Scenario(**base, solver=replace(newmark, warmup_s=0.01, start=start)))
        return np.sqrt(np.mean((run.acceleration - ref) ** 2, axis=1)) / rms

    assert np.all(off("steady") < 1e-3)
    assert np.all(off("static") > 1e-2)

"""Manufacturing errors: the transmission error's forcing against analytic and independent routes."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gear_env import ConstantLoad, Gearbox, Motor, SawtoothLoad, Scenario, SolverSettings, Transmission, simulate
from gear_env.physics.dynamics import (
    ModalForm,
    damping_matrix,
    mass_matrix,
    mesh_vector,
    stiffness_matrix,
    torque_direction,
)
from gear_env.physics.errors import TABLE_POINTS, ManufacturingErrors
from gear_env.physics.exact import exact_velocities
from gear_env.physics.mesh import MeshStiffness
from gear_env.physics.motor import motor_torque

SOLVERS = [("quasi-static", "exact"), ("quasi-static", "newmark"), ("coupled", "newmark")]


def test_the_error_function_is_its_definition():
    g = Gearbox()
    pitch = tuple(1e-6 * np.sin(np.arange(20)))
    e = ManufacturingErrors(pinion_runout_m=4e-6, pinion_runout_phase_rad=0.3, wheel_runout_m=6e-6,
                            wheel_runout_phase_rad=-1.0, pinion_pitch_errors_m=pitch, profile_errors_m=(1e-6, 5e-7),
                            profile_phases_rad=(0.2, 1.1))
    phi = np.linspace(-3.0, 95.0, 20001)
    knots = np.arange(20) + 0.5 * g.contact_ratio
    expected = (4e-6 * np.sin(2 * np.pi * phi / 20 + 0.3) + 6e-6 * np.sin(2 * np.pi * phi / 40 - 1.0)
                + np.interp(phi, knots, pitch, period=20)
                + 1e-6 * np.sin(2 * np.pi * phi + 0.2) + 5e-7 * np.sin(4 * np.pi * phi + 1.1))
    # Linear between table points: the harmonics' curvature bounds the error by a (2 pi k / 256)^2 / 8 each,
    # and a pitch knot between two table points by its change of slope times 1/(4 x 256).
    h = 1.0 / TABLE_POINTS
    kinks = np.abs(np.diff(np.diff(pitch, prepend=pitch[-1]), append=pitch[0] - pitch[-1])).max()
    bound = sum(amp * (2 * np.pi * k * h) ** 2 / 8 for amp, k in ((1e-6, 1), (5e-7, 2))) + kinks * h / 4
    np.testing.assert_allclose(e(phi, g), expected, rtol=0, atol=bound)
    assert np.abs(e(phi, g) - expected).max() > 0.1 * bound  # the bound is not loose
    # At the table points the value is exact up to roundoff, and it repeats per revolution of each wheel.
    grid = np.arange(0, 40 * TABLE_POINTS) / TABLE_POINTS
    np.testing.assert_allclose(e(grid, g), e(grid + 40.0, g), atol=1e-18)


@pytest.mark.parametrize("torque", [0.0, 18.0])
def test_static_deflection_takes_up_a_constant_error(torque):
    """Constant e: the train turns so that the mesh deflection grows by e; the mesh force stays T_M / rb1."""
    g = Gearbox()
    mf = ModalForm.from_gearbox(g)
    v = mesh_vector(g)
    kg, err = 2e8, 3e-6
    q0 = mf.shapes @ mf.static_deflection(kg, torque)
    q1 = mf.shapes @ mf.static_deflection(kg, torque, err)
    assert v @ q1 - v @ q0 == pytest.approx(err, rel=1e-9)
    assert kg * (v @ q1 - err) == pytest.approx(torque / g.pinion_base_radius_m, rel=1e-9, abs=1e-6)
    np.testing.assert_allclose(q1[[0, 1, 4, 5]], q0[[0, 1, 4, 5]], rtol=1e-9, atol=1e-18)  # bearings unchanged


@pytest.mark.parametrize(("motor_model", "method"), SOLVERS[:2])
def test_a_constant_error_changes_no_acceleration(motor_model, method):
    """Equal pitch errors on every tooth are a constant e: a rigid turn of the pinion line, invisible to the
    bearings, in both solvers (while a varying e of the same size is not). Not in the coupled mode, whose mesh
    phase follows the pinion's rotation and so moves by Z1 e / (2 pi rb1) with it."""
    base = Scenario(load=SawtoothLoad(), duration_s=0.04, motor_model=motor_model,
                    solver=SolverSettings(method=method, warmup_s=0.01, contact=False))
    clean = simulate(base).acceleration
    shifted = simulate(Scenario(**vars(base) | {"errors": ManufacturingErrors(
        pinion_pitch_errors_m=(5e-6,) * 20)})).acceleration
    varying = simulate(Scenario(**vars(base) | {"errors": ManufacturingErrors(
        pinion_pitch_errors_m=(5e-6, -5e-6) * 10)})).acceleration
    scale = np.sqrt((clean**2).mean())
    assert np.abs(shifted - clean).max() < 1e-9 * scale
    assert np.sqrt(((varying - clean) ** 2).mean()) > 0.05 * scale


def _frequency_response(g: Gearbox, omega: float, motor_damping: float = 0.0) -> np.ndarray:
    """Bearing accelerations (x1, y1, x2, y2) per metre of e = exp(i omega t) at constant Kg = Kgmin, with
    ``motor_damping`` [N m s/rad] on the motor shaft."""
    kg = g.mesh_stiffness_min_N_per_m
    mf = ModalForm.from_gearbox(g)
    v = mesh_vector(g)
    c = damping_matrix(g)
    c[2, 2] += motor_damping
    dyn = -(omega**2) * mass_matrix(g) + 1j * omega * c + stiffness_matrix(g, kg)
    q = np.linalg.solve(dyn, (kg + 1j * omega * mf.mesh_damping) * v)
    return -(omega**2) * q[[0, 1, 4, 5]]


@pytest.mark.parametrize(("motor_model", "method"), SOLVERS)
def test_profile_error_response_is_the_frequency_response(motor_model, method):
    """Contact ratio 1 (constant Kg) and a constant load: the system is time-invariant, so a profile error
    a sin(2 pi phi) at the mesh frequency gives the accelerations a |H(w)| of the frequency response of
    M q'' + C q' + K q = (Kg e + c_m e') v, in amplitude and phase. Strong mass damping lets the start decay
    within the warm-up. Tolerance: the exact solver within 1e-3 (the output filter's passband), Newmark
    within 2e-3 (its frequency error at the default step). In the coupled mode the motor torque follows the
    motor shaft's speed, a damper -dT_M/dn on it (it shifts the response by 5 degrees here), and its
    Newmark step and explicit torque extrapolation leave it within 3e-3."""
    g = Gearbox(contact_ratio=1.0, mass_damping_per_s=200.0, mesh_damping_ratio=0.05)
    a = 1e-6
    base = Scenario(transmission=Transmission(gearbox=g), load=ConstantLoad(15.0), duration_s=0.05,
                    motor_model=motor_model, solver=SolverSettings(method=method, warmup_s=0.25, contact=False))
    clean = simulate(base)
    run = simulate(Scenario(**vars(base) | {"errors": ManufacturingErrors(profile_errors_m=(a,),
                                                                           profile_phases_rad=(0.4,))}))
    f_mesh = np.gradient(run.mesh_phase, run.time_s).mean()
    if motor_model == "quasi-static":
        assert np.ptp(np.gradient(run.mesh_phase, run.time_s)) < 1e-9 * f_mesh  # constant speed
    # Least-squares complex amplitude at the mesh frequency of the change the error made.
    basis = np.exp(2j * np.pi * run.mesh_phase)
    diff = run.acceleration - clean.acceleration
    measured = np.array([np.linalg.lstsq(np.stack([basis.real, basis.imag], 1), d, rcond=None)[0] for d in diff])
    measured = measured[:, 0] - 1j * measured[:, 1]  # d = Re(A basis) = A_r cos - A_i sin
    slope = 0.0
    if motor_model == "coupled":
        n = run.speed_rpm.mean()
        slope = -(motor_torque(Motor(), n + 0.01) - motor_torque(Motor(), n - 0.01)) / 0.02 * 60 / (2 * np.pi)
    # a sin(x + 0.4) = Re(a e^{i (0.4 - pi/2)} e^{ix})
    expected = _frequency_response(g, 2 * np.pi * f_mesh, slope) * a * np.exp(1j * (0.4 - np.pi / 2))
    tol = {"exact": 1e-3, "newmark": 2e-3}[method] if motor_model == "quasi-static" else 3e-3
    np.testing.assert_allclose(measured, expected, rtol=0, atol=tol * np.abs(expected).max())


def test_exact_propagation_with_an_error_equals_solve_ivp():
    """Physical coordinates, tight tolerances, restarted at every node and stiffness switch: e linear between
    nodes (its rate constant on each interval) with mesh damping, a torque ramp, about 5 switches in 6 ms."""
    g = Gearbox(mesh_damping_ratio=0.05)
    mf = ModalForm.from_gearbox(g)
    mesh = MeshStiffness.from_gearbox(g)
    m, c, e_t, v = mass_matrix(g), damping_matrix(g), torque_direction(g), mesh_vector(g)
    minv = np.linalg.inv(m)
    rate, phase0 = 435.0, 0.37
    torque = lambda t: 15.0 + 800.0 * t  # noqa: E731
    t_nodes = np.linspace(0.0, 0.006, 121)
    err_nodes = 3e-6 * np.sin(2 * np.pi * 900.0 * t_nodes) + 1e-6
    kg0 = mesh.sample(phase0)
    eta0 = mf.static_deflection(kg0, torque(0.0), err_nodes[0])
    # The exact solver starts from a static deflection under the mean Kg; give it the same start.
    v_exact = exact_velocities(g, mesh, t_nodes, phase0 + rate * t_nodes, torque(t_nodes), eta0, err_nodes)

    breaks = np.arange(0, 4)[:, None] + mesh.breaks[None, :-1]
    t_switch = (breaks.ravel() - phase0) / rate
    edges = np.unique(np.concatenate([t_nodes, t_switch[(t_switch > 0) & (t_switch < t_nodes[-1])]]))
    y = np.concatenate([mf.shapes @ eta0, np.zeros(8)])
    v_ref = {0.0: y[8:]}
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        kg = mesh.sample(phase0 + rate * 0.5 * (a + b))
        k = stiffness_matrix(g, kg)
        i = min(np.searchsorted(t_nodes, 0.5 * (a + b)) - 1, t_nodes.size - 2)
        slope = (err_nodes[i + 1] - err_nodes[i]) / (t_nodes[i + 1] - t_nodes[i])

        def rhs(t, y, k=k, kg=kg, i=i, slope=slope):
            err = err_nodes[i] + slope * (t - t_nodes[i])
            force = e_t * torque(t) + (kg * err + mf.mesh_damping * slope) * v
            return np.concatenate([y[8:], minv @ (force - c @ y[8:] - k @ y[:8])])

        y = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-16).y[:, -1]
        v_ref[b] = y[8:]
    ref = np.array([v_ref[t][[0, 1, 4, 5]] for t in t_nodes])
    err = np.abs(v_exact - ref).max(axis=0) / np.abs(ref).max(axis=0)
    assert err.max() < 1e-6, err


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pinion_runout_m": 2e-4}, r"pinion_runout_m = 0.0002 is outside the allowed range \[0, 0.0001\]"),
        ({"wheel_runout_m": -1e-6}, r"wheel_runout_m = -1e-06 is outside"),
        ({"profile_errors_m": (1e-6,)}, r"profile_phases_rad has 0 entries for 1 profile_errors_m"),
        ({"pinion_pitch_errors_m": [1e-6]}, r"pinion_pitch_errors_m = \[1e-06\] must be a tuple"),
        ({"wheel_pitch_errors_m": (1e-6, float("nan"))}, r"wheel_pitch_errors_m\[1\] = nan must be finite"),
        ({"profile_errors_m": (1e-6,) * 9, "profile_phases_rad": (0.0,) * 9}, r"at most 8"),
    ],
)
def test_invalid_errors_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ManufacturingErrors(**kwargs)


def test_pitch_errors_need_one_per_tooth():
    with pytest.raises(ValueError, match=r"pinion_pitch_errors_m has 3 entries; the pinion has 20 teeth"):
        Scenario(errors=ManufacturingErrors(pinion_pitch_errors_m=(0.0, 1e-6, 0.0)))


def test_errors_round_trip_through_json():
    s = Scenario(errors=ManufacturingErrors(pinion_runout_m=3e-6, wheel_pitch_errors_m=tuple(np.linspace(0, 1e-6, 40)),
                                            profile_errors_m=(1e-6,), profile_phases_rad=(0.5,)))
    assert Scenario.from_json(s.to_json()) == s

"""The coupled motor mode against independent routes."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gear_env import ConstantLoad, Gearbox, Scenario, SineLoad, SolverSettings, Transmission, simulate
from gear_env.physics.coupled import CoupledForm, coupled_batch, motor_array
from gear_env.physics.dynamics import damping_matrix, mass_matrix, rigid_body_mode, stiffness_matrix
from gear_env.physics.errors import error_tables
from gear_env.physics.mesh import MeshStiffness, mesh_arrays
from gear_env.physics.motor import motor_torque, running_speed
from gear_env.simulation import _Timeline


def test_rigid_body_rotation_follows_the_torque_balance():
    """I_eq w' = T_M - T_L exactly: Newmark's trapezoid of the torques, to roundoff, whatever the mesh does."""
    g = Gearbox()
    f = CoupledForm.from_gearbox(g)
    mesh = MeshStiffness.from_gearbox(g)
    n, dt = 20000, 1 / 1.6e6
    load = (15.0 + 10.0 * np.sin(np.arange(1, n + 1) * dt * 2 * np.pi * 50))[None]
    state = np.zeros((1, 3, 8))
    state[0, 0] = f.static_deflection(mesh.mean, 15.0)
    state[0, 1, f.rigid] = 1400 * 2 * np.pi / 60 / f.speed_row[f.rigid]
    v0, a0 = state[0, 1, f.rigid], state[0, 2, f.rigid]
    out, aux = np.empty((1, n, 4)), np.empty((1, n, 4))
    coupled_batch(*(x[None] for x in (f.lam, f.c, f.u, f.g_motor, f.g_load, f.bearing_rows, f.speed_row,
                                      f.angle_row)), np.array([f.mesh_damping]), 0.25, 0.5, dt,
                  motor_array(Transmission().motor)[None], np.array([20.0]), np.array([0.0]),
                  *mesh_arrays([mesh]), *error_tables([g], [None]), load, state, out, aux)
    # Rigid coordinate: eta_r'' = (T_M - T_L) / sqrt(I_eq); trapezoid (gamma = 1/2) of it.
    acc = (aux[0, :, 3] - load[0]) / np.sqrt(f.inertia_kg_m2)
    np.testing.assert_allclose(state[0, 2, f.rigid], acc[-1], rtol=1e-12)
    expected = v0 + dt * (0.5 * a0 + acc[:-1].sum() + 0.5 * acc[-1])
    assert state[0, 1, f.rigid] == pytest.approx(expected, rel=1e-12)
    assert abs(expected - v0) * f.speed_row[f.rigid] > 2.0  # rad/s: the speed did change, the check is not vacuous


def test_coupled_mode_equals_solve_ivp_on_a_constant_mesh():
    """Kgmax = Kgmin makes Kg constant, so the coupled ODE is smooth and solve_ivp (DOP853, rtol 1e-10)
    is an independent reference for the motor feedback and the rigid rotation."""
    g = Gearbox(mesh_stiffness_max_N_per_m=2e8, mesh_stiffness_min_N_per_m=2e8)
    tr = Transmission(gearbox=g)
    load = SineLoad(mean_Nm=18.0, amplitude_Nm=8.0, frequency_Hz=40.0)
    s = Scenario(transmission=tr, load=load, duration_s=0.03, motor_model="coupled",
                 solver=SolverSettings(method="newmark", warmup_s=0.0, contact=False))
    r = simulate(s)
    f = CoupledForm.from_gearbox(g)
    m, k = mass_matrix(g), stiffness_matrix(g, 2e8)
    phi0 = rigid_body_mode(g)
    # Rayleigh damping acts on vibration only: take alpha M off the rigid rotation.
    c = damping_matrix(g) - g.mass_damping_per_s * np.outer(m @ phi0, m @ phi0) / (phi0 @ m @ phi0)
    minv = np.linalg.inv(m)
    ratio = g.wheel_teeth / g.pinion_teeth

    def rhs(t, y):
        q, v = y[:8], y[8:]
        force = np.zeros(8)
        force[2] = motor_torque(tr.motor, v[2] * 60 / (2 * np.pi))
        force[7] = ratio * np.interp(t, t_nodes, load(t_nodes))  # the simulator's drive: linear between nodes
        return np.concatenate([v, minv @ (force - c @ v - k @ q)])

    # The run starts at the first internal index, before t = 0, in the quasi-static state.
    tl = _Timeline([s])
    t0 = -tl.first_output * tl.dt
    t_nodes = t0 + np.arange(tl.size // tl.factor + 2) * tl.factor * tl.dt  # one drive node per output sample
    torque0 = float(load(np.array(t0)))
    w0 = float(running_speed(tr.motor, torque0)) * 2 * np.pi / 60
    y0 = np.concatenate([f.shapes @ f.static_deflection(2e8, torque0), phi0 * w0])
    # max_step: the load has a kink at every node, which the error control alone can step over.
    ref = solve_ivp(rhs, (t0, r.time_s[-1]), y0, method="DOP853", rtol=1e-10, atol=1e-14, t_eval=r.time_s,
                    max_step=tl.factor * tl.dt / 4)
    speed_ref = ref.y[8 + 2] * 60 / (2 * np.pi)
    assert np.ptp(speed_ref) > 20.0  # the load swings the speed: a real test of the feedback
    # Measured 5e-6 rpm (second order in the step: 1.1e-6 at max_frequency_error 1e-5); 10x margin.
    np.testing.assert_allclose(r.speed_rpm, speed_ref, rtol=0, atol=5e-5)
    phase_ref = g.pinion_teeth * ref.y[3] / (2 * np.pi)
    np.testing.assert_allclose(r.mesh_phase - r.mesh_phase[0], phase_ref - phase_ref[0], rtol=0, atol=1e-8)


def test_coupled_agrees_with_quasi_static_under_constant_load():
    base = dict(load=ConstantLoad(20.5), duration_s=0.1,
                solver=SolverSettings(method="newmark", warmup_s=0.05, contact=False))
    q = simulate(Scenario(**base))
    c = simulate(Scenario(**base, motor_model="coupled"))
    assert c.speed_rpm.mean() == pytest.approx(q.speed_rpm.mean(), abs=0.02)
    assert c.motor_torque_Nm.mean() == pytest.approx(20.5, abs=0.01)
    assert np.abs(c.mesh_phase - q.mesh_phase).max() < 2e-3  # mesh cycles
    diff = np.sqrt(((c.acceleration - q.acceleration) ** 2).mean() / (q.acceleration**2).mean())
    assert diff < 0.05  # the vibration feedback on speed and phase changes the signal by a few %

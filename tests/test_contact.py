"""The contact law: gaps from the involute geometry, the implicit force, and Newmark against solve_ivp."""

import math
from dataclasses import replace

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gear_env import ConstantLoad, Gearbox, GearDesign, Scenario, Sensor, SolverSettings, ToothBreakage, simulate
from gear_env.physics.contact import (
    GAP_POINTS,
    SLOTS,
    ContactTables,
    contact_force,
    gap_table,
    pair_inputs,
    tip_radii,
)
from gear_env.physics.dynamics import (
    ModalForm,
    damping_matrix,
    mass_matrix,
    mean_stiffness_matrix,
    mesh_damping_N_s_per_m,
    mesh_vector,
    torque_direction,
)
from gear_env.physics.newmark import newmark_batch

PAPER = Gearbox()
EQUAL = Gearbox(pinion_teeth=30, wheel_teeth=30, pinion_base_radius_m=0.0423, wheel_base_radius_m=0.0423)


def _involute(r: float, rb: float) -> float:
    alpha = math.acos(rb / r)
    return math.tan(alpha) - alpha


def kinematic_gaps(gb: Gearbox, sigma: np.ndarray) -> np.ndarray:
    """Second route to the gaps: turn the corner and the flank rigidly from where they meet on the line of
    action (A at engagement, B at disengagement) by sigma mesh cycles (2 pi / Z per cycle), the flank's
    polar angle from the involute function inv(alpha_r) = tan(alpha_r) - alpha_r."""
    rb1, rb2 = gb.pinion_base_radius_m, gb.wheel_base_radius_m
    alpha = math.radians(gb.pressure_angle_deg)
    r1, r2 = rb1 / math.cos(alpha), rb2 / math.cos(alpha)
    ra1, ra2 = tip_radii(gb)
    o2, t, pitch = np.array([r1 + r2, 0.0]), np.array([math.sin(alpha), math.cos(alpha)]), np.array([r1, 0.0])

    def crossing(centre, ra, sign):  # the line of action through the pitch point meets the tip circle
        d = pitch - centre
        b, c = d @ t, d @ d - ra * ra
        return pitch + (-b + sign * math.sqrt(b * b - c)) * t

    def turn(p, a):
        return np.array([math.cos(a) * p[0] - math.sin(a) * p[1], math.sin(a) * p[0] + math.cos(a) * p[1]])

    def angle(p):
        return math.atan2(p[1], p[0])

    a_point, b_point = crossing(o2, ra2, -1.0), crossing(np.zeros(2), ra1, 1.0)
    out = []
    for s in sigma:
        w1, w2 = s * 2 * math.pi / gb.pinion_teeth, s * 2 * math.pi / gb.wheel_teeth
        corner = o2 + turn(a_point - o2, w2)  # the wheel's tip, s cycles before A (the wheel turns clockwise)
        r = np.linalg.norm(corner)
        flank = angle(a_point) - (_involute(r, rb1) - _involute(np.linalg.norm(a_point), rb1)) - w1
        approach = rb1 * (angle(corner) - flank)
        corner = turn(b_point, w1)  # the pinion's tip, s cycles after B
        r = np.linalg.norm(corner - o2)
        flank = angle(b_point - o2) - (_involute(r, rb2) - _involute(np.linalg.norm(b_point - o2), rb2)) - w2
        out.append((approach, rb2 * (angle(corner - o2) - flank)))
    return np.array(out).T


@pytest.mark.parametrize("gb", [PAPER, EQUAL, GearDesign(module_m=0.0025, pinion_teeth=32, wheel_teeth=80,
                                                         face_width_m=0.02).gearbox()])
def test_gaps_match_the_rigid_rotation_of_the_involutes(gb):
    """Two routes (roll lengths along the line of action; rigid rotation and the involute function) agree to
    1e-12 of the largest gap; the gaps start at 0 and grow quadratically (the corner leaves the flank
    tangentially), about 0.3 um at 1 % of a cycle for the paper's stage."""
    sigma = np.linspace(0.0, 1.0, GAP_POINTS)
    approach, recess = gap_table(gb)
    ref = kinematic_gaps(gb, sigma)
    np.testing.assert_allclose(approach, ref[0], rtol=0, atol=1e-12 * approach.max())
    np.testing.assert_allclose(recess, ref[1], rtol=0, atol=1e-12 * recess.max())
    for g in (approach, recess):
        assert g[0] == 0.0 and np.all(np.diff(g) > 0)
        assert 3.5 < g[2] / g[1] < 4.5  # quadratic near the path's end


def test_equal_gears_have_equal_approach_and_recess_gaps():
    approach, recess = gap_table(EQUAL)
    np.testing.assert_allclose(approach, recess, rtol=0, atol=1e-12 * approach.max())


def test_tip_radii_are_the_design_s_for_equal_addenda():
    design = GearDesign(module_m=0.003, pinion_teeth=20, wheel_teeth=40, face_width_m=0.02)
    np.testing.assert_allclose(tip_radii(design.gearbox()), design.tip_radii_m, rtol=1e-12)


def test_contact_force_solves_the_implicit_law():
    """Against bisection on t - F(x0 - bx t, v0 - bv t) with F = max(0, sum k (x - g)^+ + cm v) while a spring
    touches, else 0; random springs, gaps, deflections and rates, parting and closing."""
    rng = np.random.default_rng(0)
    for _ in range(2000):
        k = rng.choice([0.0, 1.25e8, 1.5e8], SLOTS)
        g = np.where(rng.random(SLOTS) < 0.5, 0.0, rng.uniform(0, 4e-6, SLOTS))
        x0, v0 = rng.uniform(-2e-6, 6e-6), rng.uniform(-0.05, 0.05)
        bx, bv, cm = 10 ** rng.uniform(-16, -14), 10 ** rng.uniform(-10, -9), rng.choice([0.0, 2e3])

        def law(t, x0=x0, v0=v0, bx=bx, bv=bv, cm=cm, k=k, g=g):
            x, v = x0 - bx * t, v0 - bv * t
            touching = (k > 0) & (x > g)
            return max(0.0, (k * (x - g))[touching].sum() + cm * v) if touching.any() else 0.0

        t = contact_force(x0, v0, bx, bv, cm, k, g)
        assert t >= 0.0
        if law(0.0) == 0.0:
            assert t == 0.0
            continue
        lo, hi = 0.0, law(0.0) + 1.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if law(mid) > mid else (lo, mid)
        # The law may jump down where the last spring opens (its damping part): the root is then that jump.
        assert abs(t - lo) <= 1e-9 * max(lo, 1.0)


def _breakage_run(dt: float, steps: int):
    """A broken pinion tooth (severity 1) at a constant mesh rate under 20 N m, from the static deflection
    half a cycle before tooth 0 engages: Newmark with the contact law, and the inputs for the ODE."""
    gb = Gearbox(mesh_damping_ratio=0.05)
    mf = ModalForm.from_gearbox(gb)
    rate, torque = 470.0, 20.0  # mesh cycles per second, N m
    tables = ContactTables([gb], [[ToothBreakage(severity=1.0)]])
    phase0 = -0.5
    nodes = phase0 + rate * dt * np.arange(1, steps + 1)
    kp, gp = tables.inputs(np.append(nodes - 0.5 * rate * dt, nodes[-1] + 0.5 * rate * dt)[None], nodes[None])
    eta0 = mf.static_deflection(gb.mean_mesh_stiffness_N_per_m, torque)
    state = np.zeros((1, 3, 8))
    state[0, 0] = eta0
    state[0, 2] = mf.g * torque - mf.lam * eta0 - gb.mean_mesh_stiffness_N_per_m * mf.u * (mf.u @ eta0)
    out = np.empty((1, steps, 5))
    newmark_batch(mf.lam[None], mf.c[None], mf.u[None], mf.g[None], np.array([mf.mesh_damping]),
                  mf.bearing_rows[None], 0.25, 0.5, dt, np.zeros((1, steps)), np.full((1, steps), torque),
                  np.zeros((1, steps)), True, kp, gp, np.zeros((1, steps, 2)), state, out)
    return gb, mf, rate, torque, tables, phase0, eta0, out[0]


@numba.njit
def _ode(t, y, minv, e, torque, c0, kbar, v, cm, rate, phase0, breaks, cum, values, counts, kinds, period, gaps):
    """(q', q'', F): the ODE's right side in physical coordinates and the contact law's force (compiled)."""
    q, qd = np.ascontiguousarray(y[:8]), np.ascontiguousarray(y[8:])
    k, g = np.empty(SLOTS), np.empty(SLOTS)
    p = phase0 + rate * t
    pair_inputs(p - 1e-9, p + 1e-9, p, breaks, cum, values, counts, kinds, period, gaps, k, g)  # k at p
    x, xd = v @ q, v @ qd
    total, touching = cm * xd, False
    for j in range(SLOTS):
        if k[j] > 0.0 and x > g[j]:
            total += k[j] * (x - g[j])
            touching = True
    f = max(0.0, total) if touching else 0.0
    return np.concatenate((qd, minv @ (e * torque - c0 @ qd - kbar @ q - v * f))), f


def test_newmark_with_contact_matches_solve_ivp_across_a_broken_tooth():
    """Second route: M q'' + (alpha M + beta Kbar) q' + Kbar q + v F = e T in physical coordinates with
    solve_ivp (DOP853, rtol 1e-8, steps of at most 0.5 us), F the contact law with each pair's stiffness and
    gap at the running phase. Over the broken tooth's passage (3 mesh cycles) the bearing accelerations agree
    to 2e-3 RMS (measured 6.3e-4: Newmark at 0.25 us, its switches placed within a step), the mesh force
    never pulls, and the gears part and strike the next pair, which takes the load early."""
    dt, steps = 2.5e-7, 25_600  # 6.4 ms: 3 mesh cycles, phase -0.5 to 2.5
    gb, mf, rate, torque, tables, phase0, eta0, out = _breakage_run(dt, steps)
    m, v = mass_matrix(gb), mesh_vector(gb)
    cm = mesh_damping_N_s_per_m(gb)
    c0 = damping_matrix(gb) - cm * np.outer(v, v)
    arrays = tuple(getattr(tables, name)[0] for name in ("breaks", "cum", "values", "counts", "kinds", "period",
                                                          "gaps"))
    args = (np.linalg.inv(m), torque_direction(gb), torque, c0, mean_stiffness_matrix(gb), v, cm, rate, phase0,
            *arrays)
    times = dt * np.arange(1, steps + 1)
    pick = slice(399, None, 400)  # every 0.1 ms
    y0 = np.concatenate([mf.shapes @ eta0, np.zeros(8)])
    sol = solve_ivp(lambda t, y, *a: _ode(t, y, *a)[0], (0.0, times[-1]), y0, method="DOP853", t_eval=times[pick],
                    rtol=1e-8, atol=1e-16, max_step=5e-7, args=args)
    ode = [_ode(t, y, *args) for t, y in zip(sol.t, sol.y.T, strict=True)]
    acc = np.array([d[8:][[0, 1, 4, 5]] for d, _ in ode])
    ref_force = np.array([f for _, f in ode])
    rms = np.sqrt(np.mean((out[pick, :4] - acc) ** 2) / np.mean(acc**2))
    assert rms < 2e-3, rms
    assert out[:, 4].min() >= 0.0 and ref_force.min() >= 0.0
    assert (out[:, 4] == 0.0).any() and (ref_force == 0.0).any()  # the gears part over the broken tooth


def test_contact_keeps_a_broken_tooth_physical():
    """The paper's stage under its sawtooth load, pinion tooth 0 broken off: with the linear mesh the gears
    turn through each other and strike back, 37 x the healthy peak acceleration (a mesh force of -9e4 N);
    with the contact law the force never pulls and the peak is 2.4 x the healthy one (docs/contact.md)."""
    base = Scenario(duration_s=0.2, sensor=Sensor(snr_dB=None), solver=SolverSettings(method="newmark", start="steady"))
    peaks, forces = {}, {}
    for contact in (False, True):
        for fault in (None, ToothBreakage(severity=1.0)):
            s = replace(base, fault=fault, solver=replace(base.solver, contact=contact))
            r = simulate(s)
            peaks[contact, fault is None] = np.abs(r.acceleration).max()
            forces[contact, fault is None] = r.mesh_force_N
    assert forces[True, True].min() >= 0.0 and forces[True, False].min() >= 0.0
    assert forces[False, False].min() < -1e4
    assert peaks[False, False] / peaks[False, True] > 20
    assert 1.5 < peaks[True, False] / peaks[True, True] < 4


def test_contact_needs_newmark_and_the_quasi_static_motor():
    with pytest.raises(ValueError, match=r"SolverSettings.contact = True needs method = 'newmark', not 'exact'"):
        SolverSettings(method="exact", contact=True)
    with pytest.raises(ValueError, match=r"SolverSettings.contact = 'yes' must be True or False"):
        SolverSettings(contact="yes")
    with pytest.raises(ValueError, match=r"motor_model = 'coupled' integrates the linear mesh"):
        Scenario(motor_model="coupled", solver=SolverSettings(method="newmark", contact=True))
    with pytest.raises(ValueError, match=r"motor_model = 'coupled' integrates the linear mesh"):
        Scenario(motor_model="coupled", solver=SolverSettings(method="newmark", start="steady"),
                 load=ConstantLoad(10.0))
    with pytest.raises(ValueError, match=r"motor_model = 'coupled' needs solver = SolverSettings\(method='newmark'\)"):
        Scenario(motor_model="coupled")

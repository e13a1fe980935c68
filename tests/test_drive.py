"""The compiled drive: interpolated speed and torque, mesh phase and cell-averaged Kg."""

import numpy as np

from gear_env import Gearbox, ToothSpall
from gear_env.physics.drive import drive_block, drive_phases, start_state
from gear_env.physics.mesh import MeshStiffness, mesh_arrays

FACTOR, DT = 80, 1 / 1.6e6
HALF_DT_RATE = 0.5 * DT * 20 / 60


def nodes(n_nodes):
    t = np.arange(n_nodes) * FACTOR * DT
    return t, 1300 + 100 * np.sin(2 * np.pi * 15 * t), 15 + 5 * np.cos(2 * np.pi * 15 * t)


def test_phase_integrates_the_interpolated_speed():
    t, speed, _ = nodes(1001)
    n = 1000 * FACTOR
    phase = np.empty(n)
    drive_phases(speed, FACTOR, HALF_DT_RATE, 0, n, 0.0, phase)
    tf = np.arange(n) * DT
    exact = 20 / 60 * (1300 * tf + 100 * (1 - np.cos(2 * np.pi * 15 * tf)) / (2 * np.pi * 15))
    # The speed is linear between nodes 50 us apart: the phase error is O(h^2) of the speed's curvature.
    np.testing.assert_allclose(phase, exact, atol=1e-6)
    fine_speed = np.interp(tf, t, speed)
    trapezoid = np.concatenate([[0.0], np.cumsum(HALF_DT_RATE * (fine_speed[1:] + fine_speed[:-1]))])
    np.testing.assert_allclose(phase, trapezoid, rtol=1e-12, atol=1e-9)  # exactly the trapezoid of the line


def run_blocks(mesh, speed, torque, phase0, total, block):
    arrays = [a[0] for a in mesh_arrays([mesh])]
    state = start_state(speed, FACTOR, HALF_DT_RATE, phase0, *arrays)
    kg, tm, out_phase = np.empty(total), np.empty(total), np.full(total // FACTOR + 1, np.nan)
    node_phase = np.empty(total)
    for s in range(1, total + 1, block):
        e = min(s + block, total + 1)
        drive_block(speed, torque, FACTOR, HALF_DT_RATE, phase0, s, e - s, *arrays, 0, state,
                    kg[s - 1:e - 1], tm[s - 1:e - 1], node_phase[s - 1:e - 1], out_phase)
    # The phase at every node, of which the output samples are every FACTOR-th.
    np.testing.assert_array_equal(node_phase[FACTOR - 1::FACTOR], out_phase[1:node_phase[FACTOR - 1::FACTOR].size + 1])
    return kg, tm, out_phase


def test_block_kg_is_the_cell_average_and_blocks_do_not_matter():
    mesh = MeshStiffness.from_gearbox(Gearbox(), [ToothSpall("pinion", 3, 0.7, position=0.4, width=0.1)])
    t, speed, torque = nodes(301)
    total = 300 * FACTOR - 1
    kg, tm, out_phase = run_blocks(mesh, speed, torque, 0.37, total, 10**9)
    phase = np.empty(total + 2)
    drive_phases(speed, FACTOR, HALF_DT_RATE, 0, total + 2, 0.0, phase)
    half = 0.5 * (phase[1:] + phase[:-1]) + 0.37
    np.testing.assert_allclose(kg, mesh.average(half[:-1], half[1:]), rtol=1e-7)
    np.testing.assert_allclose(tm, np.interp(np.arange(1, total + 1) * DT, t, torque), rtol=1e-12)
    np.testing.assert_array_equal(out_phase[1:], phase[FACTOR: total + 1: FACTOR] + 0.37)
    for block in (1, 777, 4096):
        again = run_blocks(mesh, speed, torque, 0.37, total, block)
        for a, b in zip(again, (kg, tm, out_phase), strict=True):
            np.testing.assert_array_equal(a, b)

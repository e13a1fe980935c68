import numpy as np
import pytest

from gear_env import Gearbox
from gear_env.physics.faults import ToothCrack
from gear_env.physics.mesh import MeshStiffness


def test_healthy_mesh_is_the_rectangular_wave():
    g = Gearbox()
    mesh = MeshStiffness.from_gearbox(g)
    assert mesh.period == 1
    np.testing.assert_allclose(mesh.breaks, [0.0, 0.6, 1.0])
    np.testing.assert_allclose(mesh.values, [2.5e8, 1.25e8])
    assert mesh.mean == pytest.approx(2e8)
    u = np.random.default_rng(0).uniform(0, 50, 1000)
    expected = np.where(np.mod(u, 1.0) < 0.6, 2.5e8, 1.25e8)
    np.testing.assert_array_equal(mesh.sample(u), expected)


def test_average_is_the_exact_integral():
    mesh = MeshStiffness.from_gearbox(Gearbox(contact_ratio=1.35))
    a = np.array([0.1, 0.55, 3.2, 7.0])
    b = a + np.array([0.2, 0.5, 2.75, 1e-4])
    midpoints = [np.linspace(x, y, 400001)[:-1] + 0.5 * (y - x) / 400000 for x, y in zip(a, b, strict=True)]
    fine = [mesh.sample(m).mean() for m in midpoints]
    np.testing.assert_allclose(mesh.average(a, b), fine, rtol=1e-5)


def test_tooth_modifiers_plug_in_per_tooth():
    g = Gearbox()
    half = 2.0 / 3.0  # a tooth losing 2/3 of its stiffness leaves its pair half (teeth in series)
    mesh = MeshStiffness.from_gearbox(g, [ToothCrack("pinion", 3, half)])
    assert mesh.period == 20
    cycle = np.arange(20) + 0.8  # single-pair zone of each cycle: only pair k
    kg = mesh.sample(cycle)
    assert kg[3] == pytest.approx(0.625e8) and np.all(np.delete(kg, 3) == 1.25e8)
    # Double-pair zones with tooth 3 in them: cycle 3 (entering) and 4 (leaving).
    kg2 = mesh.sample(np.arange(20) + 0.3)
    np.testing.assert_allclose(kg2[[3, 4]], 1.875e8)
    assert np.all(np.delete(kg2, [3, 4]) == 2.5e8)
    both = MeshStiffness.from_gearbox(Gearbox(pinion_teeth=3, wheel_teeth=4, wheel_base_radius_m=0.02819 * 4 / 3),
                                      [ToothCrack("pinion", 0, half), ToothCrack("wheel", 1, half)])
    assert both.period == 12
    with pytest.raises(ValueError, match=r"ToothCrack.tooth = 20 is outside \[0, 19\]: the pinion has 20 teeth"):
        MeshStiffness.from_gearbox(g, [ToothCrack("pinion", 20, 0.5)])

import math

import pytest

from gear_env import Gearbox, Motor, Transmission


def test_defaults_are_the_papers():
    g = Gearbox()
    assert (g.block1_mass_kg, g.block2_mass_kg) == (1.8, 2.5)
    assert (g.motor_inertia_kg_m2, g.pinion_inertia_kg_m2) == (0.0043, 2.7e-4)
    assert (g.wheel_inertia_kg_m2, g.machine_inertia_kg_m2) == (0.0027, 0.0045)
    assert (g.pinion_teeth, g.wheel_teeth, g.contact_ratio) == (20, 40, 1.6)
    assert math.isclose(g.mean_mesh_stiffness_N_per_m, 2e8, rel_tol=1e-12)
    assert Motor().breakdown_torque_Nm == pytest.approx(32.0)


@pytest.mark.parametrize(
    ("cls", "field", "value", "match"),
    [
        (Gearbox, "block1_mass_kg", -1.0, r"Gearbox.block1_mass_kg = -1.0 is outside the allowed range \(0"),
        (Gearbox, "contact_ratio", 2.0, r"contact_ratio = 2.0 is outside the allowed range \[1, 2\)"),
        (Gearbox, "contact_ratio", 0.9, r"contact_ratio = 0.9"),
        (Gearbox, "pinion_teeth", 0, r"pinion_teeth = 0 must be an integer >= 1"),
        (Gearbox, "wheel_teeth", 2.5, r"wheel_teeth = 2.5 must be an integer"),
        (Gearbox, "bearing_stiffness_x1_N_per_m", math.nan, r"bearing_stiffness_x1_N_per_m = nan must be finite"),
        (Gearbox, "mesh_stiffness_max_N_per_m", 1e8, r"mesh_stiffness_max_N_per_m = 100000000.0 is outside"),
        (Gearbox, "mesh_damping_ratio", -0.1, r"mesh_damping_ratio = -0.1"),
        (Motor, "breakdown_slip", 1.0, r"Motor.breakdown_slip = 1.0 is outside the allowed range \(0, 1\)"),
        (Motor, "synchronous_speed_rpm", math.inf, r"synchronous_speed_rpm = inf must be finite"),
        (Motor, "a", "x", r"Motor.a = 'x' must be a real number"),
    ],
)
def test_invalid_values_name_field_value_and_range(cls, field, value, match):
    with pytest.raises(ValueError, match=match):
        cls(**{field: value})


def test_motor_characteristic_must_be_monotonic():
    with pytest.raises(ValueError, match=r"Motor.a = 0.01 must exceed b \* breakdown_slip\*\*3"):
        Motor(a=0.01, b=10.0)


def test_transmission_checks_types():
    with pytest.raises(ValueError, match="Transmission.motor"):
        Transmission(motor=Gearbox())

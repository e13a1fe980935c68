import numpy as np
import pytest

from gear_env import Gearbox, Motor
from gear_env.physics.motor import (
    MotorStallError,
    motor_torque,
    motor_torque_from_load,
    running_speed,
    starting_torque,
)


def test_table_2_numbers():
    m = Motor()
    assert motor_torque(m, 1420.0) == pytest.approx(10.01, abs=0.005)  # full load
    assert starting_torque(m) == pytest.approx(27.0, abs=0.01)  # 2.7 x 10
    speeds = np.linspace(0, 1500, 150001)
    torque = motor_torque(m, speeds)
    assert torque.max() == pytest.approx(32.0, rel=1e-6)  # 3.2 x 10
    assert speeds[torque.argmax()] == pytest.approx(1500 * (1 - 0.315), abs=0.02)


def test_sawtooth_running_speed_matches_notes():
    # docs/paper.md, section 3: 10 -> 31.5 N m read at the motor shaft.
    load = np.linspace(10.0, 31.5, 200001)
    n = running_speed(Motor(), load)
    assert n.mean() == pytest.approx(1306, abs=5)
    assert 20 * n.mean() / 60 == pytest.approx(435.4, abs=1.5)
    assert n.min() == pytest.approx(1103, abs=2) and n.max() == pytest.approx(1420, abs=1)
    assert running_speed(Motor(), 20.5) == pytest.approx(1323, abs=1)


def test_referring_the_load_through_the_ratio_is_an_option():
    torque = motor_torque_from_load(np.linspace(10.0, 31.5, 20001), Gearbox(), "machine")
    assert running_speed(Motor(), torque).mean() == pytest.approx(1416, abs=3)
    with pytest.raises(ValueError, match="load_side = 'wheel' must be one of"):
        motor_torque_from_load(np.ones(3), Gearbox(), "wheel")


def test_running_speed_inverts_the_characteristic_on_the_stable_branch():
    m = Motor()
    torque = np.random.default_rng(1).uniform(0.0, 32.0, (7, 300))
    n = running_speed(m, torque)
    assert n.shape == torque.shape
    assert np.all(n >= 1500 * (1 - 0.315) - 1e-9) and np.all(n <= 1500)
    np.testing.assert_allclose(motor_torque(m, n), torque, rtol=1e-10, atol=1e-12)


def test_stall_and_bad_torques_are_clear_errors():
    with pytest.raises(MotorStallError, match=r"must deliver 32.5 N m, more than its breakdown torque 32 N m"):
        running_speed(Motor(), np.array([10.0, 32.5]))
    with pytest.raises(ValueError, match="negative"):
        running_speed(Motor(), -1.0)
    with pytest.raises(ValueError, match="NaN"):
        running_speed(Motor(), np.nan)
    with pytest.raises(ValueError, match=r"speed_rpm = 1600.0 is outside the motor's range \[0, 1500\]"):
        motor_torque(Motor(), 1600.0)


def test_rows_of_a_2d_torque_are_solved_as_if_alone():
    """Rows run in parallel, each warm-started from its own start: the same bits as one row at a time."""
    m = Motor()
    torque = 15.0 + 8.0 * np.sin(np.linspace(0.0, 40.0, 3000))[None] * np.array([[1.0], [0.5], [-0.7]])
    both = running_speed(m, torque)
    for row, expected in zip(torque, both, strict=True):
        np.testing.assert_array_equal(running_speed(m, row), expected)
    np.testing.assert_allclose(motor_torque(m, both), torque, rtol=1e-10)
    assert running_speed(m, np.empty((2, 0))).shape == (2, 0)

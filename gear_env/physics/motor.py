"""Torque-speed characteristic of the motor and its quasi-static running speed.

Eq. (2): T_M(s) = Tb / (1 + (sb - s)^2 (a/s - b s^2)), Eq. (3): s = (Ns - n)/Ns.
The quasi-static running speed solves T_M(n) = T on the stable branch,
Ns (1 - sb) <= n <= Ns, where the torque falls monotonically with speed.
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np

from gear_env.physics.kernels import entry_kernel, over_scenarios
from gear_env.physics.params import Gearbox, Motor

__all__ = [
    "LoadSide",
    "MotorStallError",
    "motor_torque",
    "motor_torque_from_load",
    "running_speed",
    "starting_torque",
]

LoadSide = Literal["motor", "machine"]
"""Where a load profile's torque acts.

``"motor"``: the value is the torque at the motor shaft and enters the motor
characteristic as it is; the machine shaft then carries Z2/Z1 times it. This
is how the paper's numbers reproduce (docs/paper.md, section 3: 10 -> 31.5 N m gives
the paper's 1310 rpm mean speed only when read this way).
``"machine"``: the value is the torque at the machine shaft (22) and is
referred to the motor through the gear ratio, T_M = T_L Z1/Z2.
"""


class MotorStallError(ValueError):
    """The load exceeds the breakdown torque: there is no running speed."""


def motor_torque(motor: Motor, speed_rpm: np.ndarray | float) -> np.ndarray:
    """Motor torque T_M [N m] at the given speed(s) [rpm], 0 <= n <= Ns (Eqs. 2-3)."""
    n = np.asarray(speed_rpm, dtype=float)
    ns = motor.synchronous_speed_rpm
    if not np.all(np.isfinite(n)) or np.any(n < 0) or np.any(n > ns):
        bad = float(n[~(np.isfinite(n) & (n >= 0) & (n <= ns))].flat[0])
        raise ValueError(f"speed_rpm = {bad!r} is outside the motor's range [0, {ns:g}] rpm")
    s = (ns - n) / ns
    safe = np.where(s > 0, s, 1.0)
    torque = motor.breakdown_torque_Nm / (
        1.0 + (motor.breakdown_slip - safe) ** 2 * (motor.a / safe - motor.b * safe**2)
    )
    # At synchronous speed (s = 0) a/s diverges and the torque vanishes.
    return np.where(s > 0, torque, 0.0)


def starting_torque(motor: Motor) -> float:
    """Torque at standstill, T_M(s = 1) [N m]."""
    return float(motor_torque(motor, 0.0))


def motor_torque_from_load(load_Nm: np.ndarray, gearbox: Gearbox, load_side: LoadSide) -> np.ndarray:
    """The torque the motor must deliver [N m] for a load profile's value."""
    if load_side not in get_args(LoadSide):
        raise ValueError(f"load_side = {load_side!r} must be one of {get_args(LoadSide)}")
    load = np.asarray(load_Nm, dtype=float)
    return load if load_side == "motor" else load / gearbox.ratio


def running_speed(motor: Motor, torque_Nm: np.ndarray | float) -> np.ndarray:
    """Quasi-static running speed [rpm] at which the motor delivers ``torque_Nm``.

    Vectorized over any array shape; the stable branch is the unique root.

    Raises:
        MotorStallError: a torque above the breakdown torque (the motor stalls).
        ValueError: a negative or non-finite torque (generator operation is
            not modelled).
    """
    torque = np.asarray(torque_Nm, dtype=float)
    if not np.all(np.isfinite(torque)):
        raise ValueError("torque_Nm contains NaN or infinite values")
    if torque.size and torque.min() < 0:
        raise ValueError(
            f"torque_Nm = {torque.min()!r} is negative: the motor model covers 0 <= T <= "
            f"{motor.breakdown_torque_Nm:g} N m (generator operation is not modelled)"
        )
    if torque.size and torque.max() > motor.breakdown_torque_Nm:
        raise MotorStallError(
            f"the motor must deliver {torque.max():.6g} N m, more than its breakdown torque "
            f"{motor.breakdown_torque_Nm:g} N m: it stalls and has no running speed. "
            "Lower the load or choose a stronger Motor."
        )
    rows = torque.reshape(-1, torque.shape[-1]) if torque.ndim and torque.size else torque.reshape(-1, 1)
    slip = _stable_slip(rows, motor.breakdown_torque_Nm, motor.breakdown_slip, motor.a, motor.b)
    return (motor.synchronous_speed_rpm * (1.0 - slip)).reshape(torque.shape)


def _stable_slip(torque: np.ndarray, tb: float, sb: float, a: float, b: float) -> np.ndarray:
    """The slip at each torque of the rows (time along the last axis), each row exactly as if alone, the rows
    on the kernel threads."""
    out = np.empty(torque.shape)
    over_scenarios(_stable_slip_row, torque.shape[0], lambda r: (torque[r], tb, sb, a, b, out[r]))
    return out


@entry_kernel(nogil=True)
def _stable_slip_row(torque, tb, sb, a, b, out):
    # Root of g(s) = (sb - s)^2 (a - b s^3) - s (Tb/T - 1) on [0, sb]: g is
    # strictly decreasing there (Motor checks a > b sb^3), g(0) > 0 >= g(sb).
    # Safeguarded Newton, warm-started from the previous sample: loads are
    # mostly continuous, so two or three iterations suffice.
    s = 0.5 * sb
    for i in range(torque.size):
        t = torque[i]
        if t <= 0.0:
            out[i] = 0.0
            continue
        r = tb / t - 1.0
        lo, hi = 0.0, sb
        if not (lo < s < hi):
            s = 0.5 * sb
        for _ in range(200):
            d = sb - s
            g = d * d * (a - b * s * s * s) - s * r
            if g > 0.0:
                lo = s
            else:
                hi = s
            dg = -2.0 * d * (a - b * s * s * s) - 3.0 * b * s * s * d * d - r
            s_new = s - g / dg
            newton = lo <= s_new <= hi  # inclusive: at the root the step may round to 0 at a bracket end
            if not newton:
                s_new = 0.5 * (lo + hi)
            # Quadratic convergence: a Newton step of 1e-12 leaves an error far
            # below roundoff. A bisection step says nothing about the error.
            done = (newton and abs(s_new - s) <= 1e-12) or hi - lo <= 1e-15
            s = s_new
            if done:
                break
        out[i] = s

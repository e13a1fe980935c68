"""Load profiles: the torque the driven machine demands, as a function of time.

Each profile is a small frozen dataclass, validated at construction and
evaluated vectorized over time: ``profile(t_s) -> torque [N m]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_env.physics.params import check_range

__all__ = ["ConstantLoad", "LoadProfile", "SawtoothLoad"]


@dataclass(frozen=True)
class ConstantLoad:
    """A steady torque.

    Attributes:
        torque_Nm: the load torque [N m] (paper's constant case: 20.5 N m).
    """

    torque_Nm: float = 20.5

    def __post_init__(self) -> None:
        check_range("ConstantLoad", "torque_Nm", self.torque_Nm, 0.0)

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        return np.full(np.shape(t_s), float(self.torque_Nm))

    @property
    def peak_Nm(self) -> float:
        return float(self.torque_Nm)


@dataclass(frozen=True)
class SawtoothLoad:
    """A periodic ramp: rises from ``low`` to ``high``, then falls back.

    The rise takes ``rise_fraction`` of each period and the fall the rest;
    ``rise_fraction = 1`` drops back instantly (the paper's Fig. 6: 10 -> 31.5
    N m at 15 Hz). Each period starts at the low value at t = k / frequency.

    Attributes:
        low_Nm: minimum torque [N m].
        high_Nm: maximum torque [N m].
        frequency_Hz: repetition frequency [Hz].
        rise_fraction: fraction of the period spent rising [-], in (0, 1].
    """

    low_Nm: float = 10.0
    high_Nm: float = 31.5
    frequency_Hz: float = 15.0
    rise_fraction: float = 1.0

    def __post_init__(self) -> None:
        check_range("SawtoothLoad", "low_Nm", self.low_Nm, 0.0)
        check_range("SawtoothLoad", "high_Nm", self.high_Nm, self.low_Nm)
        check_range("SawtoothLoad", "frequency_Hz", self.frequency_Hz, 0.0, low_open=True)
        check_range("SawtoothLoad", "rise_fraction", self.rise_fraction, 0.0, 1.0, low_open=True)

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        x = np.mod(np.asarray(t_s, dtype=float) * self.frequency_Hz, 1.0)
        r = self.rise_fraction
        rising = x / r
        falling = (1.0 - x) / (1.0 - r) if r < 1.0 else rising
        shape = np.where(x < r, rising, falling)
        return self.low_Nm + (self.high_Nm - self.low_Nm) * shape

    @property
    def peak_Nm(self) -> float:
        return float(self.high_Nm)


LoadProfile = ConstantLoad | SawtoothLoad

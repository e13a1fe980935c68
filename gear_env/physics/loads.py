"""Load profiles: the torque the driven machine demands [N m], as a function of time [s].

Every profile is a small frozen, validated dataclass with the same interface:

- ``realize(rng, start_s, end_s)`` returns a signal ``signal(t_s) -> torque``,
  vectorized (float64, same shape as ``t_s``) and valid for t in
  [start_s, end_s] (a random one raises ``ValueError`` at times it has not
  drawn). It is a pure function of t, so evaluating consecutive blocks gives
  the same bits as one call. Deterministic profiles return themselves (they
  are callable) and leave ``rng`` untouched; random ones draw their whole
  path from ``rng`` here, so the same generator state gives the same path.
- ``peak_Nm`` and ``minimum_Nm`` bound the torque for every realization and
  every t (the exact supremum and infimum for deterministic profiles): the
  simulator rejects a load the motor cannot drive. ``minimum_Nm >= 0`` always,
  as a load never drives the motor.
- ``characteristic_frequency_Hz``: the repetition frequency of periodic
  profiles, the fundamental of ``HarmonicLoad``, the bandwidth of
  ``RandomLoad``, ``None`` for the aperiodic ones.
- ``to_dict`` / ``from_dict`` (``Serializable``), tagged by ``kind``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import lfilter

from gear_env.physics.params import check_range
from gear_env.serialize import Serializable

__all__ = [
    "LOAD_KINDS",
    "ConstantLoad",
    "DiggingLoad",
    "HarmonicLoad",
    "LoadProfile",
    "RampLoad",
    "RandomLoad",
    "SawtoothLoad",
    "SineLoad",
    "SquareLoad",
]

Signal = Callable[[np.ndarray], np.ndarray]
"""What ``realize`` returns: time [s] -> load torque [N m]."""


def _check_interval(owner: str, start_s: float, end_s: float) -> None:
    check_range(owner, "start_s", start_s)
    check_range(owner, "end_s", end_s, start_s)


def _check_mean(owner: str, mean_Nm: float, depth_Nm: float) -> None:
    """``mean_Nm - depth_Nm`` is the profile's minimum, which must not be negative."""
    check_range(owner, "mean_Nm", mean_Nm)
    if mean_Nm < depth_Nm:
        raise ValueError(
            f"{owner}.mean_Nm = {mean_Nm!r} is outside the allowed range [{depth_Nm:g}, inf]: the load would "
            f"dip to {mean_Nm - depth_Nm:g} N m, and a load never drives the motor"
        )


def _check_covered(owner: str, inside: np.ndarray, t_s: np.ndarray) -> None:
    if not np.all(inside):
        bad = np.asarray(t_s)[~inside]
        raise ValueError(f"{owner}: t_s = {bad.min():g}..{bad.max():g} s lies outside the realized interval")


class _Deterministic(Serializable):
    """Profiles without randomness: their realization is the profile itself."""

    def realize(self, rng: np.random.Generator, start_s: float, end_s: float) -> Signal:
        _check_interval(f"{type(self).__name__}.realize", start_s, end_s)
        return self


class _LowHighCycle:
    """Bounds and frequency of the cyclic profiles that swing between ``low_Nm`` and ``high_Nm``."""

    @property
    def peak_Nm(self) -> float:
        return float(self.high_Nm)

    @property
    def minimum_Nm(self) -> float:
        return float(self.low_Nm)

    @property
    def characteristic_frequency_Hz(self) -> float | None:
        return float(self.frequency_Hz)


@dataclass(frozen=True)
class ConstantLoad(_Deterministic):
    """A steady torque.

    Attributes:
        torque_Nm: the load torque [N m] (paper's constant case: 20.5 N m).
    """

    kind: ClassVar[str] = "constant"
    torque_Nm: float = 20.5

    def __post_init__(self) -> None:
        check_range("ConstantLoad", "torque_Nm", self.torque_Nm, 0.0)

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        return np.full(np.shape(t_s), float(self.torque_Nm))

    @property
    def peak_Nm(self) -> float:
        return float(self.torque_Nm)

    @property
    def minimum_Nm(self) -> float:
        return float(self.torque_Nm)

    @property
    def characteristic_frequency_Hz(self) -> float | None:
        return None


@dataclass(frozen=True)
class SawtoothLoad(_LowHighCycle, _Deterministic):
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

    kind: ClassVar[str] = "sawtooth"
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


@dataclass(frozen=True)
class SineLoad(_Deterministic):
    """A sinusoidal torque: ``mean + amplitude sin(2 pi f t + phase)``.

    Attributes:
        mean_Nm: mean torque [N m], at least ``amplitude_Nm``.
        amplitude_Nm: amplitude [N m], >= 0.
        frequency_Hz: frequency [Hz], > 0.
        phase_rad: phase at t = 0 [rad].
    """

    kind: ClassVar[str] = "sine"
    mean_Nm: float = 20.0
    amplitude_Nm: float = 5.0
    frequency_Hz: float = 10.0
    phase_rad: float = 0.0

    def __post_init__(self) -> None:
        check_range("SineLoad", "amplitude_Nm", self.amplitude_Nm, 0.0)
        _check_mean("SineLoad", self.mean_Nm, self.amplitude_Nm)
        check_range("SineLoad", "frequency_Hz", self.frequency_Hz, 0.0, low_open=True)
        check_range("SineLoad", "phase_rad", self.phase_rad)

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        return self.mean_Nm + self.amplitude_Nm * np.sin(2.0 * np.pi * self.frequency_Hz * t + self.phase_rad)

    @property
    def peak_Nm(self) -> float:
        return float(self.mean_Nm + self.amplitude_Nm)

    @property
    def minimum_Nm(self) -> float:
        return float(self.mean_Nm - self.amplitude_Nm)

    @property
    def characteristic_frequency_Hz(self) -> float | None:
        return float(self.frequency_Hz)


@dataclass(frozen=True)
class SquareLoad(_LowHighCycle, _Deterministic):
    """A square wave: ``high`` during the first ``duty`` fraction of each period, ``low`` after.

    Attributes:
        low_Nm: torque in the low phase [N m], >= 0.
        high_Nm: torque in the high phase [N m], >= ``low_Nm``.
        frequency_Hz: repetition frequency [Hz], > 0.
        duty: fraction of the period at ``high_Nm`` [-], in (0, 1).
    """

    kind: ClassVar[str] = "square"
    low_Nm: float = 15.0
    high_Nm: float = 25.0
    frequency_Hz: float = 5.0
    duty: float = 0.5

    def __post_init__(self) -> None:
        check_range("SquareLoad", "low_Nm", self.low_Nm, 0.0)
        check_range("SquareLoad", "high_Nm", self.high_Nm, self.low_Nm)
        check_range("SquareLoad", "frequency_Hz", self.frequency_Hz, 0.0, low_open=True)
        check_range("SquareLoad", "duty", self.duty, 0.0, 1.0, low_open=True, high_open=True)

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        x = np.mod(np.asarray(t_s, dtype=float) * self.frequency_Hz, 1.0)
        return np.where(x < self.duty, float(self.high_Nm), float(self.low_Nm))


def _float_tuple(owner: str, name: str, values: Sequence[float], low: float = -math.inf) -> tuple[float, ...]:
    if isinstance(values, str) or not isinstance(values, Sequence | np.ndarray):
        raise ValueError(f"{owner}.{name} = {values!r} must be a sequence of numbers")
    for i, v in enumerate(values):
        check_range(owner, f"{name}[{i}]", v, low)
    return tuple(float(v) for v in values)


@dataclass(frozen=True)
class HarmonicLoad(_Deterministic):
    """A periodic torque made of harmonics: ``mean + sum_k A_k cos(2 pi k f0 t + phi_k)``, k = 1..K.

    ``peak_Nm`` and ``minimum_Nm`` are the true extrema over a period, found
    numerically (to about 1e-9 N m), since the harmonics rarely peak together.

    Attributes:
        mean_Nm: mean torque [N m]; the minimum over a period must be >= 0.
        fundamental_Hz: fundamental frequency f0 [Hz], > 0.
        amplitudes_Nm: A_1..A_K [N m], each >= 0, K >= 1.
        phases_rad: phi_1..phi_K [rad], as many as amplitudes.
    """

    kind: ClassVar[str] = "harmonics"
    mean_Nm: float = 20.0
    fundamental_Hz: float = 5.0
    amplitudes_Nm: tuple[float, ...] = (4.0, 2.0, 1.0)
    phases_rad: tuple[float, ...] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        check_range("HarmonicLoad", "fundamental_Hz", self.fundamental_Hz, 0.0, low_open=True)
        # Lists and arrays are accepted but stored as tuples, so the profile stays hashable.
        object.__setattr__(self, "amplitudes_Nm", _float_tuple("HarmonicLoad", "amplitudes_Nm", self.amplitudes_Nm, 0))
        object.__setattr__(self, "phases_rad", _float_tuple("HarmonicLoad", "phases_rad", self.phases_rad))
        if not self.amplitudes_Nm:
            raise ValueError("HarmonicLoad.amplitudes_Nm = () must hold at least one harmonic")
        if len(self.phases_rad) != len(self.amplitudes_Nm):
            raise ValueError(
                f"HarmonicLoad.phases_rad has {len(self.phases_rad)} entries, amplitudes_Nm "
                f"{len(self.amplitudes_Nm)}: they must match"
            )
        _check_mean("HarmonicLoad", self.mean_Nm, -self._oscillation_range[0])

    @classmethod
    def with_random_phases(
        cls, rng: np.random.Generator, *, mean_Nm: float, fundamental_Hz: float, amplitudes_Nm: Sequence[float]
    ) -> HarmonicLoad:
        """A profile whose phases are drawn uniformly in [0, 2 pi) from ``rng``."""
        phases = rng.uniform(0.0, 2.0 * np.pi, len(amplitudes_Nm))
        return cls(mean_Nm=mean_Nm, fundamental_Hz=fundamental_Hz, amplitudes_Nm=tuple(amplitudes_Nm),
                   phases_rad=tuple(phases.tolist()))

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        out = np.full(t.shape, float(self.mean_Nm))
        for k, (a, phi) in enumerate(zip(self.amplitudes_Nm, self.phases_rad, strict=True), start=1):
            out += a * np.cos(2.0 * np.pi * k * self.fundamental_Hz * t + phi)
        return out

    @cached_property
    def _oscillation_range(self) -> tuple[float, float]:
        """(min, max) of the zero-mean part over one period [N m].

        A dense grid (256 points per period of the highest harmonic) brackets
        every local extremum; each is then refined by a bounded scalar search.
        Only the grid's local extrema are refined, as a degree-K trigonometric
        polynomial has at most K of each.
        """
        k = np.arange(1, len(self.amplitudes_Nm) + 1)
        amps, phases = np.array(self.amplitudes_Nm), np.array(self.phases_rad)

        def wave(u):  # u: time in periods of the fundamental
            return (amps * np.cos(2.0 * np.pi * np.multiply.outer(u, k) + phases)).sum(axis=-1)

        n = 256 * len(k)
        grid = wave(np.arange(n) / n)
        extremes = []
        for sign in (-1.0, 1.0):
            g = sign * grid
            best = float(g.max())
            for j in np.flatnonzero((g > np.roll(g, 1)) & (g >= np.roll(g, -1))):
                res = minimize_scalar(
                    lambda u, s=sign: -s * float(wave(u)),
                    bounds=((j - 1) / n, (j + 1) / n),
                    method="bounded",
                    options={"xatol": 1e-12},
                )
                best = max(best, -float(res.fun))
            extremes.append(sign * best)
        return extremes[0], extremes[1]

    @property
    def peak_Nm(self) -> float:
        return float(self.mean_Nm + self._oscillation_range[1])

    @property
    def minimum_Nm(self) -> float:
        return float(self.mean_Nm + self._oscillation_range[0])

    @property
    def characteristic_frequency_Hz(self) -> float | None:
        return float(self.fundamental_Hz)


@dataclass(frozen=True, eq=False)
class _RandomPath:
    """One realization of a ``RandomLoad``: the OU process on its knots."""

    mean_Nm: float
    deviation_Nm: float
    knots_s: np.ndarray
    x: np.ndarray

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        _check_covered("RandomLoad", (t >= self.knots_s[0]) & (t <= self.knots_s[-1]), t)
        return self.mean_Nm + self.deviation_Nm * np.tanh(np.interp(t, self.knots_s, self.x))


@dataclass(frozen=True)
class RandomLoad(Serializable):
    """Band-limited random fluctuation: ``T = mean + deviation tanh(x(t))``.

    x is a stationary standard Ornstein-Uhlenbeck process (unit variance,
    autocorrelation exp(-2 pi bandwidth |tau|)), sampled exactly on knots
    spaced 1 / (16 bandwidth) and interpolated linearly between them. The
    tanh squashes it into the open interval mean +- deviation: unlike a
    Gaussian, the torque has a hard bound that the motor's breakdown check
    can rely on, while small fluctuations stay close to Gaussian.

    Attributes:
        mean_Nm: centre of the fluctuation [N m], at least ``deviation_Nm``.
        deviation_Nm: half-width of the torque range [N m], >= 0.
        bandwidth_Hz: corner frequency of the OU spectrum [Hz], > 0.
    """

    kind: ClassVar[str] = "random"
    mean_Nm: float = 20.0
    deviation_Nm: float = 6.0
    bandwidth_Hz: float = 5.0

    def __post_init__(self) -> None:
        check_range("RandomLoad", "deviation_Nm", self.deviation_Nm, 0.0)
        _check_mean("RandomLoad", self.mean_Nm, self.deviation_Nm)
        check_range("RandomLoad", "bandwidth_Hz", self.bandwidth_Hz, 0.0, low_open=True)

    def realize(self, rng: np.random.Generator, start_s: float, end_s: float) -> Signal:
        _check_interval("RandomLoad.realize", start_s, end_s)
        h = 1.0 / (16.0 * self.bandwidth_Hz)
        knots = start_s + h * np.arange(math.ceil((end_s - start_s) / h) + 1)
        rho = math.exp(-2.0 * math.pi * self.bandwidth_Hz * h)
        z = rng.standard_normal(knots.size)
        z[1:] *= math.sqrt(1.0 - rho * rho)
        # x_0 = z_0 ~ N(0, 1), x_{k+1} = rho x_k + sqrt(1 - rho^2) xi_k: the exact AR(1) update.
        x = lfilter([1.0], [1.0, -rho], z)
        return _RandomPath(float(self.mean_Nm), float(self.deviation_Nm), knots, x)

    @property
    def peak_Nm(self) -> float:
        return float(self.mean_Nm + self.deviation_Nm)

    @property
    def minimum_Nm(self) -> float:
        return float(self.mean_Nm - self.deviation_Nm)

    @property
    def characteristic_frequency_Hz(self) -> float | None:
        return float(self.bandwidth_Hz)


@dataclass(frozen=True, eq=False)
class _DiggingPath:
    """One realization of a ``DiggingLoad``: its per-cycle heights from cycle ``first_cycle`` on."""

    load: DiggingLoad
    first_cycle: int
    heights: np.ndarray

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        i = np.floor(t * self.load.frequency_Hz) - self.first_cycle
        _check_covered("DiggingLoad", (i >= 0) & (i < self.heights.size), t)
        return self.load._torque(t, self.heights[i.astype(np.intp)])


@dataclass(frozen=True)
class DiggingLoad(_LowHighCycle, Serializable):
    """The bucket-wheel excavator cycle of the paper's field case (Section 3.4, Fig. 16b).

    Each period a bucket cuts: the torque rises slowly, as sin^2, over the
    first ``rise_fraction`` of the period, then drops fast, as cos^2, when the
    bucket leaves the ground. Cycle k = floor(t f) (negative t included) peaks
    at ``low + (high - low) h_k`` with h_k = 1 - variation U_k, U_k ~ U(0, 1)
    drawn per cycle. With ``variation = 0`` the profile is deterministic and
    callable; otherwise ``realize`` it.

    Attributes:
        low_Nm: torque between cuts [N m], >= 0.
        high_Nm: highest possible peak torque [N m], >= ``low_Nm``.
        frequency_Hz: bucket rate [Hz], > 0.
        rise_fraction: fraction of the period spent rising [-], in [0.5, 1).
        variation: relative spread of the cycle heights [-], in [0, 1].
    """

    kind: ClassVar[str] = "digging"
    low_Nm: float = 10.0
    high_Nm: float = 28.0
    frequency_Hz: float = 3.0
    rise_fraction: float = 0.85
    variation: float = 0.2

    def __post_init__(self) -> None:
        check_range("DiggingLoad", "low_Nm", self.low_Nm, 0.0)
        check_range("DiggingLoad", "high_Nm", self.high_Nm, self.low_Nm)
        check_range("DiggingLoad", "frequency_Hz", self.frequency_Hz, 0.0, low_open=True)
        check_range("DiggingLoad", "rise_fraction", self.rise_fraction, 0.5, 1.0, high_open=True)
        check_range("DiggingLoad", "variation", self.variation, 0.0, 1.0)

    def realize(self, rng: np.random.Generator, start_s: float, end_s: float) -> Signal:
        _check_interval("DiggingLoad.realize", start_s, end_s)
        if self.variation == 0:
            return self
        first, last = math.floor(start_s * self.frequency_Hz), math.floor(end_s * self.frequency_Hz)
        return _DiggingPath(self, first, 1.0 - self.variation * rng.uniform(size=last - first + 1))

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        if self.variation != 0:
            raise TypeError(
                f"DiggingLoad with variation = {self.variation!r} is random: call "
                "realize(rng, start_s, end_s) and evaluate the signal it returns"
            )
        return self._torque(np.asarray(t_s, dtype=float), 1.0)

    def _torque(self, t: np.ndarray, height: np.ndarray | float) -> np.ndarray:
        u = t * self.frequency_Hz
        x = u - np.floor(u)
        r = self.rise_fraction
        shape = np.where(x < r, np.sin(0.5 * np.pi * x / r) ** 2, np.cos(0.5 * np.pi * (x - r) / (1.0 - r)) ** 2)
        return self.low_Nm + (self.high_Nm - self.low_Nm) * height * shape


@dataclass(frozen=True)
class RampLoad(_Deterministic):
    """A change of load: ``start_Nm`` until ``start_time_s``, linear to ``end_Nm``, then ``end_Nm``.

    Attributes:
        start_Nm: torque before the ramp [N m], >= 0.
        end_Nm: torque after the ramp [N m], >= 0.
        start_time_s: when the ramp begins [s] (may be negative).
        ramp_duration_s: length of the ramp [s], >= 0; 0 is a step at ``start_time_s``.
    """

    kind: ClassVar[str] = "ramp"
    start_Nm: float = 10.0
    end_Nm: float = 25.0
    start_time_s: float = 0.1
    ramp_duration_s: float = 0.1

    def __post_init__(self) -> None:
        check_range("RampLoad", "start_Nm", self.start_Nm, 0.0)
        check_range("RampLoad", "end_Nm", self.end_Nm, 0.0)
        check_range("RampLoad", "start_time_s", self.start_time_s)
        check_range("RampLoad", "ramp_duration_s", self.ramp_duration_s, 0.0)

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        if self.ramp_duration_s == 0:  # np.interp is undefined for the repeated abscissa of a step
            return np.where(t < self.start_time_s, float(self.start_Nm), float(self.end_Nm))
        t1 = self.start_time_s + self.ramp_duration_s
        return np.interp(t, [self.start_time_s, t1], [self.start_Nm, self.end_Nm])

    @property
    def peak_Nm(self) -> float:
        return float(max(self.start_Nm, self.end_Nm))

    @property
    def minimum_Nm(self) -> float:
        return float(min(self.start_Nm, self.end_Nm))

    @property
    def characteristic_frequency_Hz(self) -> float | None:
        return None


LoadProfile = (
    ConstantLoad | SawtoothLoad | SineLoad | SquareLoad | HarmonicLoad | RandomLoad | DiggingLoad | RampLoad
)
"""Any load profile (a union: usable in annotations, ``isinstance`` and ``from_dict``)."""

LOAD_KINDS: dict[str, type] = {
    cls.kind: cls
    for cls in (ConstantLoad, SawtoothLoad, SineLoad, SquareLoad, HarmonicLoad, RandomLoad, DiggingLoad, RampLoad)
}
"""Profile class by its ``kind`` tag."""

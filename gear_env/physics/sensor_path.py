"""The path from the bearing block to the recorded signal: mounting, housing, cable, amplifier.

A real accelerometer does not see the bearing block's acceleration as it is.
In the order applied here (each part can be left out):

1. orientation: the sensor's axis is turned by ``orientation_deg`` in the
   block's x-y plane, so a channel records x cos(t) + y sin(t) (a y channel
   -x sin(t) + y cos(t)): a projection of both directions (formed by the
   solvers' output rows, before the anti-alias filter: it is linear);
2. bearing noise: broadband structure-borne noise of the bearings and of
   friction, white at the bearing block at ``bearing_noise_dB`` re the
   block's vibration RMS, so that the resonances below shape it as they shape
   the gear's vibration;
3. transfer resonances: housing and mount modes between the bearing and the
   sensor, each a second-order band-pass in parallel with the direct path,
   H(s) = 1 + sum_i g_i (2 zeta_i w_i s) / (s^2 + 2 zeta_i w_i s + w_i^2),
   so the gain at f_i is about 1 + g_i (digital form: the bilinear transform
   pre-warped at f_i); g_i is the mode's residue at this sensor over the
   direct path, of either sign (a mode shape has nodes: where the sensor
   sits across one from the bearing, the mode answers in antiphase and the
   response dips to |1 + g_i| at f_i);
4. gain: the sensitivity's calibration error, a factor on the vibration;
5. additive parts, each at a level relative to the RMS of the signal after
   1-4 (so in dB re that RMS): pink (1/f) background noise at
   ``pink_snr_dB`` (the white noise of ``Sensor.snr_dB`` is added beside it),
   mains lines at harmonics of 50 or 60 Hz with random phases, and rare
   impulsive spikes (Poisson times, random sign, decaying over 0.2 ms).

The resonances are filtered from rest ``lead_s`` (9 decay times of the
slowest) before t = 0, the simulated warm-up extended to cover it, so what is
left of the filter's start at t = 0 is below 1e-3 of the path's response. The random parts are drawn from
the scenario's own sensor-path stream (``Scenario.generators``), channel after
channel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gear_env.physics.kernels import entry_kernel
from gear_env.physics.params import check_range
from gear_env.serialize import Serializable

__all__ = ["MAINS_HZ", "MAX_RESONANCES", "Resonance", "SensorPath", "SPIKE_DECAY_S"]

MAINS_HZ = (50.0, 60.0)
"""Supply frequencies a mains line may have unless ``allow_any_mains``."""

SPIKE_DECAY_S = 2e-4
"""Decay time of a spike [s]."""

MAX_RESONANCES = 256
"""Most resonances a path may have (a housing's modes up to the sensor's band)."""

_LEAD_DECAYS = 9.0


@dataclass(frozen=True)
class Resonance(Serializable):
    """One structural resonance of the transfer path.

    Attributes:
        frequency_Hz: its frequency [Hz], below half the sensor rate.
        damping_ratio: zeta [-], in [0.01, 0.5].
        gain: g, the added gain at the resonance over the direct path's 1 [-], in [-20, 20]: the mode's
            residue at the sensor, of either sign.
    """

    frequency_Hz: float = 3000.0
    damping_ratio: float = 0.05
    gain: float = 1.0

    def __post_init__(self) -> None:
        check_range("Resonance", "frequency_Hz", self.frequency_Hz, 10.0, 1e6)
        check_range("Resonance", "damping_ratio", self.damping_ratio, 0.01, 0.5)
        check_range("Resonance", "gain", self.gain, -20.0, 20.0)

    @property
    def decay_s(self) -> float:
        """1 / (zeta w), the time constant of its ringing [s]."""
        return 1.0 / (self.damping_ratio * 2.0 * math.pi * self.frequency_Hz)


@dataclass(frozen=True)
class SensorPath(Serializable):
    """What lies between a bearing block and the recorded signal (see the module docstring).

    The default is the ideal sensor: every part off.

    Attributes:
        orientation_deg: the sensor axes' turn in the block's x-y plane [deg], in [-90, 90].
        resonances: the transfer path's resonances (at most ``MAX_RESONANCES``).
        gain: sensitivity factor on the vibration [-], in [0.1, 10].
        bearing_noise_dB: broadband bearing and friction noise at the bearing block [dB re its vibration's
            RMS], or None for none.
        pink_snr_dB: pink background noise at this SNR [dB], or None for none.
        mains_Hz: supply frequency of the mains lines [Hz] (50 or 60), or None for none.
        mains_lines: (harmonic, level [dB re the signal RMS]) of each mains line, e.g. ((1, -25), (3, -35)).
        allow_any_mains: accept a ``mains_Hz`` other than 50 or 60 (a test signal, a variable-frequency drive).
        spike_rate_Hz: mean number of spikes per second [1/s].
        spike_dB: peak of each spike [dB re the signal RMS].
    """

    orientation_deg: float = 0.0
    resonances: tuple[Resonance, ...] = ()
    gain: float = 1.0
    bearing_noise_dB: float | None = None
    pink_snr_dB: float | None = None
    mains_Hz: float | None = None
    mains_lines: tuple[tuple[int, float], ...] = ()
    allow_any_mains: bool = False
    spike_rate_Hz: float = 0.0
    spike_dB: float = 0.0

    def __post_init__(self) -> None:
        name = "SensorPath"
        check_range(name, "orientation_deg", self.orientation_deg, -90.0, 90.0)
        if not isinstance(self.resonances, tuple) or not all(isinstance(r, Resonance) for r in self.resonances):
            raise ValueError(f"{name}.resonances = {self.resonances!r} must be a tuple of Resonance")
        if len(self.resonances) > MAX_RESONANCES:
            raise ValueError(f"{name}.resonances has {len(self.resonances)} entries; at most {MAX_RESONANCES}")
        check_range(name, "gain", self.gain, 0.1, 10.0)
        if self.bearing_noise_dB is not None:
            check_range(name, "bearing_noise_dB", self.bearing_noise_dB, -60.0, 20.0)
        if self.pink_snr_dB is not None:
            check_range(name, "pink_snr_dB", self.pink_snr_dB, -60.0, 200.0)
        if not isinstance(self.allow_any_mains, bool):
            raise ValueError(f"{name}.allow_any_mains = {self.allow_any_mains!r} must be true or false")
        if self.mains_Hz is not None:
            check_range(name, "mains_Hz", self.mains_Hz, 1.0, 1000.0)
            if self.mains_Hz not in MAINS_HZ and not self.allow_any_mains:
                raise ValueError(f"{name}.mains_Hz = {self.mains_Hz!r} must be 50 or 60 (supply frequencies); "
                                 "set allow_any_mains to use another")
        if not isinstance(self.mains_lines, tuple):
            raise ValueError(f"{name}.mains_lines = {self.mains_lines!r} must be a tuple of (harmonic, dB) pairs")
        for i, line in enumerate(self.mains_lines):
            if (not isinstance(line, tuple) or len(line) != 2 or isinstance(line[0], bool)
                    or not isinstance(line[0], int) or line[0] < 1):
                raise ValueError(f"{name}.mains_lines[{i}] = {line!r} must be a (harmonic >= 1, level dB) pair")
            check_range(name, f"mains_lines[{i}][1]", line[1], -200.0, 40.0)
        if self.mains_lines and self.mains_Hz is None:
            raise ValueError(f"{name}.mains_lines is set but mains_Hz is None: give the supply frequency")
        check_range(name, "spike_rate_Hz", self.spike_rate_Hz, 0.0, 1000.0)
        check_range(name, "spike_dB", self.spike_dB, -60.0, 60.0)

    def check(self, sample_rate_Hz: float) -> None:
        """Raise ``ValueError`` unless every resonance and mains line lies below half the sensor rate."""
        nyquist = 0.5 * sample_rate_Hz
        for i, r in enumerate(self.resonances):
            if r.frequency_Hz >= nyquist:
                raise ValueError(f"SensorPath.resonances[{i}].frequency_Hz = {r.frequency_Hz!r} must lie below "
                                 f"half the sensor rate, {nyquist:g} Hz")
        for i, (k, _) in enumerate(self.mains_lines):
            if k * self.mains_Hz >= nyquist:
                raise ValueError(f"SensorPath.mains_lines[{i}]: harmonic {k} of {self.mains_Hz:g} Hz lies above "
                                 f"half the sensor rate, {nyquist:g} Hz")

    @property
    def lead_s(self) -> float:
        """How long before t = 0 the resonances start filtering: 9 of their slowest decay times [s]."""
        return _LEAD_DECAYS * max((r.decay_s for r in self.resonances), default=0.0)

    def lead_samples(self, fs_Hz: float) -> int:
        """``lead_s`` in samples at the sensor rate."""
        return math.ceil(self.lead_s * fs_Hz)

    def apply(self, signal: np.ndarray, fs_Hz: float, lead: int, rng: np.random.Generator) -> np.ndarray:
        """The recorded channel from the acceleration along the sensor's (turned) axis.

        Args:
            signal: that acceleration, ``lead`` samples before t = 0 and the n after it.
            fs_Hz: the sensor rate.
            lead: samples before t = 0.
            rng: the stream of the random parts (noise, mains phases, spikes).

        Returns:
            (n,) the channel from t = 0 [m/s^2], before the white noise of ``Sensor.snr_dB``.
        """
        if self.bearing_noise_dB is not None:
            level = float(np.sqrt(np.mean(signal[lead:] ** 2))) * 10.0 ** (self.bearing_noise_dB / 20.0)
            signal = signal + level * rng.standard_normal(signal.size)
        if self.resonances:
            coefficients = np.array([(*_bandpass(r, fs_Hz), r.gain) for r in self.resonances])
            signal = _resonance_bank(np.ascontiguousarray(signal, dtype=float), coefficients)
        signal = self.gain * signal[lead:]
        n = signal.size
        rms = float(np.sqrt(np.mean(signal**2)))
        if self.pink_snr_dB is not None:
            pink = _pink(n, rng)
            signal = signal + rms * 10.0 ** (-self.pink_snr_dB / 20.0) * pink
        if self.mains_lines:
            time = np.arange(n) / fs_Hz
            for k, level in self.mains_lines:
                amp = math.sqrt(2.0) * rms * 10.0 ** (level / 20.0)  # level is the line's RMS re the signal's
                signal = signal + amp * np.sin(2.0 * math.pi * k * self.mains_Hz * time + rng.uniform(0, 2 * math.pi))
        if self.spike_rate_Hz > 0:
            count = int(rng.poisson(self.spike_rate_Hz * n / fs_Hz))
            starts = rng.integers(0, n, size=count)
            signs = rng.choice([-1.0, 1.0], size=count)
            peak = rms * 10.0 ** (self.spike_dB / 20.0)
            tail = np.exp(-np.arange(int(10 * SPIKE_DECAY_S * fs_Hz) + 1) / (SPIKE_DECAY_S * fs_Hz))
            for start, sign in zip(starts, signs, strict=True):
                end = min(n, start + tail.size)
                signal[start:end] += sign * peak * tail[: end - start]
        return signal


def _bandpass(r: Resonance, fs_Hz: float) -> tuple[float, float, float]:
    """(b0, a1, a2): the resonance's band-pass bw s / (s^2 + bw s + w^2) through the bilinear transform
    s = 2 fs (z - 1) / (z + 1), w pre-warped so that the unit-gain peak lands on f_i exactly; its numerator
    is b0 (1 - z^-2), its denominator 1 + a1 z^-1 + a2 z^-2."""
    k = 2.0 * fs_Hz
    w = k * math.tan(math.pi * r.frequency_Hz / fs_Hz)
    bw = 2.0 * r.damping_ratio * w
    a0 = k * k + bw * k + w * w
    return bw * k / a0, 2.0 * (w * w - k * k) / a0, (k * k - bw * k + w * w) / a0


@entry_kernel()
def _resonance_bank(x, coefficients):
    """x plus each resonance's gain times its band-pass of x from rest (rows of ``coefficients``: b0, a1, a2,
    gain), in one pass: the transposed direct form II and the order of scipy's ``lfilter``, so the same bits
    as filtering x once per resonance and summing in the rows' order."""
    n_res = coefficients.shape[0]
    z = np.zeros((n_res, 2))
    out = np.empty_like(x)
    for i in range(x.size):
        xn = x[i]
        acc = xn
        for j in range(n_res):
            b0, a1, a2, gain = coefficients[j, 0], coefficients[j, 1], coefficients[j, 2], coefficients[j, 3]
            y = z[j, 0] + b0 * xn
            z[j, 0] = z[j, 1] + xn * 0.0 - y * a1
            z[j, 1] = xn * -b0 - y * a2
            acc = acc + gain * y
        out[i] = acc
    return out


def _pink(n: int, rng: np.random.Generator) -> np.ndarray:
    """Unit-RMS noise with a 1/f power spectrum (white noise shaped in the frequency domain)."""
    spectrum = np.fft.rfft(rng.standard_normal(n))
    f = np.arange(spectrum.size, dtype=float)
    f[0] = 1.0
    spectrum[0] = 0.0
    noise = np.fft.irfft(spectrum / np.sqrt(f), n)
    return noise / np.sqrt(np.mean(noise**2))

"""Amplitude spectrum (Welch) and envelope spectrum of vibration signals.

Both return one-sided amplitude spectra scaled so that a sinusoid of
amplitude A whose frequency falls on a bin reads A at its peak (Welch with
``scaling="spectrum"`` gives A^2/2; the amplitude is sqrt(2 P)). Between bins
the window's scalloping loss applies: up to 1.42 dB (15 %) for the default
Hann window, below 0.01 dB for ``window="flattop"``.

References: Welch, P. D. (1967), IEEE Trans. Audio Electroacoust. 15(2),
70-73 (averaged periodograms); Randall, R. B. (2011), *Vibration-based
Condition Monitoring*, Wiley, ch. 3 and 5 (envelope analysis of gear signals).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from gear_env.features.base import (
    MAX_FILTER_ORDER,
    Feature,
    Scale,
    as_signals,
    butter_sos,
    check_band,
    check_fs,
    check_positive_int,
    check_scale,
    check_window,
    crop,
    to_scale,
)
from gear_env.physics.params import check_range

__all__ = ["EnvelopeSpectrum", "Spectrum"]


def _welch_amplitude(x: np.ndarray, fs_Hz: float, segment_length: int, overlap: float, window: str):
    if x.shape[-1] < segment_length:
        raise ValueError(f"the signal has {x.shape[-1]} samples, fewer than segment_length = {segment_length}")
    freq, power = signal.welch(x, fs=fs_Hz, window=window, nperseg=segment_length,
                               noverlap=int(round(overlap * segment_length)), scaling="spectrum", axis=-1)
    return freq, np.sqrt(2.0 * power)


@dataclass(frozen=True, kw_only=True)
class Spectrum:
    """Welch-averaged amplitude spectrum.

    Parameters
    ----------
    fs_Hz : float
        Sampling rate [Hz].
    segment_length : int
        Samples per Welch segment; the resolution is fs / segment_length [Hz].
    overlap : float
        Fraction of a segment shared with the next, in [0, 1).
    window : str
        A ``scipy.signal.get_window`` name.
    band_Hz : (float, float) or None
        Frequency range kept [Hz] (None: 0 to Nyquist).
    scale : "linear" or "dB"
        Amplitude [signal unit] or 20 log10 of it.

    Output: ``(*batch, n_freq)`` float32, axes ``{"frequency_Hz"}``.
    """

    fs_Hz: float
    segment_length: int = 4096
    overlap: float = 0.5
    window: str = "hann"
    band_Hz: tuple[float, float] | None = None
    scale: Scale = "dB"

    def __post_init__(self) -> None:
        check_fs("Spectrum", self.fs_Hz)
        check_positive_int("Spectrum", "segment_length", self.segment_length)
        check_range("Spectrum", "overlap", self.overlap, 0.0, 1.0, high_open=True)
        check_window("Spectrum", self.window, self.segment_length)
        check_band("Spectrum", "band_Hz", self.band_Hz, self.fs_Hz)
        check_scale("Spectrum", self.scale)

    def __call__(self, x: np.ndarray) -> Feature:
        x = as_signals(x)
        freq, amp = _welch_amplitude(x, self.fs_Hz, self.segment_length, self.overlap, self.window)
        keep = crop(freq, self.band_Hz)
        return Feature(to_scale(amp[..., keep], self.scale), {"frequency_Hz": freq[keep]})


@dataclass(frozen=True, kw_only=True)
class EnvelopeSpectrum:
    """Spectrum of the Hilbert envelope of a band around a mesh harmonic.

    The signal is band-passed to ``band_Hz`` (zero-phase Butterworth), its
    envelope |x + j H(x)| taken, the envelope's mean removed, and its Welch
    amplitude spectrum returned up to ``max_frequency_Hz``. An amplitude
    modulation A (1 + m cos 2 pi fm t) of a carrier inside the band reads A m
    at fm. ``around_harmonic`` builds the band from a mesh frequency.

    Parameters
    ----------
    fs_Hz : float
        Sampling rate [Hz].
    band_Hz : (float, float)
        Pass band [Hz], inside (0, Nyquist).
    max_frequency_Hz : float
        Highest envelope frequency kept [Hz].
    segment_length, overlap, window : as in ``Spectrum``.
    filter_order : int
        Butterworth order of each of the band edges.
    scale : "linear" or "dB"

    Output: ``(*batch, n_freq)`` float32, axes ``{"frequency_Hz"}``.
    """

    fs_Hz: float
    band_Hz: tuple[float, float]
    max_frequency_Hz: float = 500.0
    segment_length: int = 4096
    overlap: float = 0.5
    window: str = "hann"
    filter_order: int = 4
    scale: Scale = "dB"

    def __post_init__(self) -> None:
        name = "EnvelopeSpectrum"
        check_fs(name, self.fs_Hz)
        if self.band_Hz is None:
            raise ValueError(f"{name}.band_Hz = None: the envelope needs a (low, high) band to demodulate, in Hz")
        check_band(name, "band_Hz", self.band_Hz, self.fs_Hz)
        if self.band_Hz[0] <= 0 or self.band_Hz[1] >= self.fs_Hz / 2:
            raise ValueError(f"{name}.band_Hz = {self.band_Hz!r} must lie strictly inside (0, {self.fs_Hz / 2:g}) Hz")
        check_range(name, "max_frequency_Hz", self.max_frequency_Hz, 0.0, self.fs_Hz / 2, low_open=True)
        check_positive_int(name, "segment_length", self.segment_length)
        check_range(name, "overlap", self.overlap, 0.0, 1.0, high_open=True)
        check_window(name, self.window, self.segment_length)
        check_positive_int(name, "filter_order", self.filter_order, MAX_FILTER_ORDER)
        check_scale(name, self.scale)

    @classmethod
    def around_harmonic(cls, *, fs_Hz: float, mesh_frequency_Hz: float, harmonic: int = 3,
                        half_width_Hz: float | None = None, **kwargs) -> EnvelopeSpectrum:
        """Band harmonic x fgm +- half_width (default: half a mesh frequency)."""
        check_range("EnvelopeSpectrum", "mesh_frequency_Hz", mesh_frequency_Hz, 0.0, low_open=True)
        check_positive_int("EnvelopeSpectrum", "harmonic", harmonic)
        half = 0.5 * mesh_frequency_Hz if half_width_Hz is None else half_width_Hz
        check_range("EnvelopeSpectrum", "half_width_Hz", half, 0.0, harmonic * mesh_frequency_Hz, low_open=True,
                    high_open=True)
        centre = harmonic * mesh_frequency_Hz
        return cls(fs_Hz=fs_Hz, band_Hz=(centre - half, centre + half), **kwargs)

    def __call__(self, x: np.ndarray) -> Feature:
        x = as_signals(x)
        sos = butter_sos(self.filter_order, self.band_Hz, "bandpass", self.fs_Hz)
        envelope = np.abs(signal.hilbert(signal.sosfiltfilt(sos, x, axis=-1), axis=-1))
        envelope -= envelope.mean(axis=-1, keepdims=True)
        freq, amp = _welch_amplitude(envelope, self.fs_Hz, self.segment_length, self.overlap, self.window)
        keep = crop(freq, (0.0, self.max_frequency_Hz))
        return Feature(to_scale(amp[..., keep], self.scale), {"frequency_Hz": freq[keep]})

"""Short-time Fourier transform: a thin wrapper of ``scipy.signal.ShortTimeFFT``.

The wrapper fixes what a feature needs and ShortTimeFFT leaves open: the
magnitude scaling (``scale_to="magnitude"``, doubled for the one-sided
spectrum so that a sinusoid of amplitude A reads A), only the slices whose
window lies wholly inside the signal (no edge effects, a fixed number of time
points for a given signal length), and the frequency band kept.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import signal

from gear_env.features.base import (
    Feature,
    Scale,
    as_signals,
    check_band,
    check_fs,
    check_positive_int,
    check_scale,
    check_window,
    crop,
    to_scale,
)

__all__ = ["STFT"]


@dataclass(frozen=True, kw_only=True)
class STFT:
    """Magnitude of the short-time Fourier transform.

    Parameters
    ----------
    fs_Hz : float
        Sampling rate [Hz].
    window_length : int
        Window length [samples]; resolution fs / window_length [Hz].
    hop : int
        Samples between successive windows.
    window : str
        A ``scipy.signal.get_window`` name.
    band_Hz : (float, float) or None
        Frequency range kept [Hz] (None: 0 to Nyquist).
    scale : "linear" or "dB"

    Output: ``(*batch, n_freq, n_time)`` float32, axes ``{"frequency_Hz", "time_s"}``
    (time of each window's centre).
    """

    fs_Hz: float
    window_length: int = 512
    hop: int = 64
    window: str = "hann"
    band_Hz: tuple[float, float] | None = None
    scale: Scale = "dB"

    def __post_init__(self) -> None:
        check_fs("STFT", self.fs_Hz)
        check_positive_int("STFT", "window_length", self.window_length)
        check_positive_int("STFT", "hop", self.hop, self.window_length)  # a longer hop skips samples
        check_window("STFT", self.window, self.window_length)
        check_band("STFT", "band_Hz", self.band_Hz, self.fs_Hz)
        check_scale("STFT", self.scale)

    @cached_property
    def transform(self) -> signal.ShortTimeFFT:
        """The underlying ``scipy.signal.ShortTimeFFT``."""
        win = signal.get_window(self.window, self.window_length)
        return signal.ShortTimeFFT(win, hop=self.hop, fs=self.fs_Hz, fft_mode="onesided", scale_to="magnitude")

    def slices(self, n: int) -> tuple[int, int]:
        """First and one-past-last slice index wholly inside a signal of n samples."""
        if n < self.window_length:  # before building the window: it may be absurdly long
            raise ValueError(f"the signal has {n} samples, fewer than STFT.window_length = {self.window_length}")
        sft = self.transform
        return sft.lower_border_end[1], sft.upper_border_begin(n)[1]

    def __call__(self, x: np.ndarray) -> Feature:
        x = as_signals(x)
        p0, p1 = self.slices(x.shape[-1])
        sft = self.transform
        mag = np.abs(sft.stft(x, p0=p0, p1=p1, axis=-1))
        mag[..., 1:, :] *= 2.0  # one-sided: the negative frequencies' half (DC and Nyquist are not doubled)
        if self.window_length % 2 == 0:
            mag[..., -1, :] *= 0.5
        keep = crop(sft.f, self.band_Hz)
        return Feature(to_scale(mag[..., keep, :], self.scale),
                       {"frequency_Hz": sft.f[keep], "time_s": sft.t(x.shape[-1], p0=p0, p1=p1)})

"""Short-time Fourier transform: a thin wrapper of ``scipy.signal.ShortTimeFFT``.

The wrapper fixes what a feature needs and ShortTimeFFT leaves open: the
magnitude scaling (``scale_to="magnitude"``, doubled for the one-sided
spectrum so that a sinusoid of amplitude A reads A), only the slices whose
window lies wholly inside the signal (no edge effects, a fixed number of time
points for a given signal length), and the frequency band kept. The torch
backend computes the same slices (strided windows and a real FFT, float64)
on a torch device, a GPU when one is present.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import signal

from gear_env.features.base import (
    Backend,
    Feature,
    Scale,
    as_signals,
    check_backend,
    check_band,
    check_fs,
    check_positive_int,
    check_scale,
    check_window,
    crop,
    to_scale,
    torch_device,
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
    backend : "numpy" or "torch"
        numpy: ``scipy.signal.ShortTimeFFT``; torch: the same slices on ``device`` (the same map to float64
        rounding).
    device : str or None
        Torch device (default: CUDA when available, else CPU).

    Output: ``(*batch, n_freq, n_time)`` float32, axes ``{"frequency_Hz", "time_s"}``
    (time of each window's centre).
    """

    fs_Hz: float
    window_length: int = 512
    hop: int = 64
    window: str = "hann"
    band_Hz: tuple[float, float] | None = None
    scale: Scale = "dB"
    backend: Backend = "numpy"
    device: str | None = None

    def __post_init__(self) -> None:
        check_fs("STFT", self.fs_Hz)
        check_positive_int("STFT", "window_length", self.window_length)
        check_positive_int("STFT", "hop", self.hop, self.window_length)  # a longer hop skips samples
        check_window("STFT", self.window, self.window_length)
        check_band("STFT", "band_Hz", self.band_Hz, self.fs_Hz)
        check_scale("STFT", self.scale)
        check_backend("STFT", self.backend, self.device)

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
        if self.backend == "torch":
            mag = _torch_stft(x, sft, p0, p1, self.device)
        else:
            mag = np.abs(sft.stft(x, p0=p0, p1=p1, axis=-1))
        mag[..., 1:, :] *= 2.0  # one-sided: the negative frequencies' half (DC and Nyquist are not doubled)
        if self.window_length % 2 == 0:
            mag[..., -1, :] *= 0.5
        keep = crop(sft.f, self.band_Hz)
        return Feature(to_scale(mag[..., keep, :], self.scale),
                       {"frequency_Hz": sft.f[keep], "time_s": sft.t(x.shape[-1], p0=p0, p1=p1)})


def _torch_stft(x: np.ndarray, sft: signal.ShortTimeFFT, p0: int, p1: int, device: str | None) -> np.ndarray:
    """|sft.stft(x, p0=p0, p1=p1)| in torch float64 on ``device``: slice p's window starts at p hop - m_num_mid;
    the phase, which ShortTimeFFT refers to the slice's centre, drops out of the magnitude."""
    import torch

    dev = torch_device(device)
    first = p0 * sft.hop - sft.m_num_mid
    span = (p1 - p0 - 1) * sft.hop + sft.m_num
    flat = x.reshape(-1, x.shape[-1])[:, first: first + span]
    win = torch.as_tensor(np.array(sft.win), dtype=torch.float64, device=dev)  # a copy: sft.win is read-only
    # Chunks of signals bound the memory of the slices: (chunk, slices, m_num) float64, <= 256 MB.
    chunk = max(1, 2**28 // ((p1 - p0) * sft.m_num * 8))
    out = []
    for start in range(0, flat.shape[0], chunk):
        frames = torch.as_tensor(flat[start: start + chunk], dtype=torch.float64, device=dev).unfold(-1, sft.m_num,
                                                                                                    sft.hop)
        out.append(torch.fft.rfft(frames * win, n=sft.mfft, dim=-1).abs().transpose(-1, -2).cpu().numpy())
    return np.concatenate(out).reshape(*x.shape[:-1], *out[0].shape[1:])

"""Angle-domain time-frequency maps: the STFT and the SWVD of the order-tracked signal.

Under a varying speed a mesh harmonic sweeps across a time-frequency map with
the speed, so that load fluctuation and a fault's modulation share the same
picture. Order-tracked first (``order_track``: the vibration resampled at
constant increments of shaft angle), every component locked to the shaft
keeps a fixed order: the mesh harmonics are horizontal lines whatever the
load, and what remains is what a fault (or a load acting through the mesh
stiffness) does to them. The maps here are the time-domain extractors run on
that signal, with the angle sampling rate, ``samples_per_rev`` samples per
revolution, in place of a rate in Hz: frequencies become shaft orders
(cycles per revolution) and times become revolutions.

Both take the shaft's once-per-revolution pulses (a tachometer, or the pulses
``gear_env.features.speed`` estimates from the vibration), use exactly the
first ``revolutions`` whole revolutions so that the output shape does not
depend on the speed, and keep the orders in ``band_orders``; the mesh
harmonics of a Z-tooth gear sit at orders k Z.

References
----------
K. R. Fyfe and E. D. S. Munck, "Analysis of computed order tracking",
Mechanical Systems and Signal Processing 11(2), 187-205, 1997.

F. Chaari, W. Bartelmus, R. Zimroz, T. Fakhfakh and M. Haddar, "Gearbox
vibration signal amplitude and frequency modulation", Shock and Vibration
19(4), 635-652, 2012 (the smoothed pseudo Wigner-Ville distribution of the
time signal).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from gear_env.features.base import Backend, Feature, Scale, check_positive_int
from gear_env.features.order import _check_samples_per_rev, _order_track, _revolutions
from gear_env.features.stft import STFT
from gear_env.features.wigner import WignerVille

__all__ = ["OrderSTFT", "OrderWignerVille"]


def _angle_map(owner: str, inner, x: np.ndarray, fs_Hz: float, tacho_times_s: np.ndarray, samples_per_rev: int,
               revolutions: int) -> Feature:
    """``inner`` (built at ``fs_Hz = samples_per_rev``) on the first ``revolutions`` of the tracked signal."""
    tracked, _ = _order_track(x, fs_Hz, tacho_times_s, samples_per_rev, owner)
    revs = _revolutions(tracked, samples_per_rev, revolutions, owner)
    angle_signal = revs.reshape(*revs.shape[:-2], revolutions * samples_per_rev)
    out = inner(angle_signal)
    frequency, time = out.axes.values()
    return Feature(out.values, {"order": frequency, "revolution": time})


def _inner(owner: str, cls, **params):
    """The time-domain extractor on the angle grid; its errors name this extractor's fields (the fields
    share their names, but for fs_Hz = samples_per_rev and band_Hz = band_orders)."""
    try:
        return cls(**params)
    except ValueError as err:
        message = (str(err).replace(f"{cls.__name__}.", f"{owner}.").replace("band_Hz", "band_orders")
                   .replace("fs_Hz", "samples_per_rev"))
        raise ValueError(f"{message} (on the angle grid: orders, and lengths in angle samples)") from None


@dataclass(frozen=True, kw_only=True)
class OrderSTFT:
    """STFT magnitude of the order-tracked signal: shaft orders against revolutions.

    Parameters
    ----------
    samples_per_rev : int
        Angle samples per revolution, even and >= 8; orders up to
        samples_per_rev / 2.
    revolutions : int
        Whole revolutions used, from the first pulse (the call raises if the
        signal has fewer).
    window_length : int
        Window length [angle samples]; resolution samples_per_rev /
        window_length [orders].
    hop : int
        Angle samples between successive windows.
    window : str
        A ``scipy.signal.get_window`` name.
    band_orders : (float, float) or None
        Orders kept (None: 0 to samples_per_rev / 2).
    scale : "linear" or "dB"
    backend, device : as in ``STFT`` (the order tracking runs on the CPU either way).

    Output: ``(*batch, n_order, n_rev)`` float32, axes ``{"order", "revolution"}``
    (the revolution of each window's centre, from the first pulse).
    """

    samples_per_rev: int = 1024
    revolutions: int = 4
    window_length: int = 512
    hop: int = 128
    window: str = "hann"
    band_orders: tuple[float, float] | None = None
    scale: Scale = "dB"
    backend: Backend = "numpy"
    device: str | None = None

    def __post_init__(self) -> None:
        _check_samples_per_rev("OrderSTFT", self.samples_per_rev)
        check_positive_int("OrderSTFT", "revolutions", self.revolutions)
        check_positive_int("OrderSTFT", "window_length", self.window_length)
        if self.window_length > self.revolutions * self.samples_per_rev:
            raise ValueError(f"OrderSTFT.window_length = {self.window_length!r} exceeds revolutions * "
                             f"samples_per_rev = {self.revolutions * self.samples_per_rev} angle samples")
        self.stft  # noqa: B018 - building it validates the rest

    @cached_property
    def stft(self) -> STFT:
        """The STFT on the angle grid."""
        return _inner("OrderSTFT", STFT, fs_Hz=float(self.samples_per_rev), window_length=self.window_length,
                      hop=self.hop, window=self.window, band_Hz=self.band_orders, scale=self.scale,
                      backend=self.backend, device=self.device)

    def __call__(self, x: np.ndarray, fs_Hz: float, tacho_times_s: np.ndarray) -> Feature:
        """The map of ``x`` (*batch, n) sampled at ``fs_Hz`` [Hz], with the shaft's pulses ``tacho_times_s`` [s]."""
        return _angle_map("OrderSTFT", self.stft, x, fs_Hz, tacho_times_s, self.samples_per_rev,
                          self.revolutions)


@dataclass(frozen=True, kw_only=True)
class OrderWignerVille:
    """(Smoothed pseudo) Wigner-Ville distribution of the order-tracked signal: orders against revolutions.

    Parameters
    ----------
    samples_per_rev, revolutions, band_orders : as in ``OrderSTFT``.
    n_freqs : int
        Order bins over 0 .. samples_per_rev / 2 (even); resolution
        samples_per_rev / (2 n_freqs) [orders].
    hop, lag_window_length, time_window_length, window, scale, backend, device :
        as in ``WignerVille``, with lengths in angle samples.

    Output: ``(*batch, n_order, n_rev)`` float32, axes ``{"order", "revolution"}``.
    """

    samples_per_rev: int = 1024
    revolutions: int = 4
    n_freqs: int = 512
    hop: int = 64
    lag_window_length: int | None = 255
    time_window_length: int | None = 63
    window: str = "hamming"
    band_orders: tuple[float, float] | None = None
    scale: Scale = "linear"
    backend: Backend = "numpy"
    device: str | None = None

    def __post_init__(self) -> None:
        _check_samples_per_rev("OrderWignerVille", self.samples_per_rev)
        check_positive_int("OrderWignerVille", "revolutions", self.revolutions)
        self.wvd  # noqa: B018 - building it validates the rest

    @cached_property
    def wvd(self) -> WignerVille:
        """The Wigner-Ville distribution on the angle grid."""
        return _inner("OrderWignerVille", WignerVille, fs_Hz=float(self.samples_per_rev), n_freqs=self.n_freqs,
                      hop=self.hop, lag_window_length=self.lag_window_length,
                      time_window_length=self.time_window_length, window=self.window, band_Hz=self.band_orders,
                      scale=self.scale, backend=self.backend, device=self.device)

    def __call__(self, x: np.ndarray, fs_Hz: float, tacho_times_s: np.ndarray) -> Feature:
        """The map of ``x`` (*batch, n) sampled at ``fs_Hz`` [Hz], with the shaft's pulses ``tacho_times_s`` [s]."""
        return _angle_map("OrderWignerVille", self.wvd, x, fs_Hz, tacho_times_s, self.samples_per_rev,
                          self.revolutions)


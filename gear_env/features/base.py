"""What every feature extractor shares: the result type and input/parameter checks.

An extractor is a frozen dataclass with keyword-only parameters (validated at
construction, like ``scipy.signal.ShortTimeFFT``) and a ``__call__`` that
takes signals of any leading batch shape with time last and returns a
``Feature``: a float32 array of fixed shape for a given signal length, with
the values of each of its feature axes, so that observations, datasets and
plots agree on what every entry means.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal, get_args

import numpy as np
from scipy import signal

from gear_env.physics.params import check_range

__all__ = [
    "Backend",
    "Feature",
    "Scale",
    "as_signals",
    "butter_sos",
    "check_backend",
    "check_band",
    "check_fs",
    "MAX_BINS",
    "MAX_FILTER_ORDER",
    "check_odd_length",
    "check_positive_int",
    "check_scale",
    "check_window",
    "crop",
    "to_scale",
    "torch_device",
]

Backend = Literal["numpy", "torch"]
"""Where a map is computed: numpy and compiled loops on the CPU, or torch on a device (CUDA when present)."""

Scale = Literal["linear", "dB"]
"""Output scale of magnitude features: linear amplitude, or 20 log10(amplitude) (dB re 1 unit)."""


@dataclass(frozen=True)
class Feature:
    """Values of a feature and its axes.

    Attributes:
        values: float32 array ``(*batch, *shape)``; ``shape`` has one entry per axis.
        axes: the axes of the trailing dimensions, in order: name -> coordinate
            values (e.g. ``{"frequency_Hz": f, "time_s": t}`` for a
            time-frequency map, frequency first as in ``ShortTimeFFT``).
    """

    values: np.ndarray
    axes: dict[str, np.ndarray]

    @property
    def shape(self) -> tuple[int, ...]:
        """The feature's own shape (without the batch dimensions)."""
        return self.values.shape[self.values.ndim - len(self.axes):]

    def extent(self) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) of a 2-D map for ``imshow(origin="lower")``: second axis across."""
        if len(self.axes) != 2:
            raise ValueError(f"extent() needs a 2-D feature; this one has axes {list(self.axes)}")
        rows, cols = self.axes.values()
        return float(cols[0]), float(cols[-1]), float(rows[0]), float(rows[-1])


def butter_sos(order: int, cutoff_Hz: float | tuple[float, float], btype: str, fs_Hz: float) -> np.ndarray:
    """``scipy.signal.butter(order, cutoff_Hz, btype, fs=fs_Hz, output="sos")``, designed once per argument set:
    a design (2 ms, mostly the pole pairing) costs more than filtering a window, and a record's windows reuse a
    few (a kurtogram's bands are a fixed tree; a window's channels share one tachometer)."""
    return _butter_sos(order, cutoff_Hz, btype, fs_Hz).copy()  # a copy: scipy's sosfilt wants a writable one


@lru_cache(maxsize=256)
def _butter_sos(order: int, cutoff_Hz: float | tuple[float, float], btype: str, fs_Hz: float) -> np.ndarray:
    return signal.butter(order, cutoff_Hz, btype=btype, fs=fs_Hz, output="sos")


def as_signals(x: np.ndarray, name: str = "x", min_length: int = 2) -> np.ndarray:
    """Validate signals (any leading shape, time last) and return them as float64."""
    arr = np.asarray(x)
    if arr.ndim == 0 or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise ValueError(f"{name} must be a real array with time on the last axis; got dtype {arr.dtype}, "
                         f"shape {arr.shape}")
    if arr.shape[-1] < min_length:
        raise ValueError(f"{name} has {arr.shape[-1]} samples on its last axis; at least {min_length} are needed")
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


MAX_FILTER_ORDER = 32
"""Butterworth orders above this are numerically useless (the band-passes here use 4) and absurd ones
(1e9) would exhaust memory designing the filter."""

MAX_BINS = 1 << 16
"""The most frequency bins (a WVD's ``n_freqs``) or angle samples per revolution a feature may ask for:
far finer than any window here resolves, and a bound on what one feature allocates per window."""


def check_positive_int(owner: str, name: str, value: int, high: int | None = None) -> None:
    """``value`` must be an integer >= 1 (and <= ``high``, if given: sizes that would exhaust memory)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{owner}.{name} = {value!r} must be a positive integer")
    if high is not None and value > high:
        raise ValueError(f"{owner}.{name} = {value!r} must be an integer 1 .. {high}")


def check_odd_length(owner: str, name: str, value: int) -> None:
    check_positive_int(owner, name, value)
    if value % 2 == 0:
        raise ValueError(f"{owner}.{name} = {value!r} must be odd (a window centred on its middle sample)")


MAX_FS_HZ = 1e9
"""Highest sampling rate a feature takes [Hz], far past any vibration sensor."""


def check_fs(owner: str, fs_Hz: float) -> None:
    check_range(owner, "fs_Hz", fs_Hz, 0.0, MAX_FS_HZ, low_open=True)


def check_band(owner: str, name: str, band: tuple[float, float] | None, fs_Hz: float) -> None:
    """A (low, high) frequency range inside [0, Nyquist]."""
    if band is None:
        return
    if not isinstance(band, tuple) or len(band) != 2:
        raise ValueError(f"{owner}.{name} = {band!r} must be a (low, high) pair in Hz or None")
    nyquist = fs_Hz / 2.0
    check_range(owner, f"{name}[0]", band[0], 0.0, nyquist)
    check_range(owner, f"{name}[1]", band[1], band[0], nyquist, low_open=True)


def crop(freq: np.ndarray, band: tuple[float, float] | None) -> slice:
    """Slice of the frequency bins inside ``band`` (all when None)."""
    if band is None:
        return slice(None)
    lo = int(np.searchsorted(freq, band[0] - 1e-9 * max(1.0, abs(band[0])), side="left"))
    hi = int(np.searchsorted(freq, band[1] + 1e-9 * max(1.0, abs(band[1])), side="right"))
    return slice(lo, max(hi, lo + 1))


def check_window(owner: str, window: str | tuple, length: int) -> None:
    """``window`` must be a ``scipy.signal.get_window`` name, or a (name, parameters...) tuple.

    A bare number is refused: scipy would read it as a Kaiser window's beta.
    """
    named = isinstance(window, str) or (isinstance(window, tuple) and window and isinstance(window[0], str))
    try:  # a short one tells: a window of an absurd length (1e9 samples) would take gigabytes here
        w = signal.get_window(window, min(length, 1024)) if named else None
    except (ValueError, TypeError) as err:
        raise ValueError(f"{owner}.window = {window!r} is not a scipy.signal window: {err}") from None
    if w is None or not np.all(np.isfinite(w)):
        raise ValueError(f"{owner}.window = {window!r} must be a scipy.signal.get_window name such as 'hann', or a "
                         "(name, parameters...) tuple such as ('kaiser', 8.0), giving finite values")


def check_scale(owner: str, scale: str) -> None:
    if scale not in get_args(Scale):
        raise ValueError(f"{owner}.scale = {scale!r} must be one of {get_args(Scale)}")


def to_scale(amplitude: np.ndarray, scale: str) -> np.ndarray:
    """Linear amplitude, or dB re 1 (floored at -300 dB so that zeros stay finite)."""
    if scale == "dB":
        return (20.0 * np.log10(np.maximum(np.abs(amplitude), 1e-15))).astype(np.float32)
    return np.asarray(amplitude, dtype=np.float32)


def check_backend(owner: str, backend: str, device: str | None) -> None:
    """Raise ``ValueError`` unless ``backend`` is a ``Backend`` and ``device`` None or a torch device for it."""
    if backend not in get_args(Backend):
        raise ValueError(f"{owner}.backend = {backend!r} must be one of {get_args(Backend)}")
    if device is not None and not (isinstance(device, str) and re.fullmatch(r"(cpu|cuda|mps|xpu)(:\d+)?", device)):
        raise ValueError(f"{owner}.device = {device!r} must be None or a torch device such as 'cpu', 'cuda' or "
                         "'cuda:1'")
    if device is not None and backend != "torch":
        raise ValueError(f"{owner}.device = {device!r} needs backend = 'torch' (backend = {backend!r} runs on the "
                         "CPU)")


def torch_device(device: str | None = None):
    """The ``torch.device`` torch work runs on (the maps' backends, training): ``device``, or CUDA when present,
    else the CPU."""
    import torch

    return torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))

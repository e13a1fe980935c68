"""Compact observations (any time-frequency map reduced to a small fixed image) and ridges.

``compact`` crops a band (e.g. around chosen mesh harmonics, see
``harmonic_band``), rebins each axis to a fixed number of bins by
overlap-weighted averaging (exact for down- and up-sampling: a bin's value is
the mean of the map over the bin's extent), takes log10, and normalizes each
map to zero mean and unit standard deviation, clipped to +-``clip`` so the
result has the finite bounds an observation space needs.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse

from gear_env.features.base import Feature, check_positive_int, crop
from gear_env.physics.params import check_range

__all__ = ["compact", "harmonic_band", "ridge"]


def harmonic_band(mesh_frequency_Hz: float, harmonics: tuple[float, float]) -> tuple[float, float]:
    """The band from harmonics[0] to harmonics[1] times the mesh frequency [Hz]."""
    check_range("harmonic_band", "mesh_frequency_Hz", mesh_frequency_Hz, 0.0, low_open=True)
    if not isinstance(harmonics, tuple) or len(harmonics) != 2:
        raise ValueError(f"harmonic_band: harmonics = {harmonics!r} must be a (low, high) pair")
    check_range("harmonic_band", "harmonics[0]", harmonics[0], 0.0)
    check_range("harmonic_band", "harmonics[1]", harmonics[1], harmonics[0], low_open=True)
    return harmonics[0] * mesh_frequency_Hz, harmonics[1] * mesh_frequency_Hz


def _edges(centres: np.ndarray) -> np.ndarray:
    """Bin edges around (uniformly or not) spaced centres."""
    if centres.size == 1:
        return np.array([centres[0] - 0.5, centres[0] + 0.5])
    mid = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate([[2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]])


def _rebin_matrix(centres: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(size, len(centres)) averaging weights onto ``size`` equal bins over the same extent, and their centres."""
    edges = _edges(centres)
    new = np.linspace(edges[0], edges[-1], size + 1)
    overlap = np.clip(np.minimum(new[1:, None], edges[None, 1:]) - np.maximum(new[:-1, None], edges[None, :-1]),
                      0.0, None)
    return overlap / overlap.sum(axis=1, keepdims=True), 0.5 * (new[1:] + new[:-1])


def compact(feature: Feature, *, size: tuple[int, ...] = (64, 64), band_Hz: tuple[float, float] | None = None,
            clip: float = 5.0, floor: float = 1e-12) -> Feature:
    """Reduce a linear-scale map (power or magnitude) to a normalized log image of shape ``size``.

    Parameters
    ----------
    feature : Feature
        A 1-D (frequency or order) or 2-D (frequency first) feature on a linear scale.
    size : tuple of int
        Output bins per feature axis.
    band_Hz : (float, float) or None
        Range of the first axis kept (in its own unit) before rebinning.
    clip : float
        Bound of the normalized values (standard deviations).
    floor : float
        Values below ``floor`` x the map's maximum are raised to it before the log.

    Returns
    -------
    Feature
        float32 ``(*batch, *size)`` with mean 0 and standard deviation 1 per map
        (before clipping), axes at the new bin centres.
    """
    names = list(feature.axes)
    if not isinstance(size, tuple) or len(size) != len(names):
        raise ValueError(f"compact: size = {size!r} must have one entry per feature axis {names}")
    for i, s in enumerate(size):
        check_positive_int("compact", f"size[{i}]", s)
    check_range("compact", "clip", clip, 0.0, low_open=True)
    check_range("compact", "floor", floor, 0.0, 1.0, low_open=True, high_open=True)
    values = np.asarray(feature.values, dtype=np.float64)
    nd = len(names)
    axes = {}
    keep = crop(feature.axes[names[0]], band_Hz)
    if band_Hz is not None and feature.axes[names[0]][keep].size == 0:
        raise ValueError(f"compact: band_Hz = {band_Hz!r} holds no bin of the {names[0]} axis")
    values = values[(Ellipsis, keep) + (slice(None),) * (nd - 1)]
    for i, (name, s) in enumerate(zip(names, size, strict=True)):
        coords = feature.axes[name][keep] if i == 0 else feature.axes[name]
        weights, centres = _rebin_matrix(np.asarray(coords, dtype=float), s)
        # A sparse product: each bin sums its few inputs in a fixed order, so a map's result does not
        # depend on the batch around it (a dense BLAS product may block differently per shape).
        moved = np.moveaxis(values, values.ndim - nd + i, 0)
        rebinned = scipy.sparse.csr_matrix(weights) @ moved.reshape(moved.shape[0], -1)
        values = np.moveaxis(rebinned.reshape((s,) + moved.shape[1:]), 0, values.ndim - nd + i)
        axes[name] = centres
    dims = tuple(range(values.ndim - nd, values.ndim))
    top = np.abs(values).max(axis=dims, keepdims=True)
    logs = np.log10(np.maximum(np.abs(values), floor * np.maximum(top, 1e-300)))
    std = logs.std(axis=dims, keepdims=True)
    normal = (logs - logs.mean(axis=dims, keepdims=True)) / np.where(std > 0, std, 1.0)
    return Feature(np.clip(normal, -clip, clip).astype(np.float32), axes)


def ridge(feature: Feature, band_Hz: tuple[float, float]) -> np.ndarray:
    """Frequency of the maximum of a time-frequency map in ``band_Hz`` at each time point [Hz].

    The plain per-time argmax (no continuity constraint): it follows the
    strongest component in the band, whatever it is.
    """
    names = list(feature.axes)
    if names != ["frequency_Hz", "time_s"]:
        raise ValueError(f"ridge: the feature's axes are {names}; a (frequency_Hz, time_s) map is needed")
    freq = feature.axes["frequency_Hz"]
    keep = crop(freq, band_Hz)
    if freq[keep].size == 0:
        raise ValueError(f"ridge: band_Hz = {band_Hz!r} holds no frequency bin")
    return freq[keep][np.argmax(feature.values[..., keep, :], axis=-2)]

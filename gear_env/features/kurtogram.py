"""Fast kurtogram (Antoni 2007) and the envelope order spectrum of its band.

A local fault (a cracked tooth, a spall) hits the gearbox once per revolution
of its shaft and rings a structural resonance for a few milliseconds. In the
raw signal the mesh harmonics and the noise hide those bursts; in a band
around the resonance they stand out, and the band's squared envelope repeats
at the fault's order. The spectral kurtosis (SK) finds that band: the
kurtosis of a band-passed signal is near 0 for Gaussian noise, negative for a
stationary tone, and large for a train of bursts.

The fast kurtogram (Antoni 2007) computes the SK over a tree of bands with a
quasi-analytic filter bank, as Antoni's ``Fast_Kurtogram.m`` does
(filter-bank option, kurtosis of the complex envelope ``'kurt2'`` or of its
magnitude ``'kurt1'``):

1. Level 0 is the signal itself (band [0, fs/2]).
2. Each node of level k is split into a low and a high half by the
   quasi-analytic filters h (band [0, 1/4] of the node's rate) and g (band
   [1/4, 1/2]), each output decimated by 2: level k + 1 has 2^(k+1) bands of
   width fs / 2^(k+2), as complex signals (the filters pass positive
   frequencies only, so each output is the complex envelope of its band).
   The high half lands on negative frequencies after decimation; shifting
   it by half its rate, (-1)^n, brings it back to [0, 1/2] in natural order,
   so that its own children are again its low and high halves.
3. Each node of level k <= levels - 2 is also split into three bands by the
   filters h1, h2, h3 (bands [0, 1/6], [1/6, 1/3], [1/3, 1/2]), decimated by
   3: level k + log2(3) has 3 2^k bands of width fs / (3 2^(k+1)). These fill
   the gaps of the dyadic tree (the 1/3-binary tree of the paper's Fig. 4).
4. The kurtosis of every node is taken after dropping its first 16 samples
   (17 taps of h, minus one): the start-up transient of the filters. A node
   of level k carries a transient of sum_j 16 2^j / 2^k < 16 samples at its
   own rate from all the filters above it, and a 1/3 node (16 + 24) / 3 < 16,
   so 16 samples cover them all.

The map has 2 levels rows, levels 0, 1, log2(3), 2, 1 + log2(3), ...,
levels - 1, levels - 2 + log2(3), levels, and 3 2^levels columns, the finest
bands; a band of a coarser level fills all of its columns, as in Antoni's
figure. The band chosen is the maximum of max(K, 0) (Antoni keeps positive
values only), ties to the lowest frequency, then the coarsest level, as
MATLAB's ``max`` over the columns does.

Kurtosis of a band's complex envelope c (after removing its mean), Antoni's
``'kurt2'``: E|c|^4 / (E|c|^2)^2 - 2, which is 0 for circular complex
Gaussian noise, -1 for a single tone, and about 1 / (duty cycle) for a
sparse train of bursts. Level 0 is real: E x^4 / (E x^2)^2 - 3. The robust
measure, Antoni's ``'kurt1'``: E|c|^2 / (E|c|)^2 - 4/pi (real: - pi/2), the
normalized variance of the envelope; 0 for Gaussian noise.

The envelope order spectrum (``EnvelopeOrderSpectrum``) band-passes each
signal to the chosen band, squares its Hilbert envelope and order-tracks it
(``gear_env.features.order``): a fault that repeats once per k revolutions
of the tracked shaft reads as a line at order 1/k whatever the speed.

References
----------
J. Antoni, "Fast computation of the kurtogram for the detection of transient
faults", Mechanical Systems and Signal Processing 21(1), 108-124, 2007.

J. Antoni, "The spectral kurtosis: a useful tool for characterising
non-stationary signals", Mechanical Systems and Signal Processing 20(2),
282-307, 2006.

J. Antoni and R. B. Randall, "The spectral kurtosis: application to the
vibratory surveillance and diagnostics of rotating machines", Mechanical
Systems and Signal Processing 20(2), 308-331, 2006.

R. B. Randall, *Vibration-based Condition Monitoring*, Wiley, 2011, ch. 5
(envelope analysis, squared envelope).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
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
)
from gear_env.features.order import (
    _check_revolutions,
    _check_samples_per_rev,
    _check_tacho,
    _order_amplitude,
    _order_track,
    _revolutions,
)
from gear_env.physics.params import check_range

__all__ = ["EnvelopeOrderSpectrum", "FastKurtogram", "Kurtogram", "Measure"]

Measure = Literal["kurtosis", "robust"]
"""SK measure: Antoni's 'kurt2' (fourth-order moments of the complex envelope) or 'kurt1' (envelope variance)."""

# --- The quasi-analytic filter bank of Fast_Kurtogram.m --------------------
# Prototype: a 17-tap Hamming low-pass with its -6 dB point at 0.2 cycles per
# sample (fir1(16, 0.4)), i.e. the paper's cut-off 1/8 + epsilon with a
# generous epsilon: "a short filter is just good enough" (Antoni). Shifted
# by 1/8 it passes [0, 1/4] with positive frequencies only.
_TAPS = 17
_PROTOTYPE = signal.firwin(_TAPS, 0.4)
_H = _PROTOTYPE * np.exp(2j * np.pi * np.arange(_TAPS) * 0.125)
# g(n) = (-1)^(n+1) h(15 - n), n = 0..15, as Fast_Kurtogram.m builds it
# (g = h(1 + mod(1 - n, N)) .* (-1).^(1 - n)): h mirrored about a quarter of
# the rate, so its magnitude passes [1/4, 1/2], the paper's h1 up to its
# phase (and h's last tap, which the MATLAB indexing drops).
_G = _H[15 - np.arange(_TAPS - 1)] * (-1.0) ** (np.arange(_TAPS - 1) + 1)
# 1/3 bands: a 25-tap prototype (fir1(24, 0.4 * 2/3)), 2/3 as wide, shifted to
# the centres 1/12, 3/12 and 5/12 of the three bands.
_TAPS3 = 3 * (_TAPS - 1) // 2 + 1
_H1 = signal.firwin(_TAPS3, 0.4 * 2 / 3) * np.exp(2j * np.pi * np.arange(_TAPS3) * 0.25 / 3)
_H3BANDS = (_H1, _H1 * np.exp(2j * np.pi * np.arange(_TAPS3) / 6), _H1 * np.exp(2j * np.pi * np.arange(_TAPS3) / 3))
# Samples dropped before the kurtosis of each output (the MATLAB code's
# a(length(h):end), d(length(g):end); the 1/3 outputs also use length(h)).
_SKIP_LOW, _SKIP_HIGH, _SKIP_THIRD = _TAPS - 1, _TAPS - 2, _TAPS - 1
# Fast_Kurtogram.m refuses levels > log2(n) - 7: the finest bands keep at
# least 128 samples (112 after the transient) to estimate a kurtosis from.
_MIN_SAMPLES_PER_FINEST_BAND = 128
# A band with less power than this fraction of the signal's has kurtosis 0:
# Antoni's "E < eps" made relative, so that it does not depend on the unit.
_EMPTY_BAND = np.finfo(np.float64).eps


MAX_LEVELS = 16
"""The deepest kurtogram: 3 * 2^16 bands, each needing a signal of at least 2^23 samples."""

AUTO_LEVELS = 5
"""``levels = "auto"`` goes this deep where the window allows (else as deep as it allows): 2^5 finest bands,
fs / 64 wide (312 Hz at 20 kHz), as fine as the resonances of the sensor path need; the shipped recipes'
0.25 and 0.5 s windows at 20 kHz allow 5 and 6."""


def _check_levels(owner: str, levels: int | str, auto: bool = False) -> None:
    if auto and isinstance(levels, str):
        if levels != "auto":
            raise ValueError(f"{owner}.levels = {levels!r} must be an integer 1 .. {MAX_LEVELS} or 'auto'")
        return
    check_positive_int(owner, "levels", levels, MAX_LEVELS)


def _resolved_levels(owner: str, levels: int | str, num_samples: int) -> int:
    """``levels``, or for ``"auto"`` the deepest that ``num_samples`` allow, at most ``AUTO_LEVELS``."""
    if levels != "auto":
        return int(levels)
    deepest = int(math.log2(max(num_samples, 1))) - 7
    if deepest < 1:
        raise ValueError(f"the signal has {num_samples} samples, too short for any kurtogram ({owner}.levels = "
                         f"'auto'): one level needs 2**8 = 256")
    return min(AUTO_LEVELS, deepest)


def _check_measure(owner: str, measure: str) -> None:
    if measure not in get_args(Measure):
        raise ValueError(f"{owner}.measure = {measure!r} must be one of {get_args(Measure)}: 'kurtosis' for "
                         "E|c|^4 / (E|c|^2)^2 - 2 (Antoni's kurt2), 'robust' for E|c|^2 / (E|c|)^2 - 4/pi (kurt1)")


def _check_length(owner: str, levels: int, num_samples: int) -> None:
    needed = _MIN_SAMPLES_PER_FINEST_BAND * 2**levels
    if num_samples < needed:
        deepest = int(math.log2(max(num_samples, 1))) - 7
        advice = f"use levels <= {deepest} or a longer signal" if deepest >= 1 else "use a longer signal"
        raise ValueError(f"the signal has {num_samples} samples, too short for {owner}.levels = {levels}: the "
                         f"kurtogram needs at least 2**(levels + 7) = {needed} (128 samples in each of the "
                         f"2**levels finest bands); {advice}")


def _kurtosis(c: np.ndarray, measure: str, power: np.ndarray) -> np.ndarray:
    """SK of each signal along the last axis; ``power`` is the input's mean power (*batch, 1...)."""
    c = c - c.mean(axis=-1, keepdims=True)
    is_complex = np.iscomplexobj(c)
    p = c.real**2 + c.imag**2 if is_complex else c**2
    if measure == "kurtosis":
        energy = p.mean(axis=-1)
        ratio = np.mean(p**2, axis=-1) / np.where(energy > 0, energy, 1.0) ** 2
        # E|c|^4 / (E|c|^2)^2 is 2 for circular complex Gaussian noise, 3 for real.
        k = ratio - (2.0 if is_complex else 3.0)
    else:
        magnitude = np.sqrt(p)
        mean_magnitude = magnitude.mean(axis=-1)
        energy = p.mean(axis=-1)
        ratio = energy / np.where(mean_magnitude > 0, mean_magnitude, 1.0) ** 2
        # Rayleigh envelope: E|c|^2 / (E|c|)^2 = 4 / pi; real |x|: pi / 2.
        # (Fast_Kurtogram.m rounds them to 1.27 and 1.57.)
        k = ratio - (4.0 / np.pi if is_complex else np.pi / 2.0)
    return np.where(energy <= _EMPTY_BAND * power, 0.0, k)


def _filter_decimate(h: np.ndarray, x: np.ndarray, first: int, step: int) -> np.ndarray:
    """``lfilter(h, 1, x, axis=-1)[..., first::step]``, computed only where kept: each kept output is the dot
    product of its last len(h) inputs (zeros before the start) with h reversed. One product over all nodes at
    once; lfilter convolves node by node, which at the deep levels (hundreds of short nodes) cost 5 times more."""
    start = np.zeros((*x.shape[:-1], len(h) - 1), dtype=x.dtype)
    windows = sliding_window_view(np.concatenate([start, x], axis=-1), len(h), axis=-1)
    return windows[..., first::step, :] @ h[::-1]


def _two_band_split(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Low and high halves of each node (along the last axis), decimated by 2."""
    # MATLAB's a(2:2:N): the samples at odd (0-based) indices.
    low = _filter_decimate(_H, nodes, 1, 2)
    high = _filter_decimate(_G, nodes, 1, 2)
    # After decimation the high half sits on negative frequencies; (-1)^n
    # (MATLAB's d .* (-1).^(1:N)') moves it back to [0, 1/2] in order.
    high = high * (-1.0) ** (np.arange(1, high.shape[-1] + 1))
    return low, high


def _three_band_split(nodes: np.ndarray) -> list[np.ndarray]:
    """The three thirds of each node, decimated by 3 (MATLAB's a(3:3:N))."""
    return [_filter_decimate(h, nodes, 2, 3) for h in _H3BANDS]


def _interleave(parts: list[np.ndarray]) -> np.ndarray:
    """(*batch, m) arrays, one per sub-band of each node, in frequency order (*batch, m * len(parts))."""
    return np.stack(parts, axis=-1).reshape(*parts[0].shape[:-1], -1)


def _band_counts(levels: int) -> np.ndarray:
    """Bands in each row: 1, 2, 3, 4, 6, ..., 2^(levels-1), 3 2^(levels-2), 2^levels; the level is log2 of it."""
    counts = [1]
    for k in range(1, levels):
        counts += [2**k, 3 * 2 ** (k - 1)]
    return np.array(counts + [2**levels])


def _kurtogram_map(x: np.ndarray, levels: int, measure: str) -> np.ndarray:
    """SK map (*batch, 2 levels, 3 2^levels) of real signals x (*batch, n), float64."""
    # Every band's kurtosis removes its own mean; removing the signal's first
    # keeps a large offset from costing the filters precision.
    x = x - x.mean(axis=-1, keepdims=True)
    power = np.mean(x**2, axis=-1)
    columns = 3 * 2**levels
    if x.size == 0:  # an empty batch (the filters refuse empty arrays)
        return np.zeros((*x.shape[:-1], 2 * levels, columns))
    rows: list[np.ndarray] = [_kurtosis(x, measure, power)[..., None]]

    # nodes: (*batch, 2^k, n / 2^k), the complex envelopes of level k in
    # frequency order; level 0 is the real signal, one node.
    nodes = x[..., None, :]
    for k in range(levels):
        low, high = _two_band_split(nodes)
        rows.append(_interleave([_kurtosis(low[..., _SKIP_LOW:], measure, power[..., None]),
                                 _kurtosis(high[..., _SKIP_HIGH:], measure, power[..., None])]))
        # The thirds of level k sit at level k + log2(3), between k + 1 and
        # k + 2: inside the tree while k + 2 <= levels.
        if k <= levels - 2:
            rows.append(_interleave([_kurtosis(t[..., _SKIP_THIRD:], measure, power[..., None])
                                     for t in _three_band_split(nodes)]))
        nodes = np.stack([low, high], axis=-2).reshape(*low.shape[:-2], -1, low.shape[-1])
    # Each band spans columns / (its band count) of the finest columns.
    return np.stack([np.repeat(r, columns // r.shape[-1], axis=-1) for r in rows], axis=-2)


@dataclass(frozen=True)
class Kurtogram:
    """A fast kurtogram and its most impulsive band.

    Attributes:
        kurtosis: the SK map, float32 ``(*batch, 2 levels, 3 2^levels)``, axes
            ``{"level": ..., "frequency_Hz": centre of each finest band}``;
            a band fills all the finest columns it spans. Values may be
            negative (a tone: -1); Antoni's figure shows max(K, 0).
        level: ``(*batch,)`` level of the chosen band: k or k - 1 + log2(3).
        centre_Hz: ``(*batch,)`` its centre [Hz].
        bandwidth_Hz: ``(*batch,)`` its width fs / 2^(level + 1) [Hz].
        max_kurtosis: ``(*batch,)`` its SK, clipped at 0 as in the selection.
        band_Hz: ``(*batch, 2)`` its (low, high) edges [Hz]; the first band
            starts at 0, the last ends at fs / 2.
    """

    kurtosis: Feature
    level: np.ndarray
    centre_Hz: np.ndarray
    bandwidth_Hz: np.ndarray
    max_kurtosis: np.ndarray
    band_Hz: np.ndarray


def _fast_kurtogram(x: np.ndarray, fs_Hz: float, levels: int, measure: str, owner: str) -> Kurtogram:
    """Kurtogram of validated float64 signals."""
    _check_length(owner, levels, x.shape[-1])
    k_map = _kurtogram_map(x, levels, measure)
    counts = _band_counts(levels)
    n_rows, n_cols = k_map.shape[-2:]

    # Antoni's max_IJ on max(K, 0): the maximum of each column (first row on
    # ties), then the first column holding the largest of them.
    clipped = np.maximum(k_map, 0.0)
    flat = np.swapaxes(clipped, -1, -2).reshape(*clipped.shape[:-2], n_rows * n_cols)
    best = np.argmax(flat, axis=-1)
    col, row = np.divmod(best, n_rows)
    count = counts[row]
    index = col // (n_cols // count)
    # Edges as fractions of Nyquist, so that the first band starts at 0 and
    # the last ends at fs / 2 exactly (a 1/3 band's width is not a binary
    # fraction).
    nyquist = fs_Hz / 2.0
    low, high = nyquist * index / count, nyquist * (index + 1) / count
    return Kurtogram(
        kurtosis=Feature(k_map.astype(np.float32), {"level": np.log2(counts),
                                                     "frequency_Hz": nyquist * (np.arange(n_cols) + 0.5) / n_cols}),
        level=np.log2(count),
        centre_Hz=(low + high) / 2.0,
        bandwidth_Hz=nyquist / count,
        max_kurtosis=np.take_along_axis(flat, best[..., None], axis=-1)[..., 0],
        band_Hz=np.stack([low, high], axis=-1),
    )


@dataclass(frozen=True, kw_only=True)
class FastKurtogram:
    """Spectral kurtosis over a 1/3-binary tree of bands (Antoni's fast kurtogram).

    The signal is split by Antoni's quasi-analytic filter bank (a 17-tap
    prototype low-pass, decimation by 2 at each level, a 25-tap 3-band split
    for the 1/3 levels; see the module docstring) and the kurtosis of every
    band's complex envelope is returned as a map over (level, frequency),
    with the band of largest kurtosis: where transients (a local fault
    ringing a resonance) stand out most from noise and stationary tones.

    Parameters
    ----------
    levels : int
        Depth of the dyadic tree: the finest bands are fs / 2^(levels + 1)
        wide. A signal needs at least 2^(levels + 7) samples (as in
        ``Fast_Kurtogram.m``).
    measure : "kurtosis" or "robust"
        "kurtosis": E|c|^4 / (E|c|^2)^2 - 2 of the complex envelope c
        (Antoni's 'kurt2'); "robust": E|c|^2 / (E|c|)^2 - 4/pi, the
        normalized envelope variance (Antoni's 'kurt1'), less sensitive to
        rare outliers. Both are 0 for Gaussian noise.

    Call: ``(x, fs_Hz)``, signals ``(*batch, n)`` sampled at ``fs_Hz`` [Hz],
    each analysed on its own. Returns a ``Kurtogram``: the map, float32
    ``(*batch, 2 levels, 3 2^levels)`` with axes ``{"level", "frequency_Hz"}``,
    and the chosen band of each signal.

    Notes
    -----
    For Gaussian white noise a band of N samples reads 0 +- sqrt(4 / N)
    (kurtosis) or +- sqrt(0.151 / N) (robust), except the bands touching 0 Hz
    and Nyquist: there the SK of a real signal is 1 (Antoni 2006), and the
    short filters take part of those bands from across them (measured bias
    +0.09 to +0.19, robust +0.015 to +0.03).

    Where this departs from ``Fast_Kurtogram.m``: the map keeps negative
    values (the selection still uses max(K, 0)); a band is "empty" (K = 0)
    below eps times the signal's power, not below an absolute eps; the
    robust measure subtracts 4/pi and pi/2 rather than 1.27 and 1.57; the
    signal's mean is removed first (each band's kurtosis removes its own).

    References
    ----------
    J. Antoni, "Fast computation of the kurtogram for the detection of
    transient faults", Mechanical Systems and Signal Processing 21(1),
    108-124, 2007; and its MATLAB code ``Fast_Kurtogram.m`` (2005).
    """

    levels: int = 6
    measure: Measure = "kurtosis"

    def __post_init__(self) -> None:
        _check_levels("FastKurtogram", self.levels)
        _check_measure("FastKurtogram", self.measure)

    def __call__(self, x: np.ndarray, fs_Hz: float) -> Kurtogram:
        """Kurtogram of ``x`` (*batch, n) sampled at ``fs_Hz`` [Hz]."""
        x = as_signals(x)
        check_fs("FastKurtogram", fs_Hz)
        return _fast_kurtogram(x, fs_Hz, self.levels, self.measure, "FastKurtogram")


def _squared_envelope(x: np.ndarray, fs_Hz: float, band: tuple[float, float], order: int) -> np.ndarray:
    """|analytic signal|^2 of one signal band-passed (zero-phase Butterworth) to ``band`` [Hz]."""
    low, high = band
    nyquist = fs_Hz / 2.0
    # A band from 0 or up to Nyquist (the kurtogram's edge bands) is a low-
    # or high-pass; the whole range is no filter at all.
    if low > 0.0 and high < nyquist:
        sos = butter_sos(order, (low, high), "bandpass", fs_Hz)
    elif high < nyquist:
        sos = butter_sos(order, high, "lowpass", fs_Hz)
    elif low > 0.0:
        sos = butter_sos(order, low, "highpass", fs_Hz)
    else:
        sos = None
    if sos is not None:
        x = signal.sosfiltfilt(sos, x)
    analytic = signal.hilbert(x)
    return analytic.real**2 + analytic.imag**2


@dataclass(frozen=True, kw_only=True)
class EnvelopeOrderSpectrum:
    """Order spectrum of the squared envelope of the most impulsive band.

    For each signal: the band is chosen by the fast kurtogram of that signal
    (``FastKurtogram`` with ``measure="kurtosis"``, or ``band_Hz`` when given), the signal is band-passed
    to it (zero-phase Butterworth), its squared Hilbert envelope is
    order-tracked to the shaft angle (``order_track``), the angle-domain
    mean removed, and the Hann amplitude spectrum over the whole revolutions
    (or the first ``revolutions``) returned up to ``max_order``, scaled as
    ``OrderSpectrum``. A carrier of amplitude A in the band, modulated as
    1 + m cos(2 pi o theta) (theta in revolutions), reads 2 m A^2 at order o
    (and m^2 A^2 / 2 at 2 o) when o falls on a bin.

    Each signal gets its own band, since each may ring its own resonance;
    the output shape does not depend on the band: ``(*batch, n_order)`` for
    n_rev whole revolutions between the pulses (resolution 1 / n_rev).
    ``bands`` returns the band used for each signal.

    Parameters
    ----------
    samples_per_rev : int
        Angle-domain samples per revolution, even and >= 8; the envelope's
        orders up to samples_per_rev / 2 are represented.
    max_order : float or None
        Highest order kept [cycles/rev], in (0, samples_per_rev / 2]
        (None: samples_per_rev / 2).
    revolutions : int or None
        Use exactly the first ``revolutions`` revolutions (the call raises if
        the signal has fewer); None: all of them.
    band_Hz : (float, float) or None
        Demodulation band [Hz], 0 <= low < high <= Nyquist, the same for all
        signals; None: each signal's kurtogram band.
    levels : int or "auto"
        Depth of the kurtogram (see ``FastKurtogram``); the signal needs at
        least 2^(levels + 7) samples. ``"auto"``: as deep as each signal's
        length allows, at most ``AUTO_LEVELS`` (5), so one block serves any
        rate and window. Unused with ``band_Hz``.
    filter_order : int
        Butterworth order of each band edge (applied forward and backward).
    scale : "linear" or "dB"
        Amplitude [signal unit^2] or 20 log10 of it.

    Output: ``(*batch, n_order)`` float32, axes ``{"order"}`` [cycles/rev].

    Notes
    -----
    The band-pass is a full-rate Butterworth, not the kurtogram's own
    decimated filter bank (whose complex envelope Antoni demodulates in
    ``Fast_Kurtogram.m``): zero-phase, it keeps the envelope aligned with the
    tachometer pulses, and a given ``band_Hz`` goes through the same path.
    """

    samples_per_rev: int = 256
    max_order: float | None = None
    revolutions: int | None = None
    band_Hz: tuple[float, float] | None = None
    levels: int | Literal["auto"] = 6
    filter_order: int = 4
    scale: Scale = "linear"

    def __post_init__(self) -> None:
        name = "EnvelopeOrderSpectrum"
        _check_samples_per_rev(name, self.samples_per_rev)
        if self.max_order is not None:
            check_range(name, "max_order", self.max_order, 0.0, self.samples_per_rev / 2, low_open=True)
        _check_revolutions(name, self.revolutions)
        if self.band_Hz is not None:
            if not isinstance(self.band_Hz, tuple) or len(self.band_Hz) != 2:
                raise ValueError(f"{name}.band_Hz = {self.band_Hz!r} must be a (low, high) pair in Hz or None "
                                 "(None: the fast kurtogram's band of each signal)")
            check_range(name, "band_Hz[0]", self.band_Hz[0], 0.0)
            check_range(name, "band_Hz[1]", self.band_Hz[1], self.band_Hz[0], low_open=True)
        _check_levels(name, self.levels, auto=True)
        check_positive_int(name, "filter_order", self.filter_order, MAX_FILTER_ORDER)
        check_scale(name, self.scale)

    def _validated(self, x: np.ndarray, fs_Hz: float, tacho_times_s: np.ndarray | None) -> np.ndarray:
        name = "EnvelopeOrderSpectrum"
        x = as_signals(x)
        check_fs(name, fs_Hz)
        check_band(name, "band_Hz", self.band_Hz, fs_Hz)
        if self.band_Hz is None:
            _check_length(name, _resolved_levels(name, self.levels, x.shape[-1]), x.shape[-1])
        if tacho_times_s is not None:
            # Before the kurtogram's work, not after it inside order tracking.
            _check_tacho(tacho_times_s, x.shape[-1], fs_Hz)
        return x

    def _bands(self, x: np.ndarray, fs_Hz: float) -> np.ndarray:
        if self.band_Hz is not None:
            return np.broadcast_to(np.array(self.band_Hz, dtype=np.float64), (*x.shape[:-1], 2))
        levels = _resolved_levels("EnvelopeOrderSpectrum", self.levels, x.shape[-1])
        return _fast_kurtogram(x, fs_Hz, levels, "kurtosis", "EnvelopeOrderSpectrum").band_Hz

    def bands(self, x: np.ndarray, fs_Hz: float) -> np.ndarray:
        """(*batch, 2): the (low, high) band [Hz] each signal of ``x`` is demodulated in."""
        x = self._validated(x, fs_Hz, None)
        return self._bands(x, fs_Hz)

    def __call__(self, x: np.ndarray, fs_Hz: float, tacho_times_s: np.ndarray) -> Feature:
        """Envelope order spectrum of ``x`` (*batch, n) at ``fs_Hz`` [Hz], pulses ``tacho_times_s`` [s]."""
        name = "EnvelopeOrderSpectrum"
        x = self._validated(x, fs_Hz, tacho_times_s)
        # The revolutions used, checked against the pulses before any work.
        pulses = np.asarray(tacho_times_s).size
        _revolutions(np.empty((0, (pulses - 1) * self.samples_per_rev)), self.samples_per_rev, self.revolutions, name)
        bands = self._bands(x, fs_Hz)
        batch = x.shape[:-1]
        # The envelopes one signal at a time (each has its own band, so its own filter), then order-tracked
        # together (they share the pulses); a batch gives every signal the same bits as a call alone (tested).
        envelopes = np.reshape([_squared_envelope(x[i], fs_Hz, tuple(bands[i]), self.filter_order)
                                for i in np.ndindex(batch)], x.shape)
        tracked, _ = _order_track(envelopes, fs_Hz, tacho_times_s, self.samples_per_rev, name)
        angle_signals = _revolutions(tracked, self.samples_per_rev, self.revolutions, name).reshape(*batch, -1)
        # The envelope's mean over the angle, not over time: under a varying speed they differ, and the mean
        # would leak into the lowest orders through the window.
        angle_signals = angle_signals - angle_signals.mean(axis=-1, keepdims=True)
        return _order_amplitude(angle_signals, self.samples_per_rev, self.max_order, self.scale)

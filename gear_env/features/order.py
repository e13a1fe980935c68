"""Angle-domain features: computed order tracking, order spectrum, time-synchronous average.

Under varying speed a gear's mesh and its faults keep their place in shaft
angle, not in time: a tooth meshes Z1 times per pinion revolution whatever
the speed, so a time spectrum smears each mesh harmonic over the speed range.
Computed order tracking (Fyfe & Munck 1997) resamples the vibration at
constant increments of shaft angle, where those components are periodic
again:

1. The shaft angle theta(t) [rev] is interpolated through the
   once-per-revolution pulses (pulse k at k revolutions) by a monotone cubic.
2. The vibration is low-passed (zero-phase Butterworth) so that nothing above
   the angular Nyquist limit at the lowest speed folds back into the
   resampled signal.
3. The filtered signal is interpolated (cubic spline) at the times where
   theta = j / samples_per_rev, from the first to the last pulse.

In the angle domain an order (cycles per revolution) has a fixed place: the
``OrderSpectrum`` reads the mesh order Z1 as one sharp line. The
time-synchronous average (TSA, McFadden 1987) averages the angle-domain
signal over revolutions: what is synchronous with the shaft (mesh, a local
tooth fault) stays, the rest (other shafts, noise) averages out, as 1/sqrt(N)
over N revolutions for noise. Removing the mesh harmonics from the TSA leaves
the residual signal, where a local tooth fault shows as a burst at the
faulty tooth's angle.

Why not PCHIP for theta(t): its slopes, weighted harmonic means of the
adjacent secants, lose accuracy where the speed changes. Under a speed of
20 +- 5 rev/s fluctuating at 2 Hz its angle error reaches 5e-3 rev, 0.6 rad
of phase at order 20; the not-a-knot cubic spline through the pulses
(fourth-order accurate) stays within 5e-4 rev. The spline's slopes are
limited as in Hyman (1983) to keep theta(t) monotone; the limit only acts
where the speed changes by a large factor within a revolution.

References
----------
K. R. Fyfe and E. D. S. Munck, "Analysis of computed order tracking",
Mechanical Systems and Signal Processing 11(2), 187-205, 1997.

P. D. McFadden, "A revised model for the extraction of periodic waveforms by
time domain averaging", Mechanical Systems and Signal Processing 1(1),
83-95, 1987.

F. N. Fritsch and R. E. Carlson, "Monotone piecewise cubic interpolation",
SIAM Journal on Numerical Analysis 17(2), 238-246, 1980.

J. M. Hyman, "Accurate monotonicity preserving cubic interpolation",
SIAM Journal on Scientific and Statistical Computing 4(4), 645-654, 1983.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal
from scipy.interpolate import CubicHermiteSpline, CubicSpline, make_interp_spline

from gear_env.features.base import (
    MAX_BINS,
    Feature,
    Scale,
    as_signals,
    butter_sos,
    check_fs,
    check_positive_int,
    check_scale,
    crop,
    to_scale,
)
from gear_env.physics.params import check_range

__all__ = ["OrderSpectrum", "SynchronousAverage", "order_track"]

_FILTER_ORDER = 8
_CUTOFF_FRACTION = 0.8
_MAX_CUTOFF_FRACTION_OF_FS = 0.45


def _check_samples_per_rev(owner: str, value: int) -> None:
    check_positive_int(owner, "samples_per_rev", value, MAX_BINS)
    if value < 8 or value % 2:
        raise ValueError(f"{owner}.samples_per_rev = {value!r} must be an even integer >= 8")


def _check_revolutions(owner: str, value: int | None) -> None:
    if value is not None:
        check_positive_int(owner, "revolutions", value)


def _check_tacho(tacho_times_s: np.ndarray, num_samples: int, fs_Hz: float) -> np.ndarray:
    tacho = np.asarray(tacho_times_s)
    if tacho.ndim != 1 or not (np.issubdtype(tacho.dtype, np.floating) or np.issubdtype(tacho.dtype, np.integer)):
        raise ValueError(f"tacho_times_s must be a 1-D real array of pulse times [s]; got dtype {tacho.dtype}, "
                         f"shape {tacho.shape}")
    tacho = tacho.astype(np.float64)
    if tacho.size < 3:
        raise ValueError(f"tacho_times_s has {tacho.size} pulses; at least 3 (two revolutions) are needed")
    if not np.all(np.isfinite(tacho)):
        raise ValueError("tacho_times_s contains NaN or inf")
    if np.any(np.diff(tacho) <= 0):
        raise ValueError("tacho_times_s must be strictly increasing")
    end = (num_samples - 1) / fs_Hz
    # A pulse computed at the last sample time may exceed it by roundoff.
    slack = 1e-6 / fs_Hz
    if tacho[0] < -slack or tacho[-1] > end + slack:
        raise ValueError(f"tacho_times_s spans [{tacho[0]:g}, {tacho[-1]:g}] s, outside the signal's "
                         f"[0, {end:g}] s")
    return tacho


def _shaft_angle(tacho: np.ndarray) -> CubicHermiteSpline:
    """theta(t) [rev]: monotone cubic through (tacho[k], k)."""
    revs = np.arange(tacho.size, dtype=np.float64)
    slope = CubicSpline(tacho, revs)(tacho, 1)
    secant = 1.0 / np.diff(tacho)
    # Hyman's limit 0 <= slope <= 3 min(adjacent secants) is sufficient for a
    # monotone cubic Hermite piece (Fritsch & Carlson 1980).
    bound = 3.0 * np.minimum(np.r_[secant[0], secant], np.r_[secant, secant[-1]])
    return CubicHermiteSpline(tacho, revs, np.clip(slope, 0.0, bound))


def _angle_times(theta: CubicHermiteSpline, tacho: np.ndarray, fs_Hz: float, num_samples: int,
                 angle: np.ndarray) -> np.ndarray:
    """Times [s] at which theta(t) = angle (angle in [0, len(tacho) - 1))."""
    t = np.arange(num_samples) / fs_Hz
    grid = np.r_[tacho[0], t[(t > tacho[0]) & (t < tacho[-1])], tacho[-1]]
    times = np.interp(angle, theta(grid), grid)
    # Inverting between samples is off by ~theta'' dt^2 / 8 (more at low
    # sampling rates); from that guess two Newton steps reach roundoff.
    for _ in range(2):
        rate = theta(times, 1)
        moving = rate > 0
        times[moving] -= (theta(times[moving]) - angle[moving]) / rate[moving]
    return times


def _order_track(x: np.ndarray, fs_Hz: float, tacho_times_s: np.ndarray, samples_per_rev: int,
                 owner: str) -> tuple[np.ndarray, np.ndarray]:
    """Validate the inputs and return (float64 angle-domain signals, angle [rev])."""
    x = as_signals(x)
    check_fs(owner, fs_Hz)
    n = x.shape[-1]
    tacho = _check_tacho(tacho_times_s, n, fs_Hz)

    # The angular sampling rate in time, samples_per_rev * f, is lowest at the
    # lowest speed; the slowest revolution's mean speed stands for it, and the
    # 0.8 margin covers the speed dipping lower inside that revolution.
    f_min = 1.0 / np.max(np.diff(tacho))
    cutoff_Hz = _CUTOFF_FRACTION * (samples_per_rev / 2) * f_min
    if cutoff_Hz < _MAX_CUTOFF_FRACTION_OF_FS * fs_Hz:
        sos = butter_sos(_FILTER_ORDER, cutoff_Hz, "lowpass", fs_Hz)
        x = signal.sosfiltfilt(sos, x, axis=-1)

    angle = np.arange((tacho.size - 1) * samples_per_rev) / samples_per_rev
    times = _angle_times(_shaft_angle(tacho), tacho, fs_Hz, n, angle)
    # A B-spline (not-a-knot, like CubicSpline) holds one coefficient per
    # sample, a quarter of CubicSpline's piecewise-polynomial form.
    return make_interp_spline(np.arange(n) / fs_Hz, x, k=3, axis=-1)(times), angle


def order_track(x: np.ndarray, fs_Hz: float, tacho_times_s: np.ndarray, *, samples_per_rev: int = 256) -> Feature:
    """Resample signals at constant shaft-angle increments (computed order tracking).

    Parameters
    ----------
    x : array_like, shape (*batch, n)
        Signals sampled at ``fs_Hz``, time on the last axis [signal unit].
    fs_Hz : float
        Sampling rate [Hz].
    tacho_times_s : array_like, shape (n_pulses,)
        Times [s] at which the shaft completes a revolution, shared by the
        batch: strictly increasing, at least 3, inside [0, (n - 1) / fs_Hz].
    samples_per_rev : int
        Angle-domain samples per revolution, even and >= 8; orders up to
        samples_per_rev / 2 are represented.

    Returns
    -------
    Feature
        ``values`` float32 ``(*batch, (n_pulses - 1) * samples_per_rev)``,
        axes ``{"angle_rev": angle from the first pulse [rev]}``: whole
        revolutions, from the first pulse up to (not including) the last.

    Raises
    ------
    ValueError
        If a parameter or input is invalid; the message names it.

    Notes
    -----
    theta(t) is the not-a-knot cubic spline through the pulses with slopes
    limited to keep it monotone (see the module docstring); the filtered
    signal is interpolated at the angle times by a not-a-knot cubic spline.
    The anti-alias low-pass cuts at 0.8 (samples_per_rev / 2) f_min [Hz],
    f_min = 1 / max(diff(tacho_times_s)) the lowest shaft speed [rev/s]
    (Butterworth of order 8, zero-phase), and is skipped when that cutoff is
    at or above 0.45 fs_Hz. At a speed f the cutoff lies at order
    0.8 (samples_per_rev / 2) f_min / f, so where the speed varies the
    highest orders are attenuated at the highest speeds.
    """
    _check_samples_per_rev("order_track", samples_per_rev)
    values, angle = _order_track(x, fs_Hz, tacho_times_s, samples_per_rev, "order_track")
    return Feature(values.astype(np.float32), {"angle_rev": angle})


def _revolutions(tracked: np.ndarray, samples_per_rev: int, revolutions: int | None, owner: str) -> np.ndarray:
    """Angle-domain signals as (*batch, n_rev, samples_per_rev), the first ``revolutions`` if set."""
    available = tracked.shape[-1] // samples_per_rev
    if revolutions is not None and revolutions > available:
        raise ValueError(f"{owner}.revolutions = {revolutions!r} exceeds the {available} whole revolutions "
                         f"between the tacho pulses")
    n_rev = available if revolutions is None else revolutions
    return tracked[..., : n_rev * samples_per_rev].reshape(*tracked.shape[:-1], n_rev, samples_per_rev)


def _order_amplitude(angle_signal: np.ndarray, samples_per_rev: int, max_order: float | None,
                     scale: str) -> Feature:
    """Hann amplitude spectrum over the last axis of angle-domain signals, in orders up to ``max_order``:
    a component A cos(2 pi k theta) on a bin reads A."""
    n = angle_signal.shape[-1]
    window = signal.get_window("hann", n)
    amplitude = np.abs(np.fft.rfft(angle_signal * window, axis=-1)) * (2.0 / window.sum())
    amplitude[..., 0] /= 2.0
    if n % 2 == 0:
        amplitude[..., -1] /= 2.0
    orders = np.fft.rfftfreq(n, d=1.0 / samples_per_rev)
    keep = crop(orders, None if max_order is None else (0.0, max_order))
    return Feature(to_scale(amplitude[..., keep], scale), {"order": orders[keep]})


@dataclass(frozen=True, kw_only=True)
class OrderSpectrum:
    """Amplitude spectrum over shaft angle: orders [cycles/rev] instead of Hz.

    The signals are order-tracked (``order_track``), Hann-windowed over all
    the whole revolutions between the pulses (or the first ``revolutions``)
    and Fourier-transformed. A component of amplitude A at a constant order
    reads A at its peak when the order falls on a bin (amplitude
    2 |rfft(x w)| / sum(w); DC and the Nyquist bin, which have no mirror
    image, are not doubled); between bins Hann's scalloping loss applies
    (up to 15 %).

    The resolution is 1 / n_rev orders for n_rev revolutions, so the output
    length depends on the number of pulses unless ``revolutions`` fixes it;
    integer orders fall on bins.

    Parameters
    ----------
    samples_per_rev : int
        Angle-domain samples per revolution, even and >= 8.
    max_order : float or None
        Highest order kept [cycles/rev], in (0, samples_per_rev / 2]
        (None: samples_per_rev / 2).
    revolutions : int or None
        Use exactly the first ``revolutions`` revolutions (the call raises if
        the signal has fewer); None: all of them.
    scale : "linear" or "dB"
        Amplitude [signal unit] or 20 log10 of it.

    Output: ``(*batch, n_order)`` float32, axes ``{"order"}`` [cycles/rev].
    """

    samples_per_rev: int = 256
    max_order: float | None = None
    revolutions: int | None = None
    scale: Scale = "linear"

    def __post_init__(self) -> None:
        name = "OrderSpectrum"
        _check_samples_per_rev(name, self.samples_per_rev)
        if self.max_order is not None:
            check_range(name, "max_order", self.max_order, 0.0, self.samples_per_rev / 2, low_open=True)
        _check_revolutions(name, self.revolutions)
        check_scale(name, self.scale)

    def __call__(self, x: np.ndarray, fs_Hz: float, tacho_times_s: np.ndarray) -> Feature:
        """Order spectrum of ``x`` (*batch, n) sampled at ``fs_Hz`` [Hz], with the pulses ``tacho_times_s`` [s]."""
        tracked, _ = _order_track(x, fs_Hz, tacho_times_s, self.samples_per_rev, "OrderSpectrum")
        revs = _revolutions(tracked, self.samples_per_rev, self.revolutions, "OrderSpectrum")
        return _order_amplitude(revs.reshape(*revs.shape[:-2], -1), self.samples_per_rev, self.max_order,
                                self.scale)


@dataclass(frozen=True, kw_only=True)
class SynchronousAverage:
    """Time-synchronous average (TSA) over shaft revolutions, or its residual.

    The signals are order-tracked (``order_track``), cut into whole
    revolutions and averaged over them: components synchronous with the shaft
    stay, the others average out (noise as 1/sqrt(n_rev)). With ``residual``
    the mesh harmonics, orders k * mesh_order for k >= 0 (the mean included),
    are removed from the average, leaving what differs from tooth to tooth,
    such as a local tooth fault.

    Parameters
    ----------
    samples_per_rev : int
        Angle-domain samples per revolution, even and >= 8.
    residual : bool
        Remove the mesh harmonics (needs ``mesh_order``).
    mesh_order : int or None
        Teeth on the tracked shaft's gear (Z1 for the pinion shaft), a
        positive integer below samples_per_rev / 2; only with ``residual``.
    revolutions : int or None
        Average exactly the first ``revolutions`` revolutions (the call raises
        if the signal has fewer); None: all of them.

    Output: ``(*batch, samples_per_rev)`` float32, axes
    ``{"angle_rev": j / samples_per_rev}`` [rev from the pulse].
    """

    samples_per_rev: int = 256
    residual: bool = False
    mesh_order: int | None = None
    revolutions: int | None = None

    def __post_init__(self) -> None:
        name = "SynchronousAverage"
        _check_samples_per_rev(name, self.samples_per_rev)
        if not isinstance(self.residual, bool):
            raise ValueError(f"{name}.residual = {self.residual!r} must be True or False")
        if self.residual and self.mesh_order is None:
            raise ValueError(f"{name}.mesh_order is required with residual=True (the tooth count, e.g. Z1)")
        if not self.residual and self.mesh_order is not None:
            raise ValueError(f"{name}.mesh_order = {self.mesh_order!r} is only used with residual=True")
        if self.mesh_order is not None:
            check_positive_int(name, "mesh_order", self.mesh_order)
            if self.mesh_order >= self.samples_per_rev / 2:
                raise ValueError(f"{name}.mesh_order = {self.mesh_order!r} must be below samples_per_rev / 2 = "
                                 f"{self.samples_per_rev // 2}")
        _check_revolutions(name, self.revolutions)

    def __call__(self, x: np.ndarray, fs_Hz: float, tacho_times_s: np.ndarray) -> Feature:
        """TSA of ``x`` (*batch, n) sampled at ``fs_Hz`` [Hz], with the pulses ``tacho_times_s`` [s]."""
        tracked, _ = _order_track(x, fs_Hz, tacho_times_s, self.samples_per_rev, "SynchronousAverage")
        average = _revolutions(tracked, self.samples_per_rev, self.revolutions, "SynchronousAverage").mean(axis=-2)
        if self.residual:
            # One revolution long, so rfft bin k is order k.
            spectrum = np.fft.rfft(average, axis=-1)
            spectrum[..., :: self.mesh_order] = 0.0
            average = np.fft.irfft(spectrum, n=self.samples_per_rev, axis=-1)
        angle = np.arange(self.samples_per_rev) / self.samples_per_rev
        return Feature(average.astype(np.float32), {"angle_rev": angle})

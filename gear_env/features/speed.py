"""Instantaneous shaft speed from the vibration alone, without a tachometer: one channel, or several of one
gearbox fused (their whitened, compressed spectrograms averaged before the harmonic sum).

A pinion with Z teeth meshes Z times per revolution, so its mesh vibration
has lines at the orders Z, 2Z, 3Z, ...: at a shaft speed f [rev/s], at
k Z f [Hz]. ``estimate_speed`` reads f(t) from where those lines are, all of
them at once, in two passes of one tracker (a multi-order tracking in the
spirit of Leclère, André & Antoni 2016, refined in the angle domain as in the
iterative order tracking of Bonnardot et al. 2005):

1. Time domain. A short-time Fourier transform (Hann frames of eight periods
   of the lowest mesh frequency rounded up to a power of 2, 25.6 ms at 20 kHz
   for 1000 rpm and 20 teeth, a hop of an eighth of a frame, zero-padded
   fourfold) is whitened twice: by the median over one mesh spacing of its
   mean spectrum (a coloured background, the structure's resonances) and by
   each frame's median (broadband bursts, such as those a load step
   excites); then log(1 + .) compresses it, so that one harmonic that a
   resonance amplifies does not outvote the others. Each candidate shaft
   frequency in the stated range scores the harmonic sum
   ``sum_k w_k P(k Z f)`` (spectrum interpolated between bins) and a
   Viterbi path through the scores with a cost per unit of relative change
   (speed is continuous, yet may drop fast) is the track, read between the
   candidates at the vertex of the parabola through its score and its
   neighbours'. The sum runs over
   every harmonic below 0.45 fs, first with equal weights, then with each
   harmonic's contrast along the first track (its mean log power over that
   half-way to the next harmonic, minus 1), so that harmonics lost in noise
   stop blurring the sum.
2. Angle domain. The signal is resampled at constant increments of the
   angle that the first track integrates to (computed order tracking, cubic
   spline), where the harmonics are nearly stationary lines instead of
   chirps, and the same tracker reads the ratio of the true to the tracked
   speed within +-1/(2 K) (K harmonics: beyond it harmonic K would pass for
   K + 1). The product is the estimate.

After each pass the track goes through the estimate's low-pass (below).

Why not the phase of the mesh harmonics (Bonnardot et al. 2005, Combet &
Gelman 2007)? Demodulating every usable harmonic about the track, combining
their phase rates with minimum-variance weights, was tried as a third pass on
21 simulated signals (sawtooth, random and digging loads at 10 dB SNR, the
clean gearbox and the realistic task): it raised the median error against the
band-limited reference from 0.18 % to 0.37-0.43 % (demodulating in B or 2 B)
and left 5-7 of them within 0.2 % instead of 11.
A harmonic's phase also carries the structure's: the transfer function delays
each harmonic by its group delay (about 1 / (2 pi zeta f_r) at a resonance
f_r of damping ratio zeta: 1.5 ms at 2 kHz and zeta = 0.05), and one that
sweeps through a resonance gains its phase swing of half a cycle; the speed's
content above the bandwidth swings the phase of the high harmonics by radians
where a demodulator of that bandwidth is far from linear. Where the lines lie
in frequency suffers from neither.

Bandwidth and reference
-----------------------
Every low-pass here is one zero-phase Butterworth filter, order 4 run forwards
and backwards (``scipy.signal.sosfiltfilt``): gain 1/2 (-6 dB) at the
bandwidth B, above 0.99 up to 0.56 B, below 1e-2 from 1.77 B. The estimate can
only follow what lies inside B: the speed's faster parts (the drop of a
sawtooth load, which the quasi-static motor model makes instantaneous, a load
fluctuating faster than B) are no part of what it claims, so the reference to
compare it with is ``band_limited(speed_rpm, fs_Hz, B)``, the true speed
through the same filter. The default B is half the lowest shaft frequency of
the range: run-out, pitch errors and local tooth faults modulate the mesh once
per revolution of either wheel, at whole and (for a 1:2 stage) half shaft
orders, which are angle, not speed, and which a wider band would read as speed
fluctuations.

References
----------
Q. Leclère, H. André and J. Antoni, "A multi-order probabilistic approach for
Instantaneous Angular Speed tracking debriefing of the CMMNO'14 diagnosis
contest", Mechanical Systems and Signal Processing 81, 375-386, 2016.

H. Bonnardot, M. El Badaoui, R. B. Randall, J. Danière and F. Guillet, "Use
of the acceleration signal of a gearbox in order to perform angular
resampling (with limited speed fluctuation)", Mechanical Systems and Signal
Processing 19(4), 766-785, 2005.

F. Combet and L. Gelman, "An automated methodology for performing time
synchronous averaging of a gearbox signal without speed sensor", Mechanical
Systems and Signal Processing 21(6), 2590-2606, 2007.

G. D. Forney, "The Viterbi algorithm", Proceedings of the IEEE 61(3),
268-278, 1973.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage, signal
from scipy.interpolate import make_interp_spline

from gear_env.features.base import as_signals, butter_sos, check_fs, check_positive_int
from gear_env.physics.params import check_range

__all__ = ["MIN_CONTRAST", "MIN_REVOLUTIONS", "STRONG_CONTRAST", "SpeedEstimate", "band_limited", "estimate_speed"]

MIN_REVOLUTIONS = 4
"""Revolutions at the lowest speed of the range that a signal must hold, or 24 / mesh_order where that is
more: two STFT frames of the tracker, which span 8-16 mesh periods each, and their hops."""

MIN_CONTRAST = 1.75
"""Contrast that at least one mesh harmonic must reach along the track.

The track follows the peaks of whatever it is given, so pure white noise reaches 0.6-1.5 (0.2-2 s, 40
draws); simulated gearboxes at 10 dB SNR reach 2 to 54, but for the clean gearbox under the 15 Hz sawtooth
(1.8), whose mesh lines the signal barely holds: a contrast below about 3 is a weak track."""

STRONG_CONTRAST = 3.0
"""Contrast that at least two mesh harmonics must reach along the track for it not to be weak
(``SpeedEstimate.weak``).

A single harmonic at 10 dB SNR reaches 3.2 and leaves the others below 0.5; eight of amplitudes 1 / k give a
best of 7.7-18 and a second best of 6.4-13 (``tests/test_speed.py``'s signals). On 72 realistic
draws of ``benchmarks/speed.py`` (seeds 2024 and 7), every track whose second-best harmonic stayed below 3
(12 of them, and the clean gearbox under the 15 Hz sawtooth) erred by 0.7-9.5 %, while 43 of the 59 others
(one more was refused) were within 0.2 % (docs/features.md, "Speed without a tachometer")."""

_TOP_FRACTION_OF_FS = 0.45  # harmonics above this fraction of fs lie near the anti-alias filter's edge
_FRAME_MESH_PERIODS = 8  # STFT frame: 8 periods of the lowest mesh frequency
_TRACK_COST = 60.0  # Viterbi cost of a relative change of 1 (0.6 per 1 %), in standard deviations of the score
_FILTER_ORDER = 4


@dataclass(frozen=True)
class SpeedEstimate:
    """The pinion shaft's speed read from the vibration.

    Attributes:
        time_s: (n,) the signal's sample times [s], from 0.
        speed_rpm: (n,) the speed at each sample [rpm], band-limited to ``bandwidth_Hz``.
        bandwidth_Hz: the estimate's bandwidth B [Hz], the -6 dB point of its zero-phase low-pass (see
            ``band_limited``).
        orders: the mesh-harmonic orders searched [cycles/rev]: Z, 2 Z, ... below 0.45 fs.
        contrast: each one's contrast along the time-domain track (module docstring) [-]; below about 1
            for a harmonic lost in noise (see ``MIN_CONTRAST``).
    """

    time_s: np.ndarray
    speed_rpm: np.ndarray
    bandwidth_Hz: float
    orders: np.ndarray
    contrast: np.ndarray

    @property
    def strong_harmonics(self) -> int:
        """How many mesh harmonics reach ``STRONG_CONTRAST`` along the track."""
        return int(np.sum(self.contrast >= STRONG_CONTRAST))

    @property
    def weak(self) -> bool:
        """Whether fewer than two mesh harmonics reach ``STRONG_CONTRAST`` along the track.

        One harmonic cannot confirm what it tracks: a mode that rings at a fixed frequency, a fixed line, or
        a harmonic smeared by a load faster than the band passes for it. A weak track is not refused (a single
        clean harmonic may well be right), but every such track of the realistic task's simulated draws erred by
        0.7 % or more (see ``STRONG_CONTRAST``): trust a tachometer over it.
        """
        return self.strong_harmonics < 2

    def angle_rev(self) -> np.ndarray:
        """(n,) the shaft angle [rev] integrated from the estimated speed (trapezoid), 0 at the first sample."""
        return _angle(self.speed_rpm / 60.0, self.time_s[1] - self.time_s[0])

    def tacho_times_s(self) -> np.ndarray:
        """Synthetic once-per-revolution pulses [s]: where the integrated angle reaches 0, 1, 2, ... revolutions.

        Pulse 0 is the first sample; the others are interpolated linearly between samples. Any angle-domain
        extractor (``OrderSpectrum``, ``OrderSTFT``, ``ConditionIndicators``, ...) takes them in place of a
        tachometer's. The angle origin is arbitrary: a pulse marks no particular tooth.
        """
        theta = self.angle_rev()
        return np.interp(np.arange(math.floor(theta[-1]) + 1), theta, self.time_s)


def band_limited(speed_rpm: np.ndarray, fs_Hz: float, bandwidth_Hz: float) -> np.ndarray:
    """A speed [rpm] through the estimator's own low-pass: what an estimate of that bandwidth can reach.

    The zero-phase Butterworth filter of the module docstring, -6 dB at ``bandwidth_Hz``, the ends padded by
    odd reflection over three of its time constants. Compare ``estimate_speed``'s output with
    ``band_limited(true_speed, fs_Hz, estimate.bandwidth_Hz)``.
    """
    speed = as_signals(speed_rpm, "speed_rpm")
    check_fs("band_limited", fs_Hz)
    check_range("band_limited", "bandwidth_Hz", bandwidth_Hz, 0.0, fs_Hz / 2.0, low_open=True, high_open=True)
    return _lowpass(speed, fs_Hz, bandwidth_Hz)


def estimate_speed(
    x: np.ndarray,
    fs_Hz: float,
    *,
    mesh_order: int,
    speed_range_rpm: tuple[float, float],
    bandwidth_Hz: float | None = None,
) -> SpeedEstimate:
    """Estimate the pinion shaft's instantaneous speed from the vibration (see the module docstring).

    Args:
        x: (n,) acceleration (any unit) sampled at ``fs_Hz``, or (channels, n): several channels of one
            gearbox, fused: each channel's spectrogram is whitened by its own background and compressed, then
            the channels' are averaged before the harmonic sum, so a line that one channel's path damps is
            read where another carries it.
        fs_Hz: sampling rate [Hz].
        mesh_order: teeth of the pinion, Z >= 1: the mesh runs at Z times the shaft frequency.
        speed_range_rpm: (low, high) bounds of the shaft speed over the signal [rpm], 0 < low < high, with the
            mesh frequency Z high / 60 below fs_Hz / 2.
        bandwidth_Hz: B [Hz]; None: half the lowest shaft frequency, low / 120. At most the lowest shaft
            frequency low / 60.

    Returns:
        A ``SpeedEstimate`` on the signal's sample grid.

    Raises:
        ValueError: an invalid parameter or input (the message names it), a signal shorter than
            ``MIN_REVOLUTIONS`` revolutions at the lowest speed (see there), or no mesh harmonic with a
            contrast of ``MIN_CONTRAST`` (the message names the best).
    """
    x = as_signals(x)
    if x.ndim == 1:
        x = x[None]
    if x.ndim != 2 or x.shape[0] < 1:
        raise ValueError(f"x must be one signal (n,) or the channels of one gearbox (channels, n); got shape "
                         f"{x.shape}")
    n = x.shape[-1]
    f_low, f_high = _check_parameters(n, fs_Hz, mesh_order, speed_range_rpm)
    bandwidth = f_low / 2.0 if bandwidth_Hz is None else bandwidth_Hz
    check_range("estimate_speed", "bandwidth_Hz", bandwidth, 0.0, f_low, low_open=True)
    count = max(1, int(_TOP_FRACTION_OF_FS * fs_Hz // (mesh_order * f_high)))
    orders = mesh_order * np.arange(1, count + 1)

    times, track, contrast = _track(x, fs_Hz, orders, f_low, f_high)
    if contrast.max() < MIN_CONTRAST:
        raise ValueError(
            f"no mesh harmonic found above the noise: the best, order {orders[np.argmax(contrast)]}, has a "
            f"contrast of {contrast.max():.3f} along the track, below {MIN_CONTRAST}: check mesh_order = "
            f"{mesh_order!r} and speed_range_rpm = {speed_range_rpm!r}, or give a longer or cleaner signal"
        )
    speed = _lowpass(np.interp(np.arange(n) / fs_Hz, times, track), fs_Hz, bandwidth)
    speed = _lowpass(speed * _angle_domain_ratio(x, fs_Hz, orders, speed), fs_Hz, bandwidth)
    return SpeedEstimate(time_s=np.arange(n) / fs_Hz, speed_rpm=60.0 * speed, bandwidth_Hz=float(bandwidth),
                         orders=orders, contrast=contrast)


def _check_parameters(n: int, fs_Hz: float, mesh_order: int,
                      speed_range_rpm: tuple[float, float]) -> tuple[float, float]:
    """The speed range's bounds [rev/s] once every parameter is valid."""
    owner = "estimate_speed"
    check_fs(owner, fs_Hz)
    check_positive_int(owner, "mesh_order", mesh_order)
    if not isinstance(speed_range_rpm, tuple | list) or len(speed_range_rpm) != 2:
        raise ValueError(f"{owner}.speed_range_rpm = {speed_range_rpm!r} must be a (low, high) pair [rpm]")
    low, high = speed_range_rpm
    check_range(owner, "speed_range_rpm[0]", low, 0.0, low_open=True)
    check_range(owner, "speed_range_rpm[1]", high, low, low_open=True)
    if mesh_order * high / 60.0 >= fs_Hz / 2.0:
        raise ValueError(
            f"{owner}.speed_range_rpm = {speed_range_rpm!r} with mesh_order = {mesh_order} puts the mesh "
            f"frequency up to {mesh_order * high / 60.0:g} Hz, not below fs_Hz / 2 = {fs_Hz / 2.0:g} Hz"
        )
    revolutions, needed = n / fs_Hz * low / 60.0, max(MIN_REVOLUTIONS, 24.0 / mesh_order)
    if revolutions < needed:
        raise ValueError(
            f"x has {n} samples ({n / fs_Hz:g} s), {revolutions:.3g} revolutions at {low:g} rpm: fewer than the "
            f"{needed:g} needed; give at least {math.ceil(needed * 60.0 / low * fs_Hz)} samples"
        )
    return low / 60.0, high / 60.0


def _lowpass(z: np.ndarray, fs_Hz: float, bandwidth_Hz: float) -> np.ndarray:
    """The zero-phase low-pass of the module docstring over the last axis, odd padding over 3 time constants.

    Odd reflection keeps a speed's value and slope at each end, so the ends do not bend towards a mirror.
    """
    sos = butter_sos(_FILTER_ORDER, bandwidth_Hz, "lowpass", fs_Hz)
    pad = min(z.shape[-1] - 1, math.ceil(3.0 * fs_Hz / bandwidth_Hz))
    return signal.sosfiltfilt(sos, z, axis=-1, padlen=pad)


def _angle(speed_rev_per_s: np.ndarray, dt_s: float) -> np.ndarray:
    """Cumulative trapezoid of a speed [rev/s]: the angle [rev], 0 at the first sample."""
    return np.concatenate([[0.0], np.cumsum(0.5 * dt_s * (speed_rev_per_s[1:] + speed_rev_per_s[:-1]))])


def _angle_domain_ratio(x: np.ndarray, fs_Hz: float, orders: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Pass 2: (n,) the ratio of the true to the tracked ``speed`` [rev/s], read in the angle domain from
    the channels x (channels, n).

    The angle-domain rate (a power of 2 samples per revolution) is at least the time-domain rate at the
    lowest tracked speed, so the resampling loses no band.
    """
    theta = _angle(speed, 1.0 / fs_Hz)
    per_rev = 2 ** math.ceil(math.log2(fs_Hz / speed.min()))
    angle = np.arange(math.floor(theta[-1] * per_rev)) / per_rev
    t = np.arange(x.shape[-1]) / fs_Hz
    resampled = make_interp_spline(t, x, k=3, axis=-1)(np.interp(angle, theta, t))
    half_width = 0.5 / (orders.size + 1)
    frames, ratio, _ = _track(resampled, per_rev, orders, 1.0 - half_width, 1.0 + half_width)
    return np.interp(theta, frames, ratio)


def _track(x: np.ndarray, rate: float, orders: np.ndarray, low: float,
           high: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The harmonic-sum Viterbi track of the channels x (channels, m) sampled at ``rate``: (frame centres,
    track, harmonic contrast).

    In the time domain rate is fs [Hz] and the track a speed [rev/s]; in the angle domain rate is samples
    per revolution and the track a speed ratio. ``low``, ``high``: the candidates' range, in the track's unit.
    """
    centres, step, power = _spectrogram(x, rate, orders[0] * low)
    # Candidates half the step that moves the top harmonic by one bin apart.
    candidates = np.arange(low, high, step / orders[-1] / 2.0)
    weights = np.ones(orders.size)
    for _ in range(2):
        score = sum(w * _at(power, step, k * candidates) for k, w in zip(orders, weights, strict=True) if w > 0)
        track = _viterbi(score, candidates, _TRACK_COST / (0.5 * (low + high)) * score.std())
        on = np.array([_at(power, step, k * track[None]).mean() for k in orders])
        off = np.array([_at(power, step, (k + orders[0] / 2.0) * track[None]).mean() for k in orders])
        contrast = on / off - 1.0
        weights = np.maximum(contrast, 0.0)
    return centres, track, contrast


def _spectrogram(x: np.ndarray, rate: float, lowest_line: float) -> tuple[np.ndarray, float, np.ndarray]:
    """(frame centres, frequency step, log(1 + whitened power) (n_freq, n_frames)) of the frames inside the
    channels x (channels, m), each whitened by its own background and the channels averaged.

    Frames of ``_FRAME_MESH_PERIODS`` periods of the lowest line (rounded up to a power of 2), a hop of an
    eighth of a frame, zero-padded fourfold.
    """
    frame = 2 ** math.ceil(math.log2(_FRAME_MESH_PERIODS * rate / lowest_line))
    stft = signal.ShortTimeFFT(signal.windows.hann(frame, sym=False), hop=frame // 8, fs=rate, mfft=4 * frame)
    inside = {"p0": stft.lower_border_end[1], "p1": stft.upper_border_begin(x.shape[-1])[1]}
    power = np.abs(stft.stft(x, axis=-1, **inside)) ** 2  # (channels, n_freq, n_frames)
    # The background: the mean spectrum's median over one spacing of the lines; then each frame's median.
    width = max(3, int(lowest_line / stft.delta_f)) | 1
    power /= ndimage.median_filter(power.mean(axis=-1), size=(1, width), mode="nearest")[..., None] + 1e-300
    power /= np.median(power, axis=-2, keepdims=True) + 1e-300
    return stft.t(x.shape[-1], **inside), stft.delta_f, np.log1p(power).mean(axis=0)


def _at(power: np.ndarray, step: float, freqs: np.ndarray) -> np.ndarray:
    """The spectrogram at ``freqs`` (m,) in every frame, (m, n_frames), or at one per frame, (1, n_frames).

    Linear interpolation between bins; a frequency past the last bin reads the last bin.
    """
    idx = np.clip(freqs / step, 0.0, power.shape[0] - 1.0 - 1e-9)
    i0 = np.floor(idx).astype(np.intp)
    a = idx - i0
    if idx.ndim == 1:
        return (1.0 - a)[:, None] * power[i0] + a[:, None] * power[i0 + 1]
    frames = np.arange(power.shape[1])
    return (1.0 - a) * power[i0, frames] + a * power[i0 + 1, frames]


def _viterbi(score: np.ndarray, candidates: np.ndarray, cost_per_unit: float) -> np.ndarray:
    """The path through ``score`` (candidates, frames) of highest total score less ``cost_per_unit`` |change|.

    Under an L1 cost the best predecessor of every candidate is a running maximum from either side (a
    distance transform), so a frame costs O(candidates) rather than O(candidates^2).
    """
    n = candidates.size
    step = cost_per_unit * (candidates[1] - candidates[0])
    ramp = step * np.arange(n)
    total = score[:, 0].copy()
    back = np.empty(score.shape, dtype=np.intp)
    for j in range(1, score.shape[1]):
        up, up_from = _running_max(total + ramp)
        down, down_from = _running_max((total - ramp)[::-1])
        up, down = up - ramp, down[::-1] + ramp
        from_below = up >= down
        back[:, j] = np.where(from_below, up_from, n - 1 - down_from[::-1])
        total = np.where(from_below, up, down) + score[:, j]
    path = np.empty(score.shape[1], dtype=np.intp)
    path[-1] = np.argmax(total)
    for j in range(score.shape[1] - 1, 0, -1):
        path[j - 1] = back[path[j], j]
    return _vertex(score, candidates, path)


def _vertex(score: np.ndarray, candidates: np.ndarray, path: np.ndarray) -> np.ndarray:
    """The path's candidates moved to the vertex of the parabola through the score at it and its neighbours.

    The candidates are a grid; the vertex, kept within half a step, reads between its points.
    """
    inner = np.clip(path, 1, candidates.size - 2)
    frames = np.arange(path.size)
    left, mid, right = (score[inner + d, frames] for d in (-1, 0, 1))
    curvature = left - 2.0 * mid + right
    shift = np.divide(0.5 * (left - right), curvature, out=np.zeros(path.size), where=curvature < 0)
    return candidates[inner] + np.clip(shift, -0.5, 0.5) * (candidates[1] - candidates[0])


def _running_max(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The running maximum of v and, for each entry, the index where it was reached."""
    best = np.maximum.accumulate(v)
    return best, np.maximum.accumulate(np.where(v >= best, np.arange(v.size), 0))

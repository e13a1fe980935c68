"""Diagnosing a measured vibration record with a trained classifier.

The record (any format ``gear_env.records`` reads; one channel or several) is
cut into consecutive windows, each window of each channel gets the model's
feature with the parameters it was trained with, the model gives class
probabilities per window, they are averaged over the windows of a channel,
and the channels are fused into one decision. What may differ from the
training data, and how it is made equivalent:

Sampling rate
    *Order-domain models* (kinds in ``ANGLE_KINDS``: order, tsa, order_stft,
    order_swvd, indicators, envelope_order) take the record at any rate:
    order tracking resamples it to the angular grid of ``samples_per_rev``
    samples per revolution, and nothing in it assumes the training rate. Its
    anti-alias low-pass sits at 0.8 of the angular Nyquist order at the
    slowest speed, an order that does not depend on the rate; it is skipped
    only where that cutoff lies above 0.45 fs, where the record holds nothing
    higher anyway. One thing does depend on the rate: the tracker
    interpolates the record by a cubic spline, which loses accuracy towards
    the Nyquist (a record at a quarter of the training rate gave an order
    spectrum 20 % off). A record below 0.9 of the training rate is therefore
    first upsampled by the smallest integer that brings it above that
    (polyphase, exact for what the record holds); the features are then
    within 1 % of those at the training rate (0.2 % from a quarter of it).
    Windows last as long as the training windows (longer where the shaft
    turns too slowly for the feature's revolutions). Refused: a record whose Nyquist fs/2 lies below
    the highest order the feature reads times the fastest shaft speed (those
    orders were never recorded).

    *Frequency-domain models* (spectrum, envelope, stft, swvd) read bins in Hz
    at the training rate fs0. A rate fs within the relative tolerance
    ``min(1 %, df / (2 f_top))`` of fs0 is read as fs0: df is the feature's
    resolution (fs0 / segment_length, fs0 / window_length, fs0 / (2 n_freqs))
    and f_top the highest frequency it reads (its band's top, else the
    Nyquist), so the rate error moves every line the feature reads by less
    than half a bin (12797.7 Hz against 12800 Hz: 0.018 %, a 0.9 Hz shift at
    5 kHz against a 12.5 Hz bin). Other rates are resampled to fs0 with a
    polyphase anti-alias filter (``scipy.signal.resample_poly``, the ratio
    fs0 / fs approximated by a fraction up/down whose rate error is within a
    tenth of that tolerance). Refused: a record whose Nyquist lies below the
    feature's f_top (resampling cannot restore what was never recorded); the
    message names the order-domain kinds, which would work. The rule assumes
    the acquisition's own anti-alias filter passes the feature's band.

Another gearbox (``teeth`` other than the training gearbox's)
    An order-domain feature is normalized by the mesh order where it can be:

    - order, order_stft, order_swvd: read on the *mesh-normalized angle*, the
      angle of a virtual shaft turning Z1/Z1' as fast as the pinion (Z1 the
      record's pinion teeth, Z1' the training one's): its tachometer pulses
      come every Z1'/Z1 pinion revolutions. The mesh order Z1 of the record
      lands on the model's Z1', every mesh harmonic k Z1 on k Z1'; the order
      axis is the training one scaled by Z1/Z1'. Shaft orders scale alike (a
      once-per-revolution fault's sidebands sit Z1'/Z1 orders from the mesh
      instead of 1): what the model learned about them transfers only
      approximately.
    - indicators: computed with the record's mesh order (the model's
      mesh_order times Z1/Z1', which must be an integer): the indicators are
      ratios and moments, defined the same way for any tooth count.
    - envelope_order: used as it is: a local fault repeats once per shaft
      revolution whatever the teeth, and the band is each window's own
      kurtogram band.
    - tsa: refused: the average is one revolution's waveform, Z1 mesh cycles
      long; no rescaling keeps both the mesh and a once-per-revolution fault
      where the model saw them.
    - frequency-domain kinds: refused: their lines sit at Z1 f and its
      sidebands in Hz, which move with the teeth (and with the speed).

    Only the pinion teeth enter the normalization; the wheel's shaft order
    Z1/Z2 moves when the ratio differs, which a model of wheel faults may feel.

Speed
    Needed only by order-domain models: a constant pinion shaft speed [rpm]
    or the tachometer's once-per-revolution pulse times [s] from the record's
    start. A speed is validated whenever it is given (a non-positive or
    non-finite rpm, fewer than 3 or non-increasing pulses are refused), also
    for a model that does not use it. Without a speed, ``speed_range_rpm``
    (``--speed-range LOW,HIGH``, bounds of the pinion's speed over the record)
    has it estimated from the vibration of every channel read (fused) by
    ``gear_env.features.estimate_speed`` (from where the mesh harmonics sit,
    band-limited to half the lowest shaft frequency; docs/features.md, "Speed
    without a tachometer"), and its pulses drive the feature. The estimate
    follows a speed that changes slowly against the shaft; under load drops
    or fluctuations faster than its band it errs by percent, so a tachometer
    is better wherever there is one. A weak track (fewer than two mesh
    harmonics stand out along it, ``SpeedEstimate.weak``) is noted.

Channels and the decision
    Each channel is diagnosed on its own (the models take one channel). A
    channel's probabilities are the mean of its windows'. The channels are
    fused by the mean of their log-probabilities, renormalized (the
    normalized geometric mean; for the two classes healthy/faulty exactly the
    mean of the channels' log-odds). Why: the channels are views of one
    gearbox, so the rule is symmetric in them; a channel at 0.5 (no evidence)
    leaves the others' verdict as it is, a confident channel outweighs a
    hesitant one, and, unlike the maximum of P(faulty), the false-alarm rate
    does not grow with the number of channels. Its cost: a fault that only one
    channel of several sees is diluted (read the per-channel results then).
    The decision is "faulty" when P(faulty) = 1 - P(healthy) >= ``threshold``
    (for a fault-type model, the most probable fault class), else "healthy".

Every probability must be finite: a record whose values overflow the
feature's float32 (e.g. 1e300) is refused with a message, never reported as
a diagnosis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from gear_env.data.recipe import ANGLE_KINDS, FEATURE_KINDS
from gear_env.features import featurize
from gear_env.learn.saved import load_model, prepare
from gear_env.records import Record, read_record
from gear_env.serialize import from_dict

__all__ = ["CLIPPED_FRACTION", "CLIPPED_RUN", "MAX_RATE_TOLERANCE", "TRANSFERABLE_KINDS", "Plan", "check_shaft_speed",
           "diagnose", "plan", "read_record", "window_features"]

MAX_RATE_TOLERANCE = 0.01
"""The largest relative rate error a frequency-domain model accepts as its own rate (module docstring)."""
TRANSFERABLE_KINDS = ("order", "order_stft", "order_swvd", "indicators", "envelope_order")
"""Kinds whose models run on a gearbox with other teeth (module docstring)."""
CLIPPED_FRACTION = 1e-3
"""A channel is clipped when more than this share of its samples sits at its extremes, in flat runs of at least
``CLIPPED_RUN`` samples (a saturated sensor or converter); ``diagnose`` refuses it."""
CLIPPED_RUN = 3
_MESH_NORMALIZED = ("order", "order_stft", "order_swvd")
_UPSAMPLE_BELOW = 0.9
_FUSION = "mean log-odds (normalized geometric mean of the channels' probabilities)"


@dataclass(frozen=True)
class Plan:
    """How a record is made equivalent to the model's training data (``plan``).

    Attributes:
        kind: the model's feature kind.
        extractor: the feature, built for ``feature_fs_Hz`` (frequency kinds) or with the record's mesh order.
        fs_Hz: the record's rate [Hz].
        feature_fs_Hz: the rate the feature is computed at: the model's for frequency kinds; for
            order-domain kinds the record's, times ``resample`` (up, 1) where it lies below the model's.
        resample: (up, down) of the polyphase resampling, or None.
        samples_fs_Hz: the true rate of the samples the feature sees, fs up / down (the start times).
        mesh_ratio: Z1 / Z1' of the mesh-normalized angle (1: the pinion's own angle).
        window_s: the training windows' length [s].
        revolutions: the revolutions an order-domain feature reads (None: frequency kinds).
        mesh_order: the record's mesh order Z1 (for the speed estimate).
        notes: what was adapted, one sentence each.
    """

    kind: str
    extractor: Any
    fs_Hz: float
    feature_fs_Hz: float
    resample: tuple[int, int] | None
    samples_fs_Hz: float
    mesh_ratio: float
    window_s: float
    revolutions: int | None
    mesh_order: int
    notes: list[str] = field(default_factory=list)


def check_shaft_speed(shaft_speed: float | np.ndarray | None, what: str = "--shaft-speed"):
    """The speed validated: None, a positive finite rpm (float), or >= 3 increasing finite pulse times [s]."""
    if shaft_speed is None:
        return None
    if np.ndim(shaft_speed) == 0:
        try:
            rpm = float(shaft_speed)
        except (TypeError, ValueError):
            raise ValueError(f"{what} = {shaft_speed!r} must be a speed in rpm or pulse times in s") from None
        if not (math.isfinite(rpm) and rpm > 0):
            raise ValueError(f"{what} = {shaft_speed!r} rpm must be a positive, finite pinion shaft speed")
        return rpm
    t = np.asarray(shaft_speed, dtype=np.float64)
    if t.ndim == 2 and 1 in t.shape:
        t = t.reshape(-1)
    if t.ndim != 1 or t.size < 3:
        raise ValueError(f"{what}: a tachometer file must hold one column of >= 3 pulse times [s]; got shape "
                         f"{np.shape(shaft_speed)}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{what}: the pulse times must be finite; pulse {int(np.argmax(~np.isfinite(t)))} is not")
    steps = np.diff(t)
    if not np.all(steps > 0):
        i = int(np.argmax(~(steps > 0)))
        raise ValueError(f"{what}: the pulse times [s] must increase; pulse {i + 1} ({t[i + 1]:g} s) does not "
                         f"follow pulse {i} ({t[i]:g} s)")
    return t


def _check_inputs(fs_Hz: Any, teeth: Any, threshold: Any) -> tuple[float, tuple[int, int], float]:
    try:
        fs = float(fs_Hz)
    except (TypeError, ValueError):
        raise ValueError(f"--fs = {fs_Hz!r} must be a sampling rate in Hz") from None
    if not (math.isfinite(fs) and 0 < fs <= 1e9):
        raise ValueError(f"--fs = {fs_Hz!r} Hz must be a positive, finite sampling rate (at most 1e9 Hz)")
    try:
        z = tuple(int(v) for v in teeth)
        ok = len(z) == 2 and all(int(v) == v for v in teeth) and min(z) >= 1
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"--teeth = {teeth!r} must be two positive integers Z1,Z2 (pinion, wheel; e.g. 20,40)")
    try:
        thr = float(threshold)
    except (TypeError, ValueError):
        thr = math.nan
    if not 0.0 < thr < 1.0:
        raise ValueError(f"--threshold = {threshold!r} must be a probability of 'faulty' strictly between 0 and 1 "
                         "(default 0.5)")
    return fs, (z[0], z[1]), thr


def _frequency_band(kind: str, params: dict[str, Any], fs0: float) -> tuple[float, float]:
    """(f_top, resolution) [Hz] of a frequency-domain feature at the training rate."""
    band = params.get("band_Hz")
    top = float(band[1]) if band is not None else fs0 / 2
    if kind == "spectrum":
        return top, fs0 / params.get("segment_length", 4096)
    if kind == "envelope":
        return max(top, params.get("max_frequency_Hz", 500.0)), fs0 / params.get("segment_length", 4096)
    if kind == "stft":
        return top, fs0 / params.get("window_length", 512)
    return top, fs0 / (2 * params.get("n_freqs", 512))  # swvd


def _ratio(target: float, tolerance: float) -> tuple[int, int]:
    """up/down ~ target with a relative error within tolerance, the smallest denominator that reaches it."""
    for limit in (10, 100, 1000, 10000, 100000):
        f = Fraction(target).limit_denominator(limit)
        if f.numerator > 0 and abs(f / Fraction(target) - 1) <= tolerance:
            return f.numerator, f.denominator
    f = Fraction(target).limit_denominator(100000)
    return f.numerator, f.denominator


def plan(model_record: dict[str, Any], fs_Hz: float, teeth: tuple[int, int]) -> Plan:
    """How a record at ``fs_Hz`` of a gearbox with ``teeth`` is made equivalent to the training data of the
    model whose saved record (``load_model``) is ``model_record``; raises ``ValueError`` where it cannot be."""
    sig = model_record["signal"]
    if sig["feature_params"] is None:
        raise ValueError("the model was trained on the raw signals, not on a feature: diagnose takes feature models")
    params = dict(sig["feature_params"])
    kind = params.pop("kind")
    if kind not in FEATURE_KINDS:
        raise ValueError(f"the model's feature kind {kind!r} is unknown; known: {list(FEATURE_KINDS)}")
    fs0 = float(sig["sample_rate_Hz"])
    if kind not in ANGLE_KINDS and params.get("fs_Hz") != fs0:  # save_model writes the rate in both
        raise ValueError(f"the model's feature_params.fs_Hz = {params.get('fs_Hz')!r} must equal its "
                         f"signal.sample_rate_Hz = {fs0:g}: an edited record; retrain or restore it")
    try:  # the feature as trained: an edited record's parameters are named before anything is computed from them
        from_dict(FEATURE_KINDS[kind], params)
    except (ValueError, TypeError) as err:
        raise ValueError(f"the model's feature_params do not build its {kind!r} feature at its training rate "
                         f"{fs0:g} Hz: {err}") from None
    train = (int(sig["teeth"][0]), int(sig["teeth"][1]))
    window_s = sig["window_samples"] / fs0
    notes: list[str] = []
    same = tuple(teeth) == train
    ratio = 1.0
    mesh_order = teeth[0]
    if kind in ANGLE_KINDS:
        if not same:
            if kind == "tsa":
                raise ValueError(
                    f"--teeth = {teeth[0]},{teeth[1]}: the model's 'tsa' feature does not transfer from the training "
                    f"gearbox {train[0]},{train[1]}: a synchronous average is one revolution's waveform, {teeth[0]} "
                    f"mesh cycles long where the model learned {train[0]}; use a model of "
                    f"{', '.join(TRANSFERABLE_KINDS)}")
            if kind in _MESH_NORMALIZED and teeth[0] != train[0]:
                ratio = teeth[0] / train[0]
                notes.append(f"teeth {teeth[0]},{teeth[1]} (model: {train[0]},{train[1]}): read on the "
                             f"mesh-normalized angle, orders scaled by {teeth[0]}/{train[0]}, so the mesh order "
                             f"{teeth[0]} reads as the model's {train[0]}")
            elif kind == "indicators" and teeth[0] != train[0]:
                new = params["mesh_order"] * teeth[0] / train[0]
                if new != int(new):
                    raise ValueError(f"--teeth = {teeth[0]},{teeth[1]}: the model's indicators use mesh_order = "
                                     f"{params['mesh_order']} on {train[0]} teeth; {teeth[0]} teeth give "
                                     f"{new:g}, not an integer order")
                params["mesh_order"] = int(new)
                notes.append(f"teeth {teeth[0]},{teeth[1]} (model: {train[0]},{train[1]}): indicators computed "
                             f"with mesh_order = {int(new)}")
            if teeth[1] * train[0] != train[1] * teeth[0] and kind != "envelope_order":
                notes.append(f"the wheel's shaft order moves from {train[0] / train[1]:.3g} to "
                             f"{teeth[0] / teeth[1]:.3g} pinion orders")
            if kind == "envelope_order":
                notes.append(f"teeth {teeth[0]},{teeth[1]} (model: {train[0]},{train[1]}): the envelope order "
                             "spectrum is read at shaft orders, which do not depend on the teeth")
        band = params.get("band_Hz") if kind == "envelope_order" else None
        if band is not None and band[1] >= fs_Hz / 2:
            raise ValueError(f"--fs = {fs_Hz:g} Hz: the model's 'envelope_order' feature demodulates the band "
                             f"{band[0]:g} to {band[1]:g} Hz, which reaches the record's Nyquist {fs_Hz / 2:g} Hz: "
                             f"record at > {2 * band[1]:g} Hz")
        try:
            extractor = from_dict(FEATURE_KINDS[kind], params)
        except ValueError as err:
            raise ValueError(f"--teeth = {teeth[0]},{teeth[1]}: the model's {kind!r} feature cannot be built for "
                             f"this gearbox: {err}") from None
        # The order tracker interpolates the record by a cubic spline, which loses accuracy towards the
        # Nyquist (at a quarter of the training rate the order spectrum was 20 % off): a record well below
        # the training rate is first upsampled (polyphase, by an integer, exact for what it holds) to at
        # least 0.9 of it, so that the spline works about as finely as in training (then within 1 %).
        up = math.ceil(_UPSAMPLE_BELOW * fs0 / fs_Hz - 1e-9)
        if up > 1:
            notes.append(f"upsampled x {up} to {up * fs_Hz:g} Hz for the order tracking (the model's data: "
                         f"{fs0:g} Hz)")
        return Plan(kind, extractor, fs_Hz, up * fs_Hz, (up, 1) if up > 1 else None, up * fs_Hz, ratio, window_s,
                    params.get("revolutions"), mesh_order, notes)
    if not same:
        raise ValueError(f"--teeth = {teeth[0]},{teeth[1]}: the model's {kind!r} feature does not transfer from the "
                         f"training gearbox {train[0]},{train[1]}: it reads the mesh frequency Z1 x speed and its "
                         f"sidebands in Hz, which move with the teeth; use a model of an order-domain feature "
                         f"({', '.join(TRANSFERABLE_KINDS)}), normalized by the mesh order")
    top, resolution = _frequency_band(kind, params, fs0)
    tolerance = min(MAX_RATE_TOLERANCE, resolution / (2 * top))
    error = fs_Hz / fs0 - 1
    resample = None
    if abs(error) > tolerance:
        if fs_Hz / 2 < top:
            raise ValueError(
                f"--fs = {fs_Hz:g} Hz: the record holds frequencies up to its Nyquist {fs_Hz / 2:g} Hz, below the "
                f"{top:g} Hz the model's {kind!r} feature reads (trained at {fs0:g} Hz); resampling cannot restore "
                f"them. Record at >= {2 * top:g} Hz, or use a model of an order-domain feature "
                f"({', '.join(ANGLE_KINDS)}), which reads shaft orders from any rate that holds them")
        resample = _ratio(fs0 / fs_Hz, tolerance / 10)
        notes.append(f"resampled from {fs_Hz:g} Hz to the model's {fs0:g} Hz (polyphase, x {resample[0]}/"
                     f"{resample[1]})")
    elif error != 0:
        notes.append(f"--fs = {fs_Hz:g} Hz is within {100 * tolerance:.2g} % of the model's {fs0:g} Hz: read as "
                     f"{fs0:g} Hz (a line at {top:g} Hz moves {abs(error) * top:.2g} Hz, under half the "
                     f"{resolution:.3g} Hz resolution)")
    extractor = from_dict(FEATURE_KINDS[kind], params)
    true = fs_Hz * resample[0] / resample[1] if resample else fs_Hz
    return Plan(kind, extractor, fs_Hz, fs0, resample, true, 1.0, window_s, None, mesh_order, notes)


def _top_order(p: Plan) -> float | None:
    """The highest order an order-domain feature reads (None: not fixed in orders)."""
    e = p.extractor
    if p.kind == "envelope_order":
        return None
    if p.kind in ("order_stft", "order_swvd"):
        band = e.band_orders
        return float(band[1]) if band is not None else e.samples_per_rev / 2
    if p.kind == "order" and e.max_order is not None:
        return float(e.max_order)
    return e.samples_per_rev / 2


def _virtual_tacho(tacho: np.ndarray, ratio: float, rpm: float | None, duration_s: float) -> np.ndarray:
    """Pulses of the mesh-normalized shaft, turning ``ratio`` times as fast as the pinion."""
    if rpm is not None:
        return np.arange(0.0, duration_s, 60.0 / (rpm * ratio))
    if ratio == 1.0:
        return tacho
    from gear_env.features.order import _shaft_angle

    theta = _shaft_angle(tacho)
    grid = np.linspace(tacho[0], tacho[-1], 64 * tacho.size)
    turns = theta(grid)
    targets = np.arange(0.0, turns[-1] + 1e-12, 1.0 / ratio)
    times = np.interp(targets, turns, grid)
    for _ in range(3):  # Newton on theta(t) = target from the interpolated guess
        rate = theta(times, 1)
        moving = rate > 0
        times[moving] -= (theta(times[moving]) - targets[moving]) / rate[moving]
    return np.clip(times, tacho[0], tacho[-1])


def window_features(x: np.ndarray, p: Plan, shaft_speed: float | np.ndarray | None = None,
                    speed_range_rpm: tuple[float, float] | None = None,
                    ) -> tuple[np.ndarray, np.ndarray, float, list[str]]:
    """The model's feature of every window of every channel of ``x`` (samples, channels) at ``p.fs_Hz``.

    Returns (values (windows, channels, *feature shape), window start times [s], window length [s], notes).
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    fs = p.fs_Hz
    duration = x.shape[0] / fs
    notes: list[str] = []
    if p.kind in ANGLE_KINDS:  # the pulses first: the speed decides whether the rate holds the feature's orders
        pulses, tacho, rpm = _pulses(x, p, shaft_speed, speed_range_rpm, notes)
        fastest = 1.0 / float(np.min(np.diff(pulses)))  # [rev/s] of the (mesh-normalized) shaft
        top = _top_order(p)
        if top is not None and top * fastest > fs / 2:
            raise ValueError(
                f"--fs = {fs:g} Hz: at the fastest shaft speed ({60.0 * fastest / p.mesh_ratio:.0f} rpm) the "
                f"model's {p.kind!r} feature reads up to {top * fastest:.0f} Hz (order {top:g}"
                f"{' of the mesh-normalized angle' if p.mesh_ratio != 1 else ''}), above the record's Nyquist "
                f"{fs / 2:g} Hz: those orders were not recorded; record at >= {2 * top * fastest:.0f} Hz")
    if p.resample is not None:
        from scipy.signal import resample_poly

        x = resample_poly(x, p.resample[0], p.resample[1], axis=0)
    rate = p.samples_fs_Hz
    n = int(p.window_s * rate + 1e-6)  # the training windows' duration, or a hair less: whole samples
    if p.kind not in ANGLE_KINDS:
        n = int(round(p.window_s * p.feature_fs_Hz))  # the model's window: the samples are read at its rate
        _check_length(x.shape[0], n, rate, p.window_s)
        count = x.shape[0] // n
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused below, with a message
            values = featurize({p.kind: p.extractor}, _windows(x, count, n), p.feature_fs_Hz)[p.kind].values
        return values, np.arange(count) * n / rate, n / rate, notes
    if p.revolutions is not None:
        period = float(np.max(np.diff(pulses)))  # the slowest (mesh-normalized) revolution [s]
        need = int(math.ceil((p.revolutions + 1) * period * rate)) + 2
        if need > n:
            notes.append(f"windows of {need / rate:.3g} s (the model's {p.window_s:g} s hold fewer than the "
                         f"{p.revolutions} revolutions its feature needs at this speed)")
            n = need
    _check_length(x.shape[0], n, rate, n / rate)
    count = x.shape[0] // n
    starts = np.arange(count) * n / rate
    tachos = []
    for i, start in enumerate(starts):
        t = pulses - start
        t = t[(t >= 0) & (t <= (n - 1) / rate)]
        if p.revolutions is not None and t.size < p.revolutions + 1:
            raise ValueError(f"--shaft-speed: window {i} ({start:g} to {start + n / rate:g} s) holds {t.size} "
                             f"tachometer pulse(s); the model's feature needs {p.revolutions + 1} ({p.revolutions} "
                             f"revolutions): the pulses cover {tacho[0]:g} to {tacho[-1]:g} s of the record's "
                             f"{duration:g} s")
        tachos.append(t)
    with np.errstate(over="ignore", invalid="ignore"):
        values = featurize({p.kind: p.extractor}, _windows(x, count, n), p.feature_fs_Hz, tachos)[p.kind].values
    return values, starts, n / rate, notes


def _windows(x: np.ndarray, count: int, n: int) -> np.ndarray:
    """(samples, channels) -> (count, channels, n): consecutive windows."""
    return np.ascontiguousarray(x[: count * n].T.reshape(x.shape[1], count, n).transpose(1, 0, 2))


def _pulses(x: np.ndarray, p: Plan, shaft_speed: float | np.ndarray | None,
            speed_range_rpm: tuple[float, float] | None, notes: list[str]):
    """(pulses of the mesh-normalized shaft, the pinion's pulses, the constant rpm or None) over the record."""
    fs = p.fs_Hz
    duration = x.shape[0] / fs
    rpm = float(shaft_speed) if shaft_speed is not None and np.ndim(shaft_speed) == 0 else None
    if shaft_speed is None:
        if speed_range_rpm is None:
            raise ValueError(f"--shaft-speed is needed: the model's {p.kind!r} feature is in the angle domain; give "
                             "the pinion shaft speed in rpm, a tachometer file of pulse times [s], or "
                             "--speed-range LOW,HIGH [rpm] to estimate it from the vibration")
        from gear_env.features.speed import STRONG_CONTRAST, estimate_speed

        estimate = estimate_speed(x.T, fs, mesh_order=p.mesh_order, speed_range_rpm=speed_range_rpm)
        tacho = check_shaft_speed(estimate.tacho_times_s(), "the estimated speed's pulses")
        which = "the first channel" if x.shape[1] == 1 else f"its {x.shape[1]} channels, fused"
        notes.append(f"no tachometer: the speed estimated from the vibration of {which}, "
                     f"{estimate.speed_rpm.min():.0f}-{estimate.speed_rpm.max():.0f} rpm "
                     f"(band {estimate.bandwidth_Hz:.3g} Hz)")
        if estimate.weak:
            notes.append(f"the estimated speed is a weak track: {estimate.strong_harmonics} mesh harmonic(s) reach a "
                         f"contrast of {STRONG_CONTRAST:g} along it, fewer than 2 (best: "
                         f"{estimate.contrast.max():.2f}); on simulated realistic gearboxes every such track erred by "
                         "0.7 % or more: give --shaft-speed if you can")
    elif rpm is not None:
        tacho = np.arange(0.0, duration, 60.0 / rpm)
    else:
        tacho = np.asarray(shaft_speed, dtype=np.float64)
    pulses = _virtual_tacho(tacho, p.mesh_ratio, rpm, duration)
    if pulses.size < 2:
        raise ValueError(f"--shaft-speed: the record ({duration:g} s) holds less than one shaft revolution")
    return pulses, tacho, rpm


def _check_length(samples: int, n: int, fs: float, window_s: float) -> None:
    if samples < n:
        raise ValueError(f"the record has {samples} samples ({samples / fs:g} s at {fs:g} Hz); one window needs "
                         f"{n} ({window_s:g} s)")


def diagnose(x: np.ndarray | Record, *, fs_Hz: float | None = None, teeth: Sequence[int],
             model_dir: str | Path, shaft_speed: float | np.ndarray | None = None,
             channels: Sequence[str] | None = None, threshold: float = 0.5,
             speed_range_rpm: tuple[float, float] | None = None,
             baseline: Sequence[Record] | None = None) -> dict[str, Any]:
    """Diagnose a record: per-window, per-channel and fused class probabilities, and the decision.

    Args:
        x: the signal [m/s^2]: 1-D, (samples, channels), or a ``Record`` (its names and rate).
        fs_Hz: its sampling rate [Hz] (None: the Record's); any rate the module docstring's rule accepts.
        teeth: (Z1, Z2), pinion and wheel; another gearbox than the training one's where the feature transfers.
        model_dir: a folder written by ``agents/train_classifier.py`` (``save_model``).
        shaft_speed: the pinion shaft speed [rpm] (constant), or the tachometer pulse times [s] from the
            record's start; needed by order-domain models only, validated whenever given.
        channels: the channels' names (default: the Record's, else "0", "1", ...).
        threshold: "faulty" when P(faulty) >= threshold.
        speed_range_rpm: (low, high) of the pinion's speed [rpm]: without ``shaft_speed``, an order-domain model
            has the speed estimated from the vibration within it (module docstring).
        baseline: healthy records of the same machine (``Record``s at the record's rate, with its channels;
            one that carries no rate is read at the record's):
            the record is also scored against them by ``learn.baseline``'s novelty score on the model's
            feature (``baseline_novelty``); an order-domain model estimates each one's speed from its
            vibration (within ``speed_range_rpm`` where given).

    Returns:
        A JSON-ready dict: ``diagnosis``, ``probability`` (of that class), ``faulty_probability``,
        ``threshold``, ``probabilities`` (fused), ``windows``, ``window_s``, ``channels`` (name ->
        ``diagnosis``, ``probability``, ``faulty_probability``, ``probabilities``, ``windows``: a list of
        ``start_s`` and ``probabilities``), ``fusion``, ``feature``, ``sample_rate_Hz``, ``feature_rate_Hz``,
        ``notes`` (what was adapted); with a baseline also ``baseline`` (``baseline_novelty``).

    Raises:
        ValueError: a bad argument (named), a record that cannot be made equivalent to the training data, or
            probabilities that are not finite.
    """
    notes: list[str] = []
    record = x if isinstance(x, Record) else None
    if record is not None:
        if fs_Hz is None and record.sample_rate_Hz is None:
            raise ValueError(f"--fs is needed: {record.path} carries no sampling rate (WAV files, a CSV time column "
                             "and an fs variable in NPZ or MAT files do); give it in Hz")
        if fs_Hz is None:
            fs_Hz = record.sample_rate_Hz
        else:
            fs_Hz = _check_inputs(fs_Hz, teeth, threshold)[0]
            if record.sample_rate_Hz is not None and not math.isclose(fs_Hz, record.sample_rate_Hz, rel_tol=1e-9):
                notes.append(f"--fs = {fs_Hz:g} Hz replaces the {record.sample_rate_Hz:g} Hz {record.path} carries")
        names = list(channels) if channels is not None else list(record.names)
        data = record.data
    else:
        if fs_Hz is None:
            raise ValueError("--fs is needed: give the record's sampling rate in Hz")
        data = np.asarray(x, dtype=np.float64)
        if data.ndim == 1:
            data = data[:, None]
        if data.ndim != 2:
            raise ValueError(f"x has shape {np.shape(x)}; a record is (samples,) or (samples, channels)")
        names = list(channels) if channels is not None else [str(i) for i in range(data.shape[1])]
    if len(names) != data.shape[1]:
        raise ValueError(f"channels = {names} names {len(names)} channel(s); the record has {data.shape[1]}")
    bad = ~np.isfinite(data)
    if np.any(bad):
        c = int(np.argmax(bad.any(axis=0)))
        raise ValueError(f"channel {names[c]!r} holds a non-finite value at sample {int(np.argmax(bad[:, c]))}")
    data, names = _live_channels(data, names, notes)
    fs, z, thr = _check_inputs(fs_Hz, teeth, threshold)
    speed = check_shaft_speed(shaft_speed)
    model, model_record = load_model(model_dir)
    classes = list(model_record["config"]["classes"])
    p = plan(model_record, fs, z)
    if speed is not None and p.kind not in ANGLE_KINDS:
        notes.append(f"the shaft speed is not used by a {p.kind!r} model (frequency domain)")
    if speed_range_rpm is not None and (speed is not None and baseline is None or p.kind not in ANGLE_KINDS):
        why = "a shaft speed is given" if speed is not None else f"a {p.kind!r} model needs no speed"
        notes.append(f"--speed-range is not used: {why}")
    if data.shape[0] < data.shape[1]:
        notes.append(f"the record has more channels ({data.shape[1]}) than samples ({data.shape[0]}): is it "
                     "stored as (channels, samples)? Records are (samples, channels)")
    values, starts, window_s, more = window_features(data, p, speed, None if speed is not None else speed_range_rpm)
    notes += p.notes + more
    expected = tuple(model_record["config"]["input_shape"])
    if values.shape[2:] != expected[1:]:
        raise ValueError(f"the feature of this record has shape {values.shape[2:]}, the model takes {expected[1:]}")
    scale = dict(model_record["signal"]["feature_params"]).get("scale", "linear")
    per_channel: dict[str, Any] = {}
    channel_probs = []
    for c, name in enumerate(names):
        v = values[:, c: c + 1]
        if not np.all(np.isfinite(v)):
            w = int(np.argmax(~np.isfinite(v.reshape(len(v), -1)).all(axis=1)))
            raise ValueError(f"channel {name!r}, window {w} (from {starts[w]:g} s): the {p.kind!r} feature is not "
                             f"finite: the record's values (up to {np.max(np.abs(data[:, c])):.3g}) overflow its "
                             "float32 arithmetic; is the record in physical units (m/s^2)?")
        probs = model.predict_proba(prepare(v, scale))
        if not np.all(np.isfinite(probs)):
            w = int(np.argmax(~np.isfinite(probs).all(axis=1)))
            raise ValueError(f"channel {name!r}, window {w} (from {starts[w]:g} s): the model's probabilities are "
                             f"not finite ({probs[w].tolist()}): no diagnosis")
        mean = probs.mean(axis=0)
        channel_probs.append(mean)
        per_channel[name] = _decision(mean, classes, thr) | {
            "windows": [{"start_s": float(s), "probabilities": _named(classes, pw)} for s, pw in zip(starts, probs,
                                                                                                   strict=True)]}
    stacked = np.array(channel_probs)
    if len(names) == 1:
        fused = stacked[0]
    else:
        logs = np.log(np.maximum(stacked, 1e-300)).mean(axis=0)
        fused = np.exp(logs - logs.max())
        fused /= fused.sum()
    if not np.all(np.isfinite(fused)):
        raise ValueError(f"the fused probabilities are not finite ({fused.tolist()}): no diagnosis")
    against = {} if baseline is None else {"baseline": baseline_novelty(
        values, names, baseline, fs, p, scale, speed_range_rpm)}
    return against | _decision(fused, classes, thr) | {
        "threshold": thr, "windows": int(len(starts)), "window_s": float(window_s),
        "channels": per_channel, "fusion": _FUSION if len(names) > 1 else "one channel",
        "feature": p.kind, "sample_rate_Hz": fs, "feature_rate_Hz": p.feature_fs_Hz, "notes": notes}


def baseline_novelty(values: np.ndarray, names: list[str], baseline: Sequence[Record], fs_Hz: float, p: Plan,
                     scale: str, speed_range_rpm: tuple[float, float] | None = None) -> dict[str, Any]:
    """The record's windows (``values``: windows, channels, *feature shape) against a machine's healthy records.

    Per channel, a ``learn.baseline.Reference`` of the baseline records' windows (the same feature, made the
    same way, in log scale) gives each window's novelty score, and the alarm threshold is the 95th percentile
    of the baseline windows' leave-one-out scores. A channel alarms when the median of its windows' scores
    exceeds its threshold; the record is ``"novel"`` when any channel alarms, else ``"like its baseline"``.
    ``notes`` say what was adapted for each baseline record (its estimated speed).
    """
    from gear_env.learn.baseline import MIN_BASELINE, Reference, alarm_threshold, log_scale

    if not baseline:
        raise ValueError("--baseline names no record: give healthy records of this machine (files or a folder)")
    parts, notes = [], []
    for record in baseline:
        where = f"--baseline {record.path}"
        # A file without a rate of its own (a CSV of values) is read at the record's (--fs applies to both).
        if record.sample_rate_Hz is not None and not math.isclose(record.sample_rate_Hz, fs_Hz, rel_tol=1e-9):
            raise ValueError(f"{where} is sampled at {record.sample_rate_Hz:g} Hz, the record at {fs_Hz:g} Hz: a "
                             "baseline is of the same machine and acquisition, at the record's rate")
        missing = [n for n in names if n not in record.names]
        if missing:
            raise ValueError(f"{where} lacks the channel(s) {missing}; it has {list(record.names)}")
        data = record.data[:, [list(record.names).index(n) for n in names]]
        values_b, _, _, more = window_features(data, p, None, speed_range_rpm)
        parts.append(values_b)
        notes += [f"{where}: {note}" for note in more]
    history = np.concatenate(parts)
    if len(history) <= MIN_BASELINE:
        raise ValueError(f"--baseline: the {len(baseline)} record(s) hold {len(history)} window(s) of the model's "
                         f"feature; a baseline needs at least {MIN_BASELINE + 1} (more or longer healthy records)")
    channels = {}
    for c, name in enumerate(names):
        b = log_scale(history[:, c], scale)
        score = Reference.fit(b).novelty(log_scale(values[:, c], scale))
        limit = alarm_threshold(b)
        channels[name] = {"novelty": float(np.median(score)), "threshold": limit,
                          "alarm": bool(np.median(score) > limit), "windows": score.tolist()}
    return {"diagnosis": "novel" if any(c["alarm"] for c in channels.values()) else "like its baseline",
            "records": len(baseline), "windows": int(len(history)), "method": "Mahalanobis novelty, Ledoit-Wolf "
            "covariance (gear_env.learn.baseline)", "channels": channels, "notes": notes}


def _flat_extremes(x: np.ndarray) -> int:
    """Samples of ``x`` at its maximum or minimum that lie in flat runs of at least ``CLIPPED_RUN``."""
    count = 0
    for level in (x.max(), x.min()):
        at = np.concatenate([[False], x == level, [False]])
        edges = np.flatnonzero(np.diff(at.astype(np.int8)))
        runs = edges[1::2] - edges[::2]
        count += int(runs[runs >= CLIPPED_RUN].sum())
    return count


def _live_channels(data: np.ndarray, names: list[str], notes: list[str]) -> tuple[np.ndarray, list[str]]:
    """The channels that hold a signal: a clipped one refuses the record, a dead (constant) one is left out with
    a note, and a record with none is refused."""
    live = []
    for c, name in enumerate(names):
        x = data[:, c]
        if np.ptp(x) == 0:
            what = "all zero" if x[0] == 0 else f"constant at {x[0]:g}"
            notes.append(f"channel {name!r} is {what}: a dead sensor or cable, left out")
            continue
        flat = _flat_extremes(x)
        if flat > CLIPPED_FRACTION * x.size:
            raise ValueError(f"channel {name!r} is clipped: {flat} of its {x.size} samples ({flat / x.size:.2%}) sit "
                             f"in flat runs at its extremes {x.min():g} / {x.max():g} (more than "
                             f"{CLIPPED_FRACTION:.1%}): the sensor or the converter saturated; no diagnosis")
        live.append(c)
    if not live:
        raise ValueError(f"no channel holds a signal: {', '.join(repr(n) for n in names)} "
                         f"{'is' if len(names) == 1 else 'are'} constant (dead sensors or cables); no diagnosis")
    return data[:, live], [names[c] for c in live]


def _named(classes: list[str], probs: np.ndarray) -> dict[str, float]:
    return dict(zip(classes, (float(v) for v in probs), strict=True))


def _decision(probs: np.ndarray, classes: list[str], threshold: float) -> dict[str, Any]:
    healthy = classes.index("healthy") if "healthy" in classes else 0
    others = [i for i in range(len(classes)) if i != healthy]
    faulty = float(sum(probs[i] for i in others))
    if faulty >= threshold:
        best = max(others, key=lambda i: probs[i])
    else:
        best = healthy
    return {"diagnosis": classes[best], "probability": float(probs[best]), "faulty_probability": faulty,
            "probabilities": _named(classes, probs)}

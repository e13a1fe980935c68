"""Anti-alias filtering and decimation from the internal step to the sensor rate.

The integrator runs far faster than any sensor samples (its step is set by
accuracy, docs/paper.md, section 6). Two linear-phase Kaiser FIR stages take the
internal rate down to the output rate: a short filter to 4 x the output rate,
then a sharp one with its passband to 0.4 x and its stopband from 0.5 x the
output rate (80 dB). Both stages stream, so memory stays bounded for any
signal length.

The integrators deliver cell means over one internal step dt (the exact
solver's velocity jumps, Newmark's step with the cell-averaged Kg), a boxcar
whose droop sinc(f dt) reaches 1.6 % at the passband edge when dt is a quarter
of the output period. The last stage undoes it with a 3-tap factor
[-a, 1 + 2 a, -a], a = (4 / factor)^2 / 24, which matches 1 / sinc to second
order: within 0.07 % up to the passband edge for factor 4, far less above.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.signal

from gear_env.physics.kernels import entry_kernel, over_pieces

__all__ = ["Decimator", "FINAL_FACTOR", "PASSBAND_FRACTION"]

FINAL_FACTOR = 4
"""Decimation factor of the last stage; the total factor is a multiple of it."""
PASSBAND_FRACTION = 0.4
"""Frequencies up to this fraction of the output rate pass unchanged."""
_ATTENUATION_DB = 80.0


@functools.lru_cache(maxsize=32)
def _lowpass(pass_Hz: float, stop_Hz: float, fs_Hz: float) -> np.ndarray:
    numtaps, beta = scipy.signal.kaiserord(_ATTENUATION_DB, (stop_Hz - pass_Hz) / (0.5 * fs_Hz))
    numtaps += 1 - numtaps % 2  # odd: a whole-sample delay
    h = scipy.signal.firwin(numtaps, 0.5 * (pass_Hz + stop_Hz), window=("kaiser", beta), fs=fs_Hz)
    h.flags.writeable = False  # shared by every Decimator (cached)
    return h


@functools.lru_cache(maxsize=32)
def _final_filter(fs_Hz: float, factor: int) -> np.ndarray:
    a = (FINAL_FACTOR / factor) ** 2 / 24.0
    h = np.convolve(_lowpass(PASSBAND_FRACTION * fs_Hz, 0.5 * fs_Hz, fs_Hz * FINAL_FACTOR), [-a, 1.0 + 2.0 * a, -a])
    h.flags.writeable = False
    return h


def _fir_decimate(x: np.ndarray, h: np.ndarray, lead: int, factor: int, out: np.ndarray) -> None:
    """out[r, k] = sum_j h[j] x[r, lead + k factor + j] (h is symmetric: the convolution), on the kernel
    threads (``_fir_piece``)."""
    over_pieces(_fir_piece, x.shape[0], out.shape[1],
                lambda r, start, stop: (x[r], h, lead, factor, out[r], start, stop))


@entry_kernel(fastmath={"contract"}, nogil=True)
def _fir_piece(x, h, lead, factor, out, start, stop):
    """out[k] = sum_j h[j] x[lead + k factor + j] for start <= k < stop.

    Each output sums its taps in ascending order, alone or in a group, so
    neither the grouping, the pieces nor the split of the input into pushes
    changes a bit. Groups of 8 outputs share each tap load (8 independent
    sums).
    """
    for k0 in range(start, stop, 8):
        if k0 + 8 > stop:
            for k in range(k0, stop):
                acc = 0.0
                for j in range(h.size):
                    acc += h[j] * x[lead + k * factor + j]
                out[k] = acc
            continue
        b = lead + k0 * factor
        a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = 0.0
        for j in range(h.size):
            hj = h[j]
            a0 += hj * x[b + j]
            a1 += hj * x[b + factor + j]
            a2 += hj * x[b + 2 * factor + j]
            a3 += hj * x[b + 3 * factor + j]
            a4 += hj * x[b + 4 * factor + j]
            a5 += hj * x[b + 5 * factor + j]
            a6 += hj * x[b + 6 * factor + j]
            a7 += hj * x[b + 7 * factor + j]
        out[k0], out[k0 + 1], out[k0 + 2], out[k0 + 3] = a0, a1, a2, a3
        out[k0 + 4], out[k0 + 5], out[k0 + 6], out[k0 + 7] = a4, a5, a6, a7


class _StreamFIR:
    """Outputs y[k] = sum_j h[j] x[c0 + k R + D - j] for k < count, as input arrives."""

    def __init__(self, h: np.ndarray, factor: int, first_center: int, count: int):
        self.h = h
        self.half = (h.size - 1) // 2
        self.factor = factor
        self.count = count
        self.next_center = first_center
        self.done = 0
        self.buf: np.ndarray | None = None
        self.start = 0  # input index of buf[..., 0]

    def push(self, x: np.ndarray) -> np.ndarray:
        self.buf = x if self.buf is None else np.concatenate([self.buf, x], axis=-1)
        end = self.start + self.buf.shape[-1]  # one past the last input index held
        last = (end - 1 - self.half - self.next_center) // self.factor
        n = max(0, min(self.count - self.done, last + 1))
        lead = self.next_center - self.half - self.start
        if n:
            y = np.empty(self.buf.shape[:-1] + (n,))
            _fir_decimate(self.buf.reshape(-1, self.buf.shape[-1]), self.h, lead, self.factor,
                          y.reshape(-1, n))
        else:
            y = np.zeros(self.buf.shape[:-1] + (0,))
        self.done += n
        self.next_center += n * self.factor
        drop = min(max(0, self.next_center - self.half - self.start), self.buf.shape[-1])
        self.buf = self.buf[..., drop:]
        self.start += drop
        return y


class Decimator:
    """Streams internal-rate samples in and sensor-rate samples out.

    Args:
        factor: internal rate / output rate, a multiple of ``FINAL_FACTOR``.
        output_rate_Hz: the sensor rate.
        first_output: internal index of the first output sample; the input
            starts at internal index 0 and must reach ``span`` samples before it.
        count: number of output samples.

    Attributes:
        span: how many internal samples each side of an output the filters
            read; the input must run from ``first_output - span`` to
            ``first_output + (count - 1) * factor + span``.
    """

    def __init__(self, factor: int, output_rate_Hz: float, first_output: int, count: int):
        if factor < FINAL_FACTOR or factor % FINAL_FACTOR:
            raise ValueError(f"factor = {factor} must be a positive multiple of {FINAL_FACTOR}")
        fs = output_rate_Hz
        r1 = factor // FINAL_FACTOR
        h2 = _final_filter(fs, factor)
        d2 = (h2.size - 1) // 2
        if r1 == 1:
            self.stages = [_StreamFIR(h2, FINAL_FACTOR, first_output, count)]
            self.span = d2
        else:
            h1 = _lowpass(PASSBAND_FRACTION * fs, (FINAL_FACTOR - 0.5) * fs, fs * factor)
            self.stages = [
                _StreamFIR(h1, r1, first_output - d2 * r1, (count - 1) * FINAL_FACTOR + 2 * d2 + 1),
                _StreamFIR(h2, FINAL_FACTOR, d2, count),
            ]
            self.span = d2 * r1 + (h1.size - 1) // 2
        if first_output < self.span:
            raise ValueError(f"first_output = {first_output} must be >= the filter span {self.span}")

    def push(self, x: np.ndarray) -> np.ndarray:
        """Feed consecutive internal samples (time last); return the new outputs."""
        for stage in self.stages:
            x = stage.push(x)
        return x

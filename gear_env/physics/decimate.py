"""Anti-alias filtering and decimation from the internal step to the sensor rate.

The integrator runs far faster than any sensor samples (its step is set by
accuracy, NOTES.md section 6). Two linear-phase Kaiser FIR stages take the
internal rate down to the output rate: a short filter to 4 x the output rate,
then a sharp one with its passband to 0.4 x and its stopband from 0.5 x the
output rate (80 dB). Both stages stream, so memory stays bounded for any
signal length.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.signal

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
            # y[k] = buf[lead + kR : lead + kR + L] . h (h is symmetric); upfirdn
            # computes x'[kR - j] sums, so shift by L - 1 and pad to a multiple of R.
            seg = self.buf[..., lead: lead + (n - 1) * self.factor + self.h.size]
            pad = (-(self.h.size - 1)) % self.factor
            seg = np.concatenate([np.zeros(seg.shape[:-1] + (pad,)), seg], axis=-1)
            k0 = (self.h.size - 1 + pad) // self.factor
            y = scipy.signal.upfirdn(self.h, seg, down=self.factor, axis=-1)[..., k0: k0 + n]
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
        h2 = _lowpass(PASSBAND_FRACTION * fs, 0.5 * fs, fs * FINAL_FACTOR)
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

"""Wigner-Ville distribution, pseudo and smoothed pseudo (Eqs. 14-15 of the paper).

On the analytic signal z = x + j H(x) (Eq. 15), with a lag window h of odd
length Lh = 2L + 1 and a time-smoothing window g of odd length Lg = 2M + 1,
normalized to sum(g) = 1, at time sample n and frequency bin k:

    W(n, k) = sum_{tau=-L..L} h(tau) sum_{u=-M..M} g(u) z(n+u+tau) z*(n+u-tau) exp(-j 2 pi k tau / K)

with z = 0 outside the signal, K = ``n_freqs`` bins spanning 0 .. fs/2
(f_k = k fs / (2 K): the lag is doubled in z(n+tau) z*(n-tau)). No h (the
WVD or a PWVD) means h = 1 on |tau| <= K/2 - 1; no g means g = delta (the
WVD and the PWVD). This is MATLAB TFTB's ``tfrspwv`` except at the edges,
where tfrspwv renormalizes g over the samples inside the signal and here the
signal is zero-padded. For a sinusoid z = A exp(j 2 pi f0 n / fs) the peak is
A^2 sum(h) at f0 whatever f0; summed over all bins the unsmoothed WVD gives
K |z(n)|^2 (the time marginal).

Computation: the kernel z(m+tau) z*(m-tau) is formed for tau >= 0 only (the
negative lags are its conjugate, so W is real and one Hermitian FFT of length
K per time point gives it), smoothed over time and evaluated only at the
output time points: by a compiled loop run on the kernel threads by pieces
of (signal, points) (numpy backend), or by strided windows (torch). Memory
is O(N L) per signal, never N x N; batches are processed in chunks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from gear_env.features.base import (
    MAX_BINS,
    Backend,
    Feature,
    Scale,
    as_signals,
    check_backend,
    check_band,
    check_fs,
    check_odd_length,
    check_positive_int,
    check_scale,
    check_window,
    crop,
    torch_device,
)
from gear_env.physics.kernels import entry_kernel, over_pieces

__all__ = ["WignerVille"]


@dataclass(frozen=True, kw_only=True)
class WignerVille:
    """Wigner-Ville distribution and its pseudo / smoothed pseudo forms.

    Parameters
    ----------
    fs_Hz : float
        Sampling rate [Hz].
    n_freqs : int
        Frequency bins K over 0 .. fs/2 (even); resolution fs / (2 K) [Hz].
    hop : int
        Samples between output time points; the points are
        n_i = hop // 2 + i hop for i < N // hop.
    lag_window_length : int or None
        Odd length Lh of the lag window h (<= n_freqs - 1): a pseudo WVD. None: the WVD.
    time_window_length : int or None
        Odd length Lg of the time-smoothing window g: smoothed pseudo WVD (needs h).
    window : str
        ``scipy.signal.get_window`` name used for h and g (symmetric form).
    band_Hz : (float, float) or None
        Frequency range kept [Hz] (a zoom; None keeps 0 .. fs/2).
    scale : "linear" or "dB"
        W itself, or 10 log10(max(W, 1e-30 max W)) (W is a power; it can be negative).
    backend : "numpy" or "torch"
        Torch runs on ``device`` (default: CUDA when available, else CPU).
    device : str or None
        Torch device.

    Output: ``(*batch, n_freq, n_time)`` float32, axes ``{"frequency_Hz", "time_s"}``.

    References
    ----------
    Chaari, F. et al. (2012), Eqs. 14-15; Flandrin, P. (1999), *Time-Frequency/
    Time-Scale Analysis*, ch. 4; Auger, F. et al., *Time-Frequency Toolbox*
    (``tfrwv``, ``tfrpwv``, ``tfrspwv``).
    """

    fs_Hz: float
    n_freqs: int = 512
    hop: int = 40
    lag_window_length: int | None = 255
    time_window_length: int | None = 63
    window: str = "hamming"
    band_Hz: tuple[float, float] | None = None
    scale: Scale = "linear"
    backend: Backend = "numpy"
    device: str | None = None

    def __post_init__(self) -> None:
        name = "WignerVille"
        check_fs(name, self.fs_Hz)
        check_positive_int(name, "n_freqs", self.n_freqs, MAX_BINS)
        if self.n_freqs % 2:
            raise ValueError(f"{name}.n_freqs = {self.n_freqs!r} must be even")
        check_positive_int(name, "hop", self.hop)
        if self.lag_window_length is not None:
            check_odd_length(name, "lag_window_length", self.lag_window_length)
            if self.lag_window_length > self.n_freqs - 1:
                raise ValueError(f"{name}.lag_window_length = {self.lag_window_length!r} must be at most "
                                 f"n_freqs - 1 = {self.n_freqs - 1} (lags |tau| < n_freqs / 2)")
        if self.time_window_length is not None:
            check_odd_length(name, "time_window_length", self.time_window_length)
            if self.lag_window_length is None:
                raise ValueError(f"{name}.time_window_length = {self.time_window_length!r} needs a "
                                 "lag_window_length too (a smoothed pseudo WVD)")
        check_window(name, self.window, 3)
        check_band(name, "band_Hz", self.band_Hz, self.fs_Hz)
        check_scale(name, self.scale)
        check_backend(name, self.backend, self.device)

    @property
    def frequencies_Hz(self) -> np.ndarray:
        """All K bin frequencies [Hz] (before the band crop)."""
        return np.arange(self.n_freqs) * self.fs_Hz / (2.0 * self.n_freqs)

    def time_points(self, n: int) -> np.ndarray:
        """Sample indices of the output time points for a signal of n samples."""
        count = n // self.hop
        if count < 1:
            raise ValueError(f"the signal has {n} samples, fewer than WignerVille.hop = {self.hop}")
        return self.hop // 2 + self.hop * np.arange(count)

    @property
    def lag_window(self) -> np.ndarray:
        """h on tau = -L..L."""
        if self.lag_window_length is None:
            return np.ones(self.n_freqs - 1)
        return signal.get_window(self.window, self.lag_window_length, fftbins=False)

    @property
    def time_window(self) -> np.ndarray:
        """g on u = -M..M, normalized to unit sum."""
        if self.time_window_length is None:
            return np.ones(1)
        g = signal.get_window(self.window, self.time_window_length, fftbins=False)
        return g / g.sum()

    def distribution(self, x: np.ndarray) -> np.ndarray:
        """W itself in float64, ``(*batch, n_freq, n_time)``, band-cropped, linear (no scale)."""
        x = as_signals(x)
        n = x.shape[-1]
        points = self.time_points(n)
        flat = x.reshape(-1, n)
        if self.backend == "torch":
            w = _torch_wvd(flat, points, self.lag_window, self.time_window, self.n_freqs, self.hop, self.device)
        else:
            w = _cpu_wvd(flat, points, self.lag_window, self.time_window, self.n_freqs)
        w = np.swapaxes(w, -1, -2)[:, crop(self.frequencies_Hz, self.band_Hz)]
        return w.reshape(x.shape[:-1] + w.shape[1:])

    def __call__(self, x: np.ndarray) -> Feature:
        w = self.distribution(x)
        if self.scale == "dB":
            top = np.maximum(w.max(axis=(-1, -2), keepdims=True), 1e-300)
            w = 10.0 * np.log10(np.maximum(w, 1e-30 * top))
        freq = self.frequencies_Hz[crop(self.frequencies_Hz, self.band_Hz)]
        time = self.time_points(np.shape(x)[-1]) / self.fs_Hz
        return Feature(w.astype(np.float32), {"frequency_Hz": freq, "time_s": time})


_CHUNK_SIGNALS = 16
"""Signals per call of the compiled kernel: bounds the memory of the half-spectra for large batches."""


def _cpu_wvd(x: np.ndarray, points: np.ndarray, h: np.ndarray, g: np.ndarray, k: int) -> np.ndarray:
    """W at ``points`` for real signals x (B, N): (B, n_points, k), float64."""
    lag, m = len(h) // 2, len(g) // 2
    pad = lag + m
    out = np.empty((x.shape[0], len(points), k))
    for c in range(0, x.shape[0], _CHUNK_SIGNALS):
        zp = np.pad(signal.hilbert(x[c: c + _CHUNK_SIGNALS], axis=-1), ((0, 0), (pad, pad)))
        half = np.zeros((zp.shape[0], len(points), k // 2 + 1), dtype=complex)
        zr, zi, starts = np.ascontiguousarray(zp.real), np.ascontiguousarray(zp.imag), points + pad - m
        over_pieces(_lag_products, zp.shape[0], len(points),
                    lambda b, first, stop, zr=zr, zi=zi, starts=starts, half=half: (
                        zr[b], zi[b], starts, h[lag:], g, half[b], first, stop))
        # The sum over tau = -L..L of a Hermitian sequence is real: one half-spectrum FFT.
        out[c: c + zp.shape[0]] = np.fft.hfft(half, n=k, axis=-1)
    return out


@entry_kernel(fastmath={"contract"}, nogil=True)
def _lag_products(zr, zi, starts, h, g, out, first, stop):
    """out[i, tau] = h[tau] sum_u g[u] z[j + tau] z*[j - tau], j = starts[i] + u, for tau = 0 .. len(h) - 1 and
    the points first <= i < stop of one signal.

    z = zr + j zi, zero-padded so that every index is inside. A batch runs
    its (signal, points) pieces on the kernel threads (``over_pieces``); the
    inner loop runs over the lags, independent sums the compiler vectorizes,
    and each sum adds its terms in the same order always.
    """
    lags = h.size
    acc_r = np.empty(lags)
    acc_i = np.empty(lags)
    for i in range(first, stop):
        acc_r[:] = 0.0
        acc_i[:] = 0.0
        for u in range(g.size):
            j = starts[i] + u
            w = g[u]
            for tau in range(lags):
                ar, ai = zr[j + tau], zi[j + tau]
                cr, ci = zr[j - tau], zi[j - tau]
                acc_r[tau] += w * (ar * cr + ai * ci)
                acc_i[tau] += w * (ai * cr - ar * ci)
        for tau in range(lags):
            out[i, tau] = complex(acc_r[tau] * h[tau], acc_i[tau] * h[tau])


def _torch_wvd(x: np.ndarray, points: np.ndarray, h: np.ndarray, g: np.ndarray, k: int, hop: int,
               device: str | None) -> np.ndarray:
    """The same as ``_cpu_wvd``, in torch float64 on ``device``: (B, n_points, k)."""
    import torch

    dev = torch_device(device)
    lag, m = len(h) // 2, len(g) // 2
    n = x.shape[-1]
    width = (len(points) - 1) * hop + len(g)
    j0 = int(points[0]) - m + lag + m  # index in the padded signal of the first kernel position
    gain = torch.zeros(n, dtype=torch.float64, device=dev)  # analytic signal, as scipy.signal.hilbert
    gain[0] = 1.0
    gain[1:(n + 1) // 2] = 2.0
    if n % 2 == 0:
        gain[n // 2] = 1.0
    gt = torch.as_tensor(g, dtype=torch.float64, device=dev)
    ht = torch.as_tensor(h[lag:], dtype=torch.float64, device=dev)
    # Chunks of signals bound the memory: the kernel is (chunk, 2 (lag + 1), width) float64, <= 256 MB.
    chunk = max(1, 2**28 // (2 * (lag + 1) * width * 8))
    out = []
    for start in range(0, x.shape[0], chunk):
        xs = torch.as_tensor(x[start: start + chunk], dtype=torch.float64, device=dev)
        z = torch.nn.functional.pad(torch.fft.ifft(torch.fft.fft(xs, dim=-1) * gain, dim=-1), (lag + m, lag + m + hop))
        re, im = z.real.contiguous(), z.imag.contiguous()
        b = xs.shape[0]
        kernel = torch.empty((b, 2, lag + 1, width), dtype=torch.float64, device=dev)
        for tau in range(lag + 1):
            # z(j + tau) z*(j - tau) in real arithmetic: contiguous slices, one pass per lag.
            ar, ai = re[:, j0 + tau: j0 + tau + width], im[:, j0 + tau: j0 + tau + width]
            br, bi = re[:, j0 - tau: j0 - tau + width], im[:, j0 - tau: j0 - tau + width]
            kernel[:, 0, tau] = ar * br + ai * bi
            kernel[:, 1, tau] = ai * br - ar * bi
        # Time smoothing at the output points only: windows of Lg every hop positions (a view), times g.
        # (torch's conv1d with a stride measured 10x slower on the CPU in float64.)
        smooth = kernel.unfold(-1, len(g), hop) @ gt
        lags = torch.complex(smooth[:, 0], smooth[:, 1]).transpose(1, 2) * ht
        half = torch.zeros((b, len(points), k // 2 + 1), dtype=torch.complex128, device=dev)
        half[..., : lag + 1] = lags
        out.append(torch.fft.hfft(half, n=k, dim=-1).cpu().numpy())
    return np.concatenate(out)

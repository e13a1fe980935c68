"""Quick looks for users: one channel's signal, spectrum, STFT, SWVD and order spectrum in one figure.

``quicklook`` takes what a user has in hand: a simulated ``Response``, a
sample of a built dataset (a split from ``open_split`` and an index; the
recipe must store the signals), a measured ``Record`` (``read_record``) or a
plain array with its rate. The maps are the package's own features
(``Spectrum``, ``STFT``, ``WignerVille``, ``OrderSpectrum``), in dB, so the
figure shows what a model would read. It returns a matplotlib ``Figure``
(no display needed: ``fig.savefig("look.png")``)::

    from gear_env import Scenario, simulate
    from gear_env.plot import quicklook

    quicklook(simulate(Scenario()), channel="y1").savefig("look.png")
    quicklook(open_split("results/data/quick", "test"), 3)           # sample 3, its first channel
    quicklook(read_record("record.csv"), fs_Hz=20000, tacho_times_s=pulses)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["PANELS", "quicklook"]

PANELS = ("signal", "spectrum", "stft", "swvd", "order")
"""The panels ``quicklook`` can draw, in order; ``order`` needs the tachometer's pulses."""

_MAX_SWVD_SAMPLES = 1 << 15
"""The SWVD is drawn over at most this many samples (1.6 s at 20 kHz): its cost grows with the length."""


def quicklook(source: Any, index: int | None = None, *, channel: int | str = 0, fs_Hz: float | None = None,
              tacho_times_s: np.ndarray | None = None, panels: tuple[str, ...] | None = None) -> Figure:
    """One channel of ``source`` as a figure of ``panels`` (default: every one of ``PANELS`` that applies).

    Args:
        source: a ``Response``, a ``DatasetSplit`` (with ``index``), a ``Record`` or a 1-D array.
        index: the sample of a ``DatasetSplit``.
        channel: the channel's name or index.
        fs_Hz: the sampling rate [Hz]: needed for an array, and for a record that carries none.
        tacho_times_s: pulse times [s] for the order spectrum (a response and a dataset sample bring theirs).
        panels: a subset of ``PANELS``.
    """
    x, fs, tacho, title = _signal(source, index, channel, fs_Hz, tacho_times_s)
    chosen = tuple(p for p in PANELS if p != "order" or tacho is not None) if panels is None else tuple(panels)
    unknown = [p for p in chosen if p not in PANELS]
    if unknown or not chosen:
        raise ValueError(f"panels = {panels!r} must be some of {PANELS}")
    if "order" in chosen and tacho is None:
        raise ValueError("panels: 'order' needs the tachometer's pulses: give tacho_times_s")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 2.3 * len(chosen)))
    axes = fig.subplots(len(chosen), 1, squeeze=False)[:, 0]
    for ax, panel in zip(axes, chosen, strict=True):
        _DRAW[panel](ax, x, fs, tacho)
    axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def _signal(source, index, channel, fs_Hz, tacho) -> tuple[np.ndarray, float, np.ndarray | None, str]:
    """(samples, rate, pulses or None, a title) of the channel asked for."""
    from gear_env.data.read import DatasetSplit
    from gear_env.records import Record
    from gear_env.simulation import Response

    if index is not None and not isinstance(source, DatasetSplit):
        raise ValueError(f"index = {index!r} applies to a dataset split (open_split) only")
    if isinstance(source, Response):
        names = list(source.scenario.sensor.channels)
        row = _row(channel, names)
        fs = source.scenario.sensor.sample_rate_Hz
        labels = source.scenario.labels
        return (source.acceleration[row], fs, source.tacho_times_s if tacho is None else tacho,
                f"simulated {names[row]}: {labels['fault_type']}, {labels['load_family']} load")
    if isinstance(source, DatasetSplit):
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(source):
            raise ValueError(f"index = {index!r} must be a sample of the split {source.name!r}: 0 .. "
                             f"{len(source) - 1}")
        names = list(source.store.manifest["channels"])
        row = _row(channel, names)
        x = np.asarray(source.signals[index][row], dtype=np.float64)
        labels = source.scenario(index).labels
        return (x, float(source.store.manifest["sample_rate_Hz"]), source.tacho(index) if tacho is None else tacho,
                f"{source.store.path} [{source.name}] {index}, {names[row]}: {labels['fault_type']}, "
                f"{labels['load_family']} load")
    if isinstance(source, Record):
        fs = source.sample_rate_Hz if fs_Hz is None else fs_Hz
        if fs is None:
            raise ValueError(f"fs_Hz: the record {source.path} carries no sampling rate: give fs_Hz")
        return source.channel(channel), float(fs), tacho, f"{source.path}, channel {channel}"
    x = np.asarray(source, dtype=np.float64)
    if x.ndim != 1 or x.size < 16 or fs_Hz is None:
        raise ValueError("source must be a Response, a DatasetSplit with an index, a Record, or a 1-D array of at "
                         f"least 16 samples with fs_Hz; got {type(source).__name__} of shape {np.shape(source)} "
                         f"and fs_Hz = {fs_Hz!r}")
    return x, float(fs_Hz), tacho, f"channel {channel}"


def _row(channel: int | str, names: list[str]) -> int:
    if isinstance(channel, str) and channel in names:
        return names.index(channel)
    if isinstance(channel, int) and not isinstance(channel, bool) and 0 <= channel < len(names):
        return channel
    raise ValueError(f"channel = {channel!r} must be one of {names} or an index 0 .. {len(names) - 1}")


def _signal_panel(ax, x, fs, tacho) -> None:
    t = np.arange(x.size) / fs
    ax.plot(t, x, lw=0.5)
    if tacho is not None:
        for pulse in tacho:
            ax.axvline(pulse, color="0.6", lw=0.4, ls=":")
    ax.set(xlabel="time [s]", ylabel="signal", xlim=(0, t[-1]))


def _spectrum_panel(ax, x, fs, tacho) -> None:
    from gear_env.features import Spectrum

    f = Spectrum(fs_Hz=fs, segment_length=min(4096, x.size))(x)
    ax.plot(f.axes["frequency_Hz"], f.values, lw=0.6)
    ax.set(xlabel="frequency [Hz]", ylabel="amplitude [dB]", xlim=(0, fs / 2))


def _map(ax, values: np.ndarray, x_axis: np.ndarray, y_axis: np.ndarray, xlabel: str, ylabel: str) -> None:
    ax.imshow(values, origin="lower", aspect="auto", extent=(x_axis[0], x_axis[-1], y_axis[0], y_axis[-1]),
              vmin=values.max() - 60.0, vmax=values.max())  # the top 60 dB: the noise floor stays dark
    ax.set(xlabel=xlabel, ylabel=ylabel)


def _stft_panel(ax, x, fs, tacho) -> None:
    from gear_env.features import STFT

    window = min(256, x.size)
    f = STFT(fs_Hz=fs, window_length=window, hop=max(1, window // 4))(x)
    _map(ax, f.values, f.axes["time_s"], f.axes["frequency_Hz"], "time [s]", "STFT: frequency [Hz]")


def _swvd_panel(ax, x, fs, tacho) -> None:
    from gear_env.features import WignerVille

    x = x[:_MAX_SWVD_SAMPLES]
    f = WignerVille(fs_Hz=fs, n_freqs=256, hop=max(1, x.size // 400), lag_window_length=127, time_window_length=31,
                    scale="dB")(x)
    _map(ax, f.values, f.axes["time_s"], f.axes["frequency_Hz"], "time [s]", "SWVD: frequency [Hz]")


def _order_panel(ax, x, fs, tacho) -> None:
    from gear_env.features import OrderSpectrum

    f = OrderSpectrum(samples_per_rev=256, scale="dB")(x, fs, tacho)
    ax.plot(f.axes["order"], f.values, lw=0.6)
    ax.set(xlabel="order [cycles per pinion revolution]", ylabel="amplitude [dB]", xlim=(0, f.axes["order"][-1]))


_DRAW = {"signal": _signal_panel, "spectrum": _spectrum_panel, "stft": _stft_panel, "swvd": _swvd_panel,
         "order": _order_panel}

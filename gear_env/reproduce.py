"""Reproduction of Chaari et al. (2012), Figs. 5-10 and the numbers of Section 3.1."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from gear_env import paper_figures
from gear_env.features import STFT, Spectrum, WignerVille, ridge
from gear_env.physics.dynamics import modal_analysis
from gear_env.physics.faults import ToothBreakage, ToothCrack, ToothSpall, Wear
from gear_env.physics.loads import (
    ConstantLoad,
    DiggingLoad,
    HarmonicLoad,
    RampLoad,
    RandomLoad,
    SawtoothLoad,
    SineLoad,
    SquareLoad,
)
from gear_env.physics.motor import motor_torque, starting_torque
from gear_env.physics.params import Transmission
from gear_env.scenario import CHANNELS, Scenario, SolverSettings
from gear_env.simulation import Response, simulate, simulate_batch

__all__ = ["PAPER", "amplitude_spectrum", "reproduce", "strongest_lines"]

PAPER = {
    "eigenfrequencies_Hz": [0, 696, 795, 1146, 1186, 1399, 1756, 5203],
    "full_load_torque_Nm": 10.0,
    "starting_torque_Nm": 27.0,
    "breakdown_torque_Nm": 32.0,
    "sawtooth_mean_speed_rpm": 1310.0,
    "sawtooth_mean_mesh_frequency_Hz": 436.0,
}
"""Numbers as printed in the paper (Table 2, Section 3.1)."""


EXAMPLE_LOADS = {
    "constant": ConstantLoad(20.5),
    "sawtooth": SawtoothLoad(),
    "sine": SineLoad(mean_Nm=20.0, amplitude_Nm=6.0, frequency_Hz=5.0),
    "square": SquareLoad(low_Nm=14.0, high_Nm=26.0, frequency_Hz=3.0, duty=0.3),
    "harmonics": HarmonicLoad(mean_Nm=20.0, fundamental_Hz=3.0, amplitudes_Nm=(5.0, 2.5, 1.5), phases_rad=(0, 2, 4)),
    "random": RandomLoad(mean_Nm=20.0, deviation_Nm=8.0, bandwidth_Hz=5.0),
    "digging": DiggingLoad(low_Nm=10.0, high_Nm=28.0, frequency_Hz=4.0, rise_fraction=0.85, variation=0.3),
    "ramp": RampLoad(start_Nm=10.0, end_Nm=25.0, start_time_s=0.3, ramp_duration_s=0.2),
}
"""One instance of each load family, for the load-profile figure."""

EXAMPLE_FAULTS = {
    "crack, severity 0.5": ToothCrack("pinion", 3, 0.5),
    "spall, severity 0.8, position 0.3, width 0.3": ToothSpall("pinion", 3, 0.8, position=0.3, width=0.3),
    "breakage, severity 0.5 (tip half gone)": ToothBreakage("pinion", 3, 0.5),
    "breakage, severity 1 (tooth missing)": ToothBreakage("pinion", 3, 1.0),
    "wear, severity 0.1 (all teeth)": Wear(0.1),
}
"""Each fault model on pinion tooth 3, for the mesh-stiffness figure."""

STFT_SETTINGS = dict(window_length=512, hop=64, band_Hz=(0.0, 8000.0))
"""Figs. 11-12: 39 Hz resolution, 3.2 ms hop."""

SWVD_SETTINGS = dict(n_freqs=512, hop=39, lag_window_length=255, time_window_length=63, band_Hz=(0.0, 8000.0))
"""Figs. 13-14: Hamming h of 255 and g of 63 samples, 512 x 512 points for 1 s at 20 kHz (19.5 Hz bins)."""


def amplitude_spectrum(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of the whole record, Hann window (a tone of amplitude A reads A)."""
    feature = Spectrum(fs_Hz=fs, segment_length=x.size, scale="linear")(x)
    return feature.axes["frequency_Hz"], feature.values.astype(float)


def strongest_lines(freq: np.ndarray, spec: np.ndarray, count: int, min_Hz: float = 50.0) -> np.ndarray:
    """Frequencies of the ``count`` largest local maxima of a spectrum above ``min_Hz``."""
    peak = (spec[1:-1] > spec[:-2]) & (spec[1:-1] >= spec[2:]) & (freq[1:-1] >= min_Hz)
    idx = np.flatnonzero(peak) + 1
    return freq[idx[np.argsort(spec[idx])[::-1][:count]]]


def _sidebands(resp: Response, harmonic: int, load_Hz: float) -> dict[str, float]:
    """Amplitude at fgm*h + k f_L (k = -3..3) relative to the largest of them."""
    freq, spec = amplitude_spectrum(resp.channel("y1"), resp.scenario.sensor.sample_rate_Hz)
    centre = harmonic * resp.mean_mesh_frequency_Hz
    df = freq[1]
    out = {}
    for k in range(-3, 4):
        i = int(round((centre + k * load_Hz) / df))
        out[str(k)] = float(spec[max(i - 1, 0): i + 2].max())
    top = max(out.values())
    return {k: v / top for k, v in out.items()}


def _swvd_ridge(resp: Response, harmonic: int) -> tuple[dict, object, np.ndarray, np.ndarray]:
    """SWVD around harmonic x mean fgm (y1), its ridge, and the harmonic expected from the speed."""
    fs = resp.scenario.sensor.sample_rate_Hz
    fgm = resp.mean_mesh_frequency_Hz
    band = (harmonic - 0.5) * fgm, (harmonic + 0.5) * fgm
    settings = SWVD_SETTINGS | dict(n_freqs=1024, band_Hz=band)
    feature = WignerVille(fs_Hz=fs, **settings)(resp.channel("y1"))
    line = ridge(feature, band)
    t = feature.axes["time_s"]
    expected = harmonic * resp.scenario.transmission.gearbox.pinion_teeth * np.interp(t, resp.time_s,
                                                                                      resp.speed_rpm) / 60.0
    # Interior points only: near the ends the windows run off the record.
    edge = (settings["lag_window_length"] + settings["time_window_length"]) / 2 / fs
    inside = (t > t[0] + edge) & (t < t[-1] - edge)
    # Period: the strongest line of the ridge's spectrum, zero-padded 16x to read it between bins.
    n_fft = 16 * int(inside.sum())
    spectrum = np.abs(np.fft.rfft(line[inside] - line[inside].mean(), n=n_fft))
    freq = np.fft.rfftfreq(n_fft, t[1] - t[0])
    k = int(np.argmax(spectrum[1:])) + 1
    bin_Hz = fs / (2 * settings["n_freqs"])
    summary = {
        "swvd.harmonic": harmonic,
        "swvd.band_Hz": list(band),
        "swvd.settings": {k: v for k, v in settings.items() if k != "band_Hz"},
        "swvd.ridge_period_s": float(1.0 / freq[k]),
        "swvd.ridge_min_Hz": float(line[inside].min()),
        "swvd.ridge_max_Hz": float(line[inside].max()),
        "swvd.ridge_percentiles_2_98_Hz": np.percentile(line[inside], [2, 98]).tolist(),
        "swvd.expected_min_Hz": float(expected[inside].min()),
        "swvd.expected_max_Hz": float(expected[inside].max()),
        "swvd.ridge_on_expected_fraction": float(np.mean(np.abs(line - expected)[inside] <= 2 * bin_Hz)),
    }
    return summary, feature, line, expected


def reproduce(out_dir: Path, quick: bool = False) -> dict:
    """Run the paper's two cases, write the figures and ``summary.json``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    tr = Transmission()
    motor = tr.motor
    # Whole load periods (15 Hz), so that means over the signal are cycle means. The paper's integrator and
    # linear mesh.
    duration = 0.2 if quick else 1.0
    newmark = SolverSettings(method="newmark", contact=False)
    sawtooth = Scenario(transmission=tr, load=SawtoothLoad(), duration_s=duration, solver=newmark)
    constant = Scenario(transmission=tr, load=ConstantLoad(20.5), duration_s=duration, solver=newmark)
    resp_const, resp_saw = simulate_batch([constant, sawtooth])
    resp_coupled = simulate(replace(sawtooth, motor_model="coupled"))

    ridge_summary, zoom, line, expected = _swvd_ridge(resp_saw, 3)
    speeds = np.linspace(0.0, motor.synchronous_speed_rpm, 30001)
    torque = motor_torque(motor, speeds)
    modes = modal_analysis(tr.gearbox)
    modes_no_mesh = modal_analysis(tr.gearbox, 0.0)
    freq, spec = amplitude_spectrum(resp_const.channel("y1"), constant.sensor.sample_rate_Hz)
    lines = strongest_lines(freq, spec, 6)
    fgm_const = resp_const.mean_mesh_frequency_Hz
    summary = {
        "quick": quick,
        "duration_s": duration,
        "internal_rate_Hz": resp_saw.internal_rate_Hz,
        "motor.full_load_torque_Nm": float(motor_torque(motor, 1420.0)),
        "motor.starting_torque_Nm": starting_torque(motor),
        "motor.breakdown_torque_Nm": float(torque.max()),
        "motor.breakdown_speed_rpm": float(speeds[torque.argmax()]),
        "sawtooth.mean_speed_rpm": float(resp_saw.speed_rpm.mean()),
        "sawtooth.min_speed_rpm": float(resp_saw.speed_rpm.min()),
        "sawtooth.max_speed_rpm": float(resp_saw.speed_rpm.max()),
        "sawtooth.mean_mesh_frequency_Hz": resp_saw.mean_mesh_frequency_Hz,
        "sawtooth.sidebands_around_3fgm": _sidebands(resp_saw, 3, sawtooth.load.frequency_Hz),
        "coupled.mean_speed_rpm": float(resp_coupled.speed_rpm.mean()),
        "coupled.min_speed_rpm": float(resp_coupled.speed_rpm.min()),
        "coupled.max_speed_rpm": float(resp_coupled.speed_rpm.max()),
        "coupled.mean_mesh_frequency_Hz": resp_coupled.mean_mesh_frequency_Hz,
        "constant.speed_rpm": float(resp_const.speed_rpm.mean()),
        "constant.mesh_frequency_Hz": fgm_const,
        "constant.strongest_lines_Hz": lines.tolist(),
        "constant.strongest_lines_in_mesh_orders": (lines / fgm_const).round(3).tolist(),
        "eigenfrequencies_Hz": modes.frequencies_Hz.tolist(),
        "eigenfrequencies_without_mesh_Hz": modes_no_mesh.frequencies_Hz.tolist(),
        "damping_ratios": [None if np.isnan(z) else float(z) for z in modes.damping_ratios],
        "rms_acceleration_m_s2": {
            name: dict(zip(CHANNELS, np.sqrt((r.acceleration**2).mean(1)).tolist(), strict=True))
            for name, r in (("constant", resp_const), ("sawtooth", resp_saw))
        },
        **ridge_summary,
        "paper.eigenfrequencies_Hz": PAPER["eigenfrequencies_Hz"],
        "paper": PAPER,
    }
    paper_figures.motor_characteristic(speeds, torque, motor, out_dir / "fig05_motor_characteristic.png")
    paper_figures.load_and_speed(resp_saw, out_dir / "fig06_07_load_speed.png")
    paper_figures.mesh_stiffness(resp_saw, resp_const, out_dir / "fig08_mesh_stiffness.png")
    for channel, name in (("y1", "fig09_pinion_bearing.png"), ("y2", "fig10_wheel_bearing.png")):
        paper_figures.bearing_acceleration(resp_const, resp_saw, channel, out_dir / name)
    stft = STFT(fs_Hz=constant.sensor.sample_rate_Hz, scale="dB", **STFT_SETTINGS)
    paper_figures.time_frequency(stft(resp_const.channel("y1")), stft(resp_saw.channel("y1")), "STFT", "dB",
                                 "Figs. 11-12", out_dir / "fig11_12_stft.png")
    swvd = WignerVille(fs_Hz=constant.sensor.sample_rate_Hz, scale="dB", **SWVD_SETTINGS)
    paper_figures.time_frequency(swvd(resp_const.channel("y1")), swvd(resp_saw.channel("y1")), "SWVD", "dB",
                                 "Figs. 13-14", out_dir / "fig13_14_swvd.png")
    paper_figures.swvd_zoom(zoom, line, expected, summary, out_dir / "fig15_swvd_zoom_3fgm.png")
    paper_figures.coupled_vs_quasi_static(resp_saw, resp_coupled, 3, out_dir / "coupled_vs_quasi_static.png")
    paper_figures.load_profiles(EXAMPLE_LOADS, 1.0, out_dir / "load_profiles.png")
    paper_figures.fault_stiffness(tr.gearbox, EXAMPLE_FAULTS, out_dir / "fault_stiffness.png")
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary

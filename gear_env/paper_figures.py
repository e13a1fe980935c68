"""The paper reproduction's figures (matplotlib, written to PNG files; no display needed); quick looks for
users are in ``gear_env.plot``."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gear_env.physics.params import Motor  # noqa: E402

__all__ = [
    "bearing_acceleration",
    "coupled_vs_quasi_static",
    "fault_stiffness",
    "load_and_speed",
    "load_profiles",
    "mesh_stiffness",
    "motor_characteristic",
    "swvd_zoom",
    "time_frequency",
]


def _save(fig: plt.Figure, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _spectrum(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    from gear_env.reproduce import amplitude_spectrum

    return amplitude_spectrum(x, fs)


def motor_characteristic(speeds: np.ndarray, torque: np.ndarray, motor: Motor, path: Path) -> None:
    """Fig. 5: torque-speed characteristic with the stable branch marked."""
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(speeds, torque, "k")
    stable = speeds >= motor.synchronous_speed_rpm * (1 - motor.breakdown_slip)
    ax.plot(speeds[stable], torque[stable], "C0", lw=3, label="stable branch")
    ax.axhline(motor.full_load_torque_Nm, color="C1", ls="--", label="full load 10 N m")
    ax.set(xlabel="motor speed [rpm]", ylabel="motor torque [N m]", title="Fig. 5: motor characteristic")
    ax.legend()
    ax.grid(alpha=0.3)
    _save(fig, path)


def load_and_speed(resp, path: Path) -> None:
    """Figs. 6-7: load profile and quasi-static motor speed (first 0.2 s)."""
    n = min(resp.time_s.size, int(0.2 * resp.scenario.sensor.sample_rate_Hz))
    fig, axes = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    axes[0].plot(resp.time_s[:n], resp.load_Nm[:n])
    axes[0].set(ylabel="load [N m]", title="Fig. 6: load (sawtooth 10 -> 31.5 N m, 15 Hz)")
    axes[1].plot(resp.time_s[:n], resp.speed_rpm[:n], "C3")
    axes[1].set(xlabel="time [s]", ylabel="motor speed [rpm]", title="Fig. 7: motor speed")
    for ax in axes:
        ax.grid(alpha=0.3)
    _save(fig, path)


def mesh_stiffness(resp_saw, resp_const, path: Path) -> None:
    """Fig. 8: Kg over non-dimensional time and the spectrum of its variable part."""
    fs = resp_saw.scenario.sensor.sample_rate_Hz
    fgm = resp_saw.mean_mesh_frequency_Hz
    fig, axes = plt.subplots(2, 1, figsize=(7, 6))
    n = int(0.07 * fs)
    axes[0].step(resp_saw.time_s[:n] * fgm, resp_saw.mesh_stiffness_N_per_m[:n] / 1e8, where="post", lw=0.8)
    axes[0].set(xlabel="t / Tgm", ylabel="Kg [1e8 N/m]", title="Fig. 8a: mesh stiffness, sawtooth load")
    for resp, label in ((resp_const, "constant load"), (resp_saw, "sawtooth load")):
        kg = resp.mesh_stiffness_N_per_m
        f, s = _spectrum(kg - kg.mean(), fs)
        axes[1].plot(f / resp.mean_mesh_frequency_Hz, s / 1e8, lw=0.8, label=label)
    axes[1].set(xlim=(0, 6), xlabel="f / fgm", ylabel="amplitude [1e8 N/m]",
                title="Fig. 8b: spectrum of the variable part of Kg")
    axes[1].legend()
    for ax in axes:
        ax.grid(alpha=0.3)
    _save(fig, path)


def bearing_acceleration(resp_const, resp_saw, channel: str, path: Path) -> None:
    """Figs. 9-10: bearing acceleration and spectrum, constant vs sawtooth load."""
    block = "pinion" if channel.endswith("1") else "wheel"
    fig, axes = plt.subplots(2, 2, figsize=(11, 6))
    for col, (resp, label) in enumerate(((resp_const, "constant load 20.5 N m"), (resp_saw, "sawtooth load"))):
        x = resp.channel(channel)
        fs = resp.scenario.sensor.sample_rate_Hz
        n = min(x.size, int(0.2 * fs))
        axes[0, col].plot(resp.time_s[:n], x[:n], lw=0.5)
        axes[0, col].set(xlabel="time [s]", ylabel=f"{channel} acceleration [m/s^2]", title=f"{block} bearing, {label}")
        f, s = _spectrum(x, fs)
        axes[1, col].plot(f, s, lw=0.6)
        fgm = resp.mean_mesh_frequency_Hz
        for h in range(1, 13):
            axes[1, col].axvline(h * fgm, color="0.8", lw=0.5, zorder=0)
        axes[1, col].set(xlim=(0, 6000), xlabel="frequency [Hz] (grey: multiples of the mean fgm)",
                         ylabel="amplitude [m/s^2]")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    fig.suptitle(f"Fig. {9 if block == 'pinion' else 10}: {block} bearing acceleration ({channel})")
    _save(fig, path)


def load_profiles(profiles: dict, duration_s: float, path: Path, seed: int = 0) -> None:
    """One panel per load family over ``duration_s`` (random ones realized from ``seed``)."""
    from gear_env.physics.loads import LOAD_KINDS

    t = np.linspace(0.0, duration_s, 4001)
    fig, axes = plt.subplots(4, 2, figsize=(10, 9), sharex=True)
    for ax, (name, profile) in zip(axes.ravel(), profiles.items(), strict=True):
        signal = profile.realize(np.random.default_rng(seed), 0.0, duration_s)
        ax.plot(t, signal(t), lw=1.0)
        ax.axhline(profile.peak_Nm, color="C3", ls=":", lw=0.8)
        ax.set(ylabel="load [N m]", title=f"{LOAD_KINDS[name].__name__} ('{name}')")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set(xlabel="time [s]")
    fig.suptitle("Load profiles (dotted: peak bound checked against the motor's breakdown torque)")
    _save(fig, path)


def fault_stiffness(gearbox, faults: dict, path: Path) -> None:
    """Kg over the mesh cycles around the faulty tooth, healthy vs each fault model."""
    from gear_env.physics.mesh import MeshStiffness

    healthy = MeshStiffness.from_gearbox(gearbox)
    phase = np.linspace(0.0, 8.0, 8001)
    fig, axes = plt.subplots(len(faults), 1, figsize=(8, 1.9 * len(faults)), sharex=True)
    for ax, (label, fault) in zip(axes, faults.items(), strict=True):
        kg = MeshStiffness.from_gearbox(gearbox, [fault]).sample(phase)
        ax.plot(phase, healthy.sample(phase) / 1e8, color="0.6", lw=2.5, label="healthy")
        ax.plot(phase, kg / 1e8, "C3", lw=1.0, label=label)
        ax.set(ylabel="Kg [1e8 N/m]", ylim=(-0.1, 2.7))
        ax.legend(loc="lower right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set(xlabel="mesh phase [mesh cycles] (the faulty tooth's pair is in contact for [3, 3 + c))")
    fig.suptitle("Mesh stiffness with each fault model on tooth 3 (repeats once per revolution of its wheel)")
    _save(fig, path)


def coupled_vs_quasi_static(resp_q, resp_c, harmonic: int, path: Path) -> None:
    """Speed and spectrum around a mesh harmonic: quasi-static (paper) vs coupled motor."""
    fs = resp_q.scenario.sensor.sample_rate_Hz
    n = min(resp_q.time_s.size, int(0.2 * fs))
    fig, axes = plt.subplots(2, 1, figsize=(8, 7))
    band = (harmonic - 0.5) * resp_q.mean_mesh_frequency_Hz, (harmonic + 0.5) * resp_q.mean_mesh_frequency_Hz
    top = 0.0
    for resp, label in ((resp_q, "quasi-static (paper)"), (resp_c, "coupled motor")):
        axes[0].plot(resp.time_s[:n], resp.speed_rpm[:n], lw=0.9, label=label)
        f, spec = _spectrum(resp.channel("y1"), fs)
        axes[1].plot(f, spec, lw=0.8, label=label)
        top = max(top, spec[(f > band[0]) & (f < band[1])].max())
    axes[0].set(xlabel="time [s]", ylabel="motor speed [rpm]", title="Motor speed, sawtooth 10 -> 31.5 N m, 15 Hz")
    axes[1].set(xlim=band, ylim=(0, 1.1 * top), xlabel="frequency [Hz]",
                ylabel="y1 amplitude [m/s^2]", title=f"Pinion bearing spectrum around {harmonic} x fgm")
    for ax in axes:
        ax.legend()
        ax.grid(alpha=0.3)
    _save(fig, path)


def time_frequency(feat_const, feat_saw, name: str, unit: str, figures: str, path: Path) -> None:
    """Figs. 11-14: a time-frequency map of y1, constant vs sawtooth load (same colour scale)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    fig.suptitle(f"{figures}: {name} of the pinion bearing acceleration (y1)")
    top = max(float(feat_const.values.max()), float(feat_saw.values.max()))
    for ax, feat, label in ((axes[0], feat_const, "constant load 20.5 N m"), (axes[1], feat_saw, "sawtooth load")):
        image = ax.imshow(feat.values, origin="lower", aspect="auto", extent=feat.extent(), vmin=top - 50, vmax=top,
                          interpolation="nearest")
        ax.set(xlabel="time [s]", ylabel="frequency [Hz]", title=label)
    fig.colorbar(image, ax=axes, label=f"{name} [{unit}], top 50 dB")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def swvd_zoom(feature, line: np.ndarray, expected: np.ndarray, summary: dict, path: Path) -> None:
    """Fig. 15: SWVD around 3 x fgm under the sawtooth, with its ridge and the harmonic expected from the speed."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    v = feature.values
    db = 10.0 * np.log10(np.maximum(v, 1e-5 * v.max()))
    ax.imshow(db, origin="lower", aspect="auto", extent=feature.extent(), vmin=db.max() - 40, vmax=db.max(),
              interpolation="nearest")
    t = feature.axes["time_s"]
    ax.plot(t, expected, "w--", lw=1.0, label="3 x Z1 x speed / 60 (expected harmonic)")
    ax.plot(t, line, "r.", ms=2, label="ridge: maximum in the band")
    ax.set(xlabel="time [s]", ylabel="frequency [Hz]", xlim=(t[0], min(t[-1], t[0] + 0.34)),
           title=f"Fig. 15: SWVD around 3 x fgm, sawtooth load (ridge on the harmonic "
                 f"{100 * summary['swvd.ridge_on_expected_fraction']:.0f} % of the time)")
    ax.legend(loc="upper right", fontsize=8)
    _save(fig, path)

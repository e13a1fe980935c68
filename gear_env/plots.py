"""Figures (matplotlib, written to PNG files; no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gear_env.physics.params import Motor  # noqa: E402

__all__ = ["bearing_acceleration", "load_and_speed", "mesh_stiffness", "motor_characteristic"]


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

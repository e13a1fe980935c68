"""Scenario -> Response: the whole simulation chain.

load T_L(t) -> motor torque T_M(t) -> quasi-static speed n(t) (motor
characteristic) -> mesh phase phi(t) -> Kg(phi) -> integration of
M q'' + C q' + K(t) q = T(t) at a fine internal step -> anti-alias filter
and decimation to the sensor rate.

Start-up: the run begins ``warmup_s`` before t = 0 in static equilibrium
under the mean mesh stiffness; the start-up transient of that interval is
discarded. The mesh phase is 0 at t = 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from gear_env.physics.decimate import FINAL_FACTOR, Decimator
from gear_env.physics.dynamics import ModalForm, modal_analysis
from gear_env.physics.exact import exact_velocities
from gear_env.physics.loads import ConstantLoad, LoadProfile, SawtoothLoad
from gear_env.physics.mesh import MeshStiffness, mesh_phase
from gear_env.physics.motor import LoadSide, MotorStallError, motor_torque_from_load, running_speed
from gear_env.physics.newmark import check_newmark_parameters, newmark_batch, steps_per_output
from gear_env.physics.params import Transmission, check_range

__all__ = ["CHANNELS", "Method", "Response", "Scenario", "SolverSettings", "simulate", "simulate_batch"]

Method = Literal["newmark", "exact"]
CHANNELS = ("x1", "y1", "x2", "y2")
"""Acceleration channels: pinion bearing block (1) and wheel bearing block (2)."""


@dataclass(frozen=True)
class SolverSettings:
    """How the equations of motion are integrated.

    Attributes:
        method: ``"newmark"`` (implicit Newmark, compiled and batched) or
            ``"exact"`` (exponential propagation split at every stiffness
            switch: the reference, exact up to roundoff, one scenario at a time).
        beta, gamma: Newmark parameters; the default average-acceleration
            rule (1/4, 1/2) is unconditionally stable and adds no numerical
            damping. Must satisfy gamma >= 1/2, beta >= (gamma + 1/2)^2 / 4.
        max_frequency_error: accuracy criterion for the internal step: the
            relative frequency error Newmark makes on the highest
            eigenfrequency of the stiffest system (Kg = Kgmax) [-]. The step is
            the largest with an integer number of steps per output sample
            (a multiple of 4) that meets it.
        warmup_s: simulated time before t = 0 whose start-up transient is
            discarded [s].
    """

    method: Method = "newmark"
    beta: float = 0.25
    gamma: float = 0.5
    max_frequency_error: float = 5e-5
    warmup_s: float = 0.1

    def __post_init__(self) -> None:
        if self.method not in get_args(Method):
            raise ValueError(f"SolverSettings.method = {self.method!r} must be one of {get_args(Method)}")
        check_newmark_parameters(self.beta, self.gamma)
        check_range("SolverSettings", "max_frequency_error", self.max_frequency_error, 0.0, 0.1, low_open=True)
        check_range("SolverSettings", "warmup_s", self.warmup_s, 0.0)


@dataclass(frozen=True)
class Scenario:
    """Everything that decides one simulated run.

    Attributes:
        transmission: motor and gear stage parameters.
        load: the load profile T_L(t).
        duration_s: length of the output signal [s].
        sample_rate_Hz: sensor sampling rate [Hz].
        load_side: where the load torque acts (see ``LoadSide``); ``"motor"``
            is the paper-reproduction setting.
        solver: integration settings.
    """

    transmission: Transmission = Transmission()
    load: LoadProfile = SawtoothLoad()
    duration_s: float = 1.0
    sample_rate_Hz: float = 20000.0
    load_side: LoadSide = "motor"
    solver: SolverSettings = SolverSettings()

    def __post_init__(self) -> None:
        if not isinstance(self.transmission, Transmission):
            raise ValueError(f"Scenario.transmission = {self.transmission!r} must be a Transmission")
        if not isinstance(self.load, ConstantLoad | SawtoothLoad):
            raise ValueError(f"Scenario.load = {self.load!r} must be a load profile")
        if not isinstance(self.solver, SolverSettings):
            raise ValueError(f"Scenario.solver = {self.solver!r} must be SolverSettings")
        check_range("Scenario", "duration_s", self.duration_s, 0.0, low_open=True)
        check_range("Scenario", "sample_rate_Hz", self.sample_rate_Hz, 0.0, low_open=True)
        if round(self.duration_s * self.sample_rate_Hz) < 2:
            raise ValueError(
                f"Scenario.duration_s = {self.duration_s!r} gives fewer than 2 samples at "
                f"sample_rate_Hz = {self.sample_rate_Hz!r}"
            )
        peak = float(motor_torque_from_load(self.load.peak_Nm, self.transmission.gearbox, self.load_side))
        tb = self.transmission.motor.breakdown_torque_Nm
        if peak > tb:
            raise MotorStallError(
                f"Scenario.load peaks at {self.load.peak_Nm:g} N m ({peak:g} N m at the motor with "
                f"load_side = {self.load_side!r}), above the motor's breakdown torque {tb:g} N m: "
                "the motor would stall"
            )

    @property
    def num_samples(self) -> int:
        """Number of output samples."""
        return int(round(self.duration_s * self.sample_rate_Hz))

    @property
    def steps_per_sample(self) -> int:
        """Internal integration steps per output sample (from the accuracy criterion)."""
        gb = self.transmission.gearbox
        f_top = float(modal_analysis(gb, gb.mesh_stiffness_max_N_per_m).frequencies_Hz.max())
        r = steps_per_output(f_top, self.sample_rate_Hz, self.solver.beta, self.solver.gamma,
                             self.solver.max_frequency_error)
        return FINAL_FACTOR * math.ceil(r / FINAL_FACTOR)


@dataclass(frozen=True)
class Response:
    """Signals of one run, at the sensor rate.

    Attributes:
        scenario: the scenario that produced it.
        time_s: (n,) sample times [s], starting at 0.
        load_Nm: (n,) load profile value T_L [N m].
        motor_torque_Nm: (n,) motor torque T_M [N m].
        speed_rpm: (n,) motor (= pinion) speed [rpm].
        mesh_phase: (n,) mesh phase [mesh cycles], 0 at t = 0.
        mesh_stiffness_N_per_m: (n,) Kg at the sample times [N/m].
        acceleration: (4, n) bearing-block accelerations [m/s^2], rows as
            ``CHANNELS`` (x1, y1: pinion block; x2, y2: wheel block).
        internal_rate_Hz: the integration rate [Hz].
    """

    scenario: Scenario
    time_s: np.ndarray
    load_Nm: np.ndarray
    motor_torque_Nm: np.ndarray
    speed_rpm: np.ndarray
    mesh_phase: np.ndarray
    mesh_stiffness_N_per_m: np.ndarray
    acceleration: np.ndarray
    internal_rate_Hz: float = field(default=0.0)

    def channel(self, name: str) -> np.ndarray:
        """One acceleration channel by name (``"x1"``, ``"y1"``, ``"x2"``, ``"y2"``)."""
        if name not in CHANNELS:
            raise ValueError(f"channel = {name!r} must be one of {CHANNELS}")
        return self.acceleration[CHANNELS.index(name)]

    @property
    def mean_mesh_frequency_Hz(self) -> float:
        """Z1 times the mean pinion speed in rev/s [Hz]."""
        return float(self.scenario.transmission.gearbox.pinion_teeth * self.speed_rpm.mean() / 60.0)


class _Timeline:
    """Internal grid shared by a batch: index i is at t = (i - first_output) dt."""

    def __init__(self, scenario: Scenario):
        self.factor = scenario.steps_per_sample
        self.rate = scenario.sample_rate_Hz * self.factor
        self.dt = 1.0 / self.rate
        self.count = scenario.num_samples
        span = Decimator(self.factor, scenario.sample_rate_Hz, 10**9, self.count).span
        warm = max(math.ceil(scenario.solver.warmup_s * self.rate), span)
        self.first_output = self.factor * math.ceil(warm / self.factor)
        self.size = self.first_output + (self.count - 1) * self.factor + span + 1


class _Drive:
    """Load, torque, speed, phase and Kg of each scenario on the internal grid."""

    def __init__(self, scenarios: Sequence[Scenario], timeline: _Timeline):
        self.scenarios = scenarios
        self.timeline = timeline
        self.meshes = [MeshStiffness.from_gearbox(s.transmission.gearbox) for s in scenarios]
        # Phase at index 0 such that the phase is 0 at t = 0 (index first_output).
        warm = self.evaluate(np.arange(timeline.first_output + 1), np.zeros(len(scenarios)))
        self.phase0 = -warm["phase"][:, -1]

    def evaluate(self, idx: np.ndarray, phase_first: np.ndarray) -> dict[str, np.ndarray]:
        """Signals at the consecutive indices ``idx``; ``phase_first`` is the phase at idx[0]."""
        tl = self.timeline
        t = (idx - tl.first_output) * tl.dt
        out: dict[str, list[np.ndarray]] = {"load": [], "torque": [], "speed": [], "phase": []}
        for s, p0 in zip(self.scenarios, phase_first, strict=True):
            gb = s.transmission.gearbox
            load = s.load(t)
            torque = motor_torque_from_load(load, gb, s.load_side)
            speed = running_speed(s.transmission.motor, torque)
            out["load"].append(load)
            out["torque"].append(torque)
            out["speed"].append(speed)
            out["phase"].append(p0 + mesh_phase(speed, tl.dt, gb.pinion_teeth))
        return {k: np.stack(v) for k, v in out.items()} | {"t": t}

    def step_stiffness(self, phase: np.ndarray) -> np.ndarray:
        """Kg averaged over each step's cell [i - 1/2, i + 1/2] for the inner points.

        ``phase`` holds indices i - 1 .. j + 1; the result covers i .. j.
        Averaging (rather than sampling) Kg places a stiffness switch inside a
        step at its exact fraction of the step.
        """
        half = 0.5 * (phase[:, 1:] + phase[:, :-1])
        return np.stack([m.average(h[:-1], h[1:]) for m, h in zip(self.meshes, half, strict=True)])


def simulate(scenario: Scenario) -> Response:
    """Simulate one scenario (see ``simulate_batch``)."""
    return simulate_batch([scenario])[0]


def simulate_batch(scenarios: Sequence[Scenario], block_steps: int | None = None) -> list[Response]:
    """Simulate scenarios of equal duration, sampling rate and solver settings.

    Newmark runs all of them through one compiled kernel call per block of
    internal steps (parallel over scenarios); memory stays bounded by the
    block size whatever the duration.

    Args:
        scenarios: the runs; they may differ in transmission and load.
        block_steps: internal steps per block (default: about 2**22 values
            per array across the batch).
    """
    scenarios = list(scenarios)
    if not scenarios:
        raise ValueError("scenarios is empty: nothing to simulate")
    ref = scenarios[0]
    for i, s in enumerate(scenarios):
        if not isinstance(s, Scenario):
            raise ValueError(f"scenarios[{i}] = {s!r} must be a Scenario")
        for name in ("duration_s", "sample_rate_Hz", "solver"):
            if getattr(s, name) != getattr(ref, name):
                raise ValueError(
                    f"scenarios[{i}].{name} = {getattr(s, name)!r} differs from scenarios[0].{name} = "
                    f"{getattr(ref, name)!r}: a batch shares one time grid"
                )
    timeline = _Timeline(ref)
    drive = _Drive(scenarios, timeline)
    if ref.solver.method == "exact":
        acc, signals = _run_exact(scenarios, drive)
    else:
        acc, signals = _run_newmark(scenarios, drive, block_steps)
    meshes = drive.meshes
    return [
        Response(
            scenario=s,
            time_s=np.arange(timeline.count) / s.sample_rate_Hz,
            load_Nm=signals["load"][b],
            motor_torque_Nm=signals["torque"][b],
            speed_rpm=signals["speed"][b],
            mesh_phase=signals["phase"][b],
            mesh_stiffness_N_per_m=meshes[b].sample(signals["phase"][b]),
            acceleration=acc[b],
            internal_rate_Hz=timeline.rate,
        )
        for b, s in enumerate(scenarios)
    ]


def _output_samples(values: dict[str, np.ndarray], idx: np.ndarray, timeline: _Timeline,
                    store: dict[str, list[np.ndarray]]) -> None:
    rel = idx - timeline.first_output
    pick = (rel >= 0) & (rel % timeline.factor == 0) & (rel < timeline.count * timeline.factor)
    for k in ("load", "torque", "speed", "phase"):
        store[k].append(values[k][:, pick])


def _run_newmark(scenarios: Sequence[Scenario], drive: _Drive, block_steps: int | None):
    tl = drive.timeline
    modal = [ModalForm.from_gearbox(s.transmission.gearbox) for s in scenarios]
    lam, c, u, g = (np.stack([getattr(m, k) for m in modal]) for k in ("lam", "c", "u", "g"))
    cm = np.array([m.mesh_damping for m in modal])
    rows = np.stack([m.bearing_rows for m in modal])
    nb = len(scenarios)
    block = block_steps or max(4096, 2**22 // nb)

    # Index 0: static equilibrium under the mean Kg, with the acceleration
    # consistent with the Kg of the first cell (its left half extrapolated).
    first = drive.evaluate(np.arange(0, 2), drive.phase0)
    p = first["phase"]
    kg0 = [m.average(p[b, 0] - 0.5 * (p[b, 1] - p[b, 0]), 0.5 * (p[b, 0] + p[b, 1]))
           for b, m in enumerate(drive.meshes)]
    state = np.zeros((nb, 3, lam.shape[1]))
    for b, m in enumerate(modal):
        torque = first["torque"][b, 0]
        eta = m.static_deflection(drive.meshes[b].mean, torque)
        state[b, 0] = eta
        state[b, 2] = m.g * torque - m.lam * eta - kg0[b] * m.u * (m.u @ eta)
    decimator = Decimator(tl.factor, scenarios[0].sample_rate_Hz, tl.first_output, tl.count)
    outputs = [decimator.push(np.einsum("brn,bn->br", rows, state[:, 2])[..., None])]
    store: dict[str, list[np.ndarray]] = {"load": [], "torque": [], "speed": [], "phase": []}
    phase_prev = p[:, 0]
    beta, gamma = scenarios[0].solver.beta, scenarios[0].solver.gamma
    for s in range(1, tl.size, block):
        e = min(s + block, tl.size)
        idx = np.arange(s - 1, e + 1)
        vals = drive.evaluate(idx, phase_prev)
        kg = drive.step_stiffness(vals["phase"])
        out = np.empty((nb, e - s, rows.shape[1]))
        newmark_batch(lam, c, u, g, cm, rows, beta, gamma, tl.dt, kg, vals["torque"][:, 1:-1].copy(), state, out)
        outputs.append(decimator.push(np.swapaxes(out, 1, 2)))
        _output_samples({k: vals[k][:, 1:-1] for k in store}, idx[1:-1], tl, store)
        phase_prev = vals["phase"][:, -2]
    acc = np.concatenate(outputs, axis=-1)
    return acc, {k: np.concatenate(v, axis=-1) for k, v in store.items()}


def _run_exact(scenarios: Sequence[Scenario], drive: _Drive):
    tl = drive.timeline
    vals = drive.evaluate(np.arange(tl.size + 1), drive.phase0)
    decimator_args = (tl.factor, scenarios[0].sample_rate_Hz, tl.first_output, tl.count)
    acc = []
    for b, s in enumerate(scenarios):
        modal = ModalForm.from_gearbox(s.transmission.gearbox)
        mesh = drive.meshes[b]
        eta0 = modal.static_deflection(mesh.mean, vals["torque"][b, 0])
        # Nodes t_0, t_{1/2}, t_{3/2}, ...: the velocity jump over a cell is the
        # cell's mean acceleration, the quantity Newmark's nodal value approximates.
        mid = lambda x: np.concatenate([x[:1], 0.5 * (x[:-1] + x[1:])])  # noqa: E731
        v = exact_velocities(modal, mesh, mid(vals["t"]), mid(vals["phase"][b]), mid(vals["torque"][b]), eta0)
        a = np.zeros((tl.size, v.shape[1]))
        a[1:] = np.diff(v[1:], axis=0)[: tl.size - 1] / tl.dt
        a[0] = 0.0
        acc.append(Decimator(*decimator_args).push(a.T))
    idx = np.arange(tl.size + 1)
    store: dict[str, list[np.ndarray]] = {"load": [], "torque": [], "speed": [], "phase": []}
    _output_samples(vals, idx, tl, store)
    return np.stack(acc), {k: np.concatenate(v, axis=-1) for k, v in store.items()}

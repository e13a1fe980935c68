"""Scenario -> Response: the whole simulation chain.

load T_L(t) -> motor torque T_M(t) -> speed n(t) (quasi-static from the motor
characteristic, or coupled: see ``MotorModel``) -> mesh phase phi(t) ->
Kg(phi) with the tooth fault's changes -> integration of
M q'' + C q' + K(t) q = T(t) at a fine internal step -> anti-alias filter and
decimation to the sensor rate -> the sensor's channels and noise.

Start-up: the run begins ``warmup_s`` before t = 0 in static equilibrium
under the mean mesh stiffness; the start-up transient of that interval is
discarded. In the quasi-static mode the mesh phase is 0 at t = 0; the coupled
mode starts from the quasi-static state at the start of the warm-up, so its
phase at t = 0 is near, not exactly, 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from gear_env.physics.contact import SLOTS, ContactTables
from gear_env.physics.coupled import CoupledForm, coupled_batch, motor_array
from gear_env.physics.decimate import Decimator
from gear_env.physics.drive import drive_batch, drive_phases, edge_batch, start_state
from gear_env.physics.dynamics import ModalForm
from gear_env.physics.errors import error_at_entry, error_tables, transmission_error
from gear_env.physics.exact import ExactSystems
from gear_env.physics.exact_contact import ContactSystems
from gear_env.physics.kernels import over_scenarios
from gear_env.physics.mesh import MeshStiffness, mesh_arrays
from gear_env.physics.motor import motor_torque_from_load, running_speed
from gear_env.physics.newmark import newmark_batch
from gear_env.physics.sensor_path import SensorPath
from gear_env.scenario import CHANNELS, Scenario

__all__ = ["Response", "simulate", "simulate_batch"]

@dataclass(frozen=True)
class Response:
    """Signals of one run, at the sensor rate.

    Attributes:
        scenario: the scenario that produced it.
        time_s: (n,) sample times [s], starting at 0.
        load_Nm: (n,) load profile value T_L [N m].
        motor_torque_Nm: (n,) motor torque T_M [N m].
        speed_rpm: (n,) motor (= pinion) speed [rpm].
        mesh_phase: (n,) mesh phase [mesh cycles].
        mesh_stiffness_N_per_m: (n,) Kg at the sample times [N/m].
        acceleration: (len(channels), n) bearing-block accelerations
            [m/s^2], rows in the order of ``scenario.sensor.channels``, with
            the sensor's noise.
        tacho_times_s: times [s] at which the pinion completes a revolution
            (mesh phase a multiple of Z1: pinion tooth 0 engaging), in [0,
            duration); the once-per-revolution tachometer.
        internal_rate_Hz: the integration rate [Hz].
        mesh_force_N: (n,) the mesh force along the line of action at the sample times [N]: the contact
            law's with ``SolverSettings.contact`` (0 where the drive flanks are apart, negative where the
            gears have crossed the backlash and the back flanks touch), else the linear mesh's
            Kg (delta - e) + c_m (delta' - e'), which pulls where it is negative, from Newmark with the
            quasi-static motor only (the exact solver and the coupled mode do not form it): None there.
    """

    scenario: Scenario
    time_s: np.ndarray
    load_Nm: np.ndarray
    motor_torque_Nm: np.ndarray
    speed_rpm: np.ndarray
    mesh_phase: np.ndarray
    mesh_stiffness_N_per_m: np.ndarray
    acceleration: np.ndarray
    tacho_times_s: np.ndarray
    internal_rate_Hz: float = field(default=0.0)
    mesh_force_N: np.ndarray | None = None

    def channel(self, name: str) -> np.ndarray:
        """One recorded acceleration channel by name (``"x1"``, ``"y1"``, ``"x2"``, ``"y2"``)."""
        channels = self.scenario.sensor.channels
        if name not in channels:
            raise ValueError(f"channel = {name!r} was not recorded; the sensor has {channels}")
        return self.acceleration[channels.index(name)]

    @property
    def tachometer(self) -> np.ndarray:
        """(n,) once-per-revolution pulse train: 1.0 at the first sample at or after each pulse, else 0."""
        pulses = np.zeros(self.time_s.size)
        idx = np.ceil(self.tacho_times_s * self.scenario.sensor.sample_rate_Hz - 1e-9).astype(int)
        pulses[idx[idx < pulses.size]] = 1.0
        return pulses

    @property
    def mean_mesh_frequency_Hz(self) -> float:
        """Z1 times the mean pinion speed in rev/s [Hz]."""
        return float(self.scenario.transmission.gearbox.pinion_teeth * self.speed_rpm.mean() / 60.0)


class _Timeline:
    """Internal grid shared by a batch: index i is at t = (i - first_output) dt."""

    def __init__(self, scenarios: Sequence[Scenario]):
        scenario = scenarios[0]
        self.fs = scenario.sensor.sample_rate_Hz
        self.factor = scenario.steps_per_sample
        self.rate = self.fs * self.factor
        self.dt = 1.0 / self.rate
        self.count = scenario.num_samples
        # Output samples before t = 0 that each sensor path's resonances filter from rest: inside the warm-up
        # (``Scenario`` checks it), which alone sets the grid, so a batch gives each scenario's own bits.
        self.leads = [s.sensor.lead_samples() for s in scenarios]
        self.lead = max(self.leads)
        span = Decimator(self.factor, self.fs, 10**9, self.count).span
        warm = max(math.ceil(scenario.solver.warmup_s * self.rate), span)
        self.first_output = self.factor * math.ceil(warm / self.factor)
        assert self.first_output - self.lead * self.factor >= span, "Scenario checks the warm-up's length"
        self.size = self.first_output + (self.count - 1) * self.factor + span + 1

    def decimator(self) -> Decimator:
        """The accelerations' decimator: from ``lead`` samples before t = 0."""
        return Decimator(self.factor, self.fs, self.first_output - self.lead * self.factor, self.count + self.lead)


class _Drive:
    """Load, torque, quasi-static speed, phase and Kg of each scenario on the internal grid.

    Load, motor torque and quasi-static speed are evaluated at the drive nodes,
    one per output sample period (internal index k x factor), and interpolated
    linearly in between (``physics.drive``): they vary on the load's time
    scale, not the mesh's, and a speed solve at every internal step cost more
    than the integration. A load discontinuity (a sawtooth drop, a step) is
    thereby spread over one sample period (50 us at 20 kHz).
    """

    def __init__(self, scenarios: Sequence[Scenario], timeline: _Timeline):
        self.scenarios = scenarios
        self.timeline = timeline
        self.meshes = [MeshStiffness.from_gearbox(s.transmission.gearbox, [s.fault] if s.fault else [])
                       for s in scenarios]
        self.mesh = mesh_arrays(self.meshes)
        self.errors = error_tables([s.transmission.gearbox for s in scenarios], [s.errors for s in scenarios])
        f = timeline.factor
        nodes = timeline.size // f + 2  # node k at internal index k f; the last one past index size
        t = (np.arange(nodes) * f - timeline.first_output) * timeline.dt
        loads = [s.load.realize(s.generators()[0], t[0], t[-1]) for s in scenarios]
        self.load = np.stack([load(t) for load in loads])
        self.torque = np.stack([motor_torque_from_load(x, s.transmission.gearbox, s.load_side)
                                for x, s in zip(self.load, scenarios, strict=True)])
        self.speed = np.empty_like(self.torque)
        motors = [s.transmission.motor for s in scenarios]
        for motor in set(motors):  # one call per motor: the rows run in parallel
            rows = [b for b, m in enumerate(motors) if m == motor]
            self.speed[rows] = running_speed(motor, self.torque[rows])
        # Half step x mesh cycles per pinion revolution per minute: the trapezoid's factor.
        self.half_dt_rate = np.array([0.5 * timeline.dt * s.transmission.gearbox.pinion_teeth / 60.0
                                      for s in scenarios])
        # Phase offset such that the phase is 0 at t = 0 (index first_output), bit for bit.
        self.phase0 = -np.array([self.relative_phase(b, timeline.first_output + 1)[-1]
                                 for b in range(len(scenarios))])

    def error(self, phase: np.ndarray, b: int | None = None) -> np.ndarray:
        """Transmission error e [m] of each scenario at absolute phases ``phase`` (B, n), or of scenario b alone
        at ``phase`` (n,)."""
        tables, periods = self.errors
        rows = slice(None) if b is None else slice(b, b + 1)
        out = np.empty(phase.shape if b is None else (1, phase.size))
        transmission_error(np.ascontiguousarray(phase).reshape(out.shape), tables[rows], periods[rows], out)
        return out if b is None else out[0]

    def error_at(self, b: int, phase: float) -> float:
        """Transmission error e [m] of scenario b at one absolute phase."""
        return float(error_at_entry(self.errors[0][b], self.errors[1][b], phase))

    def relative_phase(self, b: int, count: int) -> np.ndarray:
        """Phase of scenario b at indices 0 .. count - 1, starting from 0."""
        out = np.empty(count)
        drive_phases(self.speed[b], self.timeline.factor, self.half_dt_rate[b], 0, count, 0.0, out)
        return out

    def at(self, values: np.ndarray, start: int, count: int) -> np.ndarray:
        """Node values (B, nodes) interpolated linearly to the internal indices start .. start + count - 1."""
        f = self.timeline.factor
        k0, k1 = start // f, (start + count - 1) // f + 1
        left = values[:, k0:k1, None]
        cells = left + (np.arange(f) / f) * (values[:, k0 + 1: k1 + 1, None] - left)  # (B, nodes, factor)
        return cells.reshape(len(values), -1)[:, start - k0 * f: start - k0 * f + count]

    def evaluate(self, count: int) -> dict[str, np.ndarray]:
        """Torque, speed and phase at the indices 0 .. count - 1."""
        phase = np.stack([self.relative_phase(b, count) + p0 for b, p0 in enumerate(self.phase0)])
        return {"torque": self.at(self.torque, 0, count), "speed": self.at(self.speed, 0, count), "phase": phase}

    def outputs(self) -> dict[str, np.ndarray]:
        """Load, torque and speed at the output samples (the nodes from t = 0 on)."""
        k0 = self.timeline.first_output // self.timeline.factor
        pick = slice(k0, k0 + self.timeline.count)
        return {"load": self.load[:, pick], "torque": self.torque[:, pick], "speed": self.speed[:, pick]}


def simulate(scenario: Scenario) -> Response:
    """Simulate one scenario (see ``simulate_batch``)."""
    return simulate_batch([scenario])[0]


def simulate_batch(scenarios: Sequence[Scenario], block_steps: int | None = None) -> list[Response]:
    """Simulate scenarios of equal duration, sampling rate, motor model and solver settings.

    Either solver runs all of them through one compiled kernel call per block
    of internal steps (parallel over scenarios); memory stays bounded by the
    block size whatever the duration. Each response equals the one
    ``simulate`` gives for its scenario alone.

    Args:
        scenarios: the runs; they may differ in transmission, load, fault,
            channels, noise and seed.
        block_steps: internal steps per block (default: about 2**22 values
            per array across the batch).
    """
    if isinstance(scenarios, Scenario) or not isinstance(scenarios, Sequence | list | tuple):
        raise ValueError(f"scenarios = {scenarios!r} must be a sequence of Scenario (simulate() takes one)")
    if block_steps is not None and (isinstance(block_steps, bool) or not isinstance(block_steps, int)
                                    or block_steps < 1):
        raise ValueError(f"block_steps = {block_steps!r} must be None or an integer >= 1")
    scenarios = list(scenarios)
    if not scenarios:
        raise ValueError("scenarios is empty: nothing to simulate")
    ref = scenarios[0]
    for i, s in enumerate(scenarios):
        if not isinstance(s, Scenario):
            raise ValueError(f"scenarios[{i}] = {s!r} must be a Scenario")
        for name in ("duration_s", "motor_model", "solver"):
            if getattr(s, name) != getattr(ref, name):
                raise ValueError(
                    f"scenarios[{i}].{name} = {getattr(s, name)!r} differs from scenarios[0].{name} = "
                    f"{getattr(ref, name)!r}: a batch shares one time grid and kernel"
                )
        if s.steps_per_sample != ref.steps_per_sample:  # Newmark's step follows each gearbox's top mode
            raise ValueError(
                f"scenarios[{i}] needs {s.steps_per_sample} internal steps per sample and scenarios[0] "
                f"{ref.steps_per_sample}: a batch shares one grid (Newmark's step follows each gearbox's highest "
                "mode; batch gear stages that share it, or use the exact solver, whose grid does not depend on it)"
            )
        if s.sensor.sample_rate_Hz != ref.sensor.sample_rate_Hz:
            raise ValueError(
                f"scenarios[{i}].sensor.sample_rate_Hz = {s.sensor.sample_rate_Hz!r} differs from "
                f"scenarios[0].sensor.sample_rate_Hz = {ref.sensor.sample_rate_Hz!r}: a batch shares one time grid"
            )
    timeline = _Timeline(scenarios)
    drive = _Drive(scenarios, timeline)
    # Each scenario's recorded channels (its sensors turned by the path's orientation) as rows over
    # (x1, y1, x2, y2): the solvers output them directly, so only recorded signals are decimated.
    mix = np.stack([_sensor_axes(s) for s in scenarios])
    count = max(len(s.sensor.channels) for s in scenarios)
    if ref.solver.method == "exact":
        acc, signals = _run_exact(drive, mix[:, :count], block_steps)
    elif ref.motor_model == "coupled":
        acc, signals = _run_coupled(drive, mix, count, block_steps)
    else:
        acc, signals = _run_newmark(drive, mix, count, block_steps)
    return [_response(s, drive.meshes[b], acc[b, :, timeline.lead - timeline.leads[b]:], timeline.leads[b],
                      {k: v[b] for k, v in signals.items()}, timeline)
            for b, s in enumerate(scenarios)]


def _sensor_axes(s: Scenario) -> np.ndarray:
    """(4, 4): row j the direction of the scenario's j-th channel over (x1, y1, x2, y2); zero rows pad.

    A sensor turned by t (its channel's path's orientation) in its block's x-y plane records x cos t + y sin t
    (x channel) or -x sin t + y cos t (y channel).
    """
    out = np.zeros((len(CHANNELS), len(CHANNELS)))
    for j, (c, path) in enumerate(zip(s.sensor.channels, s.sensor.channel_paths, strict=True)):
        t = np.deg2rad(path.orientation_deg)
        x, y = CHANNELS.index("x" + c[1]), CHANNELS.index("y" + c[1])
        out[j, x], out[j, y] = (np.cos(t), np.sin(t)) if c[0] == "x" else (-np.sin(t), np.cos(t))
    return out


def _response(s: Scenario, mesh: MeshStiffness, acc: np.ndarray, lead: int, signals: dict[str, np.ndarray],
              timeline: _Timeline) -> Response:
    """The response from the channels' accelerations ``acc``, which start ``lead`` samples before t = 0."""
    time = np.arange(timeline.count) / timeline.fs
    paths = s.sensor.channel_paths
    _, noise, path_stream = s.generators()
    if all(p == SensorPath() for p in paths):
        measured = acc[:len(paths), lead:]
    else:
        measured = np.stack([p.apply(acc[j], timeline.fs, lead, path_stream) for j, p in enumerate(paths)])
    if s.sensor.snr_dB is not None:
        sigma = np.sqrt((measured**2).mean(axis=1, keepdims=True) / 10.0 ** (s.sensor.snr_dB / 10.0))
        measured = measured + sigma * noise.standard_normal(measured.shape)
    return Response(
        scenario=s,
        time_s=time,
        load_Nm=signals["load"],
        motor_torque_Nm=signals["torque"],
        speed_rpm=signals["speed"],
        mesh_phase=signals["phase"],
        mesh_stiffness_N_per_m=mesh.sample(signals["phase"]),
        acceleration=measured,
        tacho_times_s=_revolution_times(time, signals["phase"] / s.transmission.gearbox.pinion_teeth),
        internal_rate_Hz=timeline.rate,
        mesh_force_N=signals.get("mesh_force"),
    )


def _revolution_times(time: np.ndarray, revolutions: np.ndarray) -> np.ndarray:
    """Times at which ``revolutions`` passes an integer, linearly interpolated between samples.

    The phase is smooth on the scale of one sample (50 us at 20 kHz), so the
    interpolation error is far below a sample period.
    """
    k = np.arange(math.ceil(revolutions[0]), math.floor(revolutions[-1]) + 1)
    # Phase increases monotonically (the speed stays positive on the stable branch).
    return np.interp(k, revolutions, time)


def _output_phase(phase: np.ndarray, idx: np.ndarray, timeline: _Timeline) -> np.ndarray:
    """The entries of ``phase`` (at consecutive indices ``idx``) that fall on output samples."""
    first = max(timeline.first_output, idx[0])
    first += (-(first - timeline.first_output)) % timeline.factor
    last = min(idx[-1], timeline.first_output + (timeline.count - 1) * timeline.factor)
    if last < first:
        return phase[:, :0]
    return phase[:, first - idx[0]: last - idx[0] + 1: timeline.factor]


def _blocks(size: int, batch: int, block_steps: int | None):
    block = block_steps or max(4096, 2**22 // batch)
    for s in range(1, size, block):
        yield s, min(s + block, size)


def _stack(objects, *names):
    return (np.stack([getattr(o, k) for o in objects]) for k in names)


def _run_newmark(drive: _Drive, mix: np.ndarray, count: int, block_steps: int | None):
    tl, scenarios = drive.timeline, drive.scenarios
    modal = [ModalForm.from_gearbox(s.transmission.gearbox) for s in scenarios]
    lam, c, u, g, rows = _stack(modal, "lam", "c", "u", "g", "bearing_rows")
    rows = mix @ rows  # the channels' rows
    cm = np.array([m.mesh_damping for m in modal])
    nb = len(scenarios)
    settings = scenarios[0].solver

    # Index 0: static equilibrium under the mean Kg, or the linear mesh's periodic state (``start``), with the
    # acceleration consistent with the Kg of the first cell (its left half extrapolated).
    first = drive.evaluate(2)
    p = first["phase"]
    kg0 = [m.average(p[b, 0] - 0.5 * (p[b, 1] - p[b, 0]), 0.5 * (p[b, 0] + p[b, 1]))
           for b, m in enumerate(drive.meshes)]
    state = np.zeros((nb, 3, lam.shape[1]))
    te_last = np.array([drive.error_at(b, p[b, 0]) for b in range(nb)])  # e at the last node
    if settings.start == "steady":
        state[:, :2] = _steady_modal(drive, first)
    for b, m in enumerate(modal):
        torque = first["torque"][b, 0]
        if settings.start != "steady":
            state[b, 0] = m.static_deflection(drive.meshes[b].mean, torque, te_last[b])
        eta, eta_dot = state[b, 0], state[b, 1]
        state[b, 2] = (m.g * torque - m.c * eta_dot - m.lam * eta
                       - m.u * (kg0[b] * (m.u @ eta - te_last[b]) + m.mesh_damping * (m.u @ eta_dot)))
    decimator = tl.decimator()
    outputs = [decimator.push(np.einsum("brn,bn->br", rows, state[:, 2])[:, :count, None])]
    breaks, cum, values, nseg, period = drive.mesh
    drive_state = np.stack([start_state(drive.speed[b], tl.factor, drive.half_dt_rate[b], drive.phase0[b],
                                        breaks[b], cum[b], values[b], nseg[b], period[b]) for b in range(nb)])
    contact = _contact_tables(scenarios) if settings.contact else None
    backlash = np.array([s.transmission.gearbox.normal_backlash_m for s in scenarios])
    last_node = p[:, 0]  # the phase at the node before the block
    phase, force = np.empty((nb, tl.count)), []
    for s, e in _blocks(tl.size, nb, block_steps):
        kg, tm, node_phase = np.empty((nb, e - s)), np.empty((nb, e - s)), np.empty((nb, e - s))
        drive_batch(drive.speed, drive.torque, tl.factor, drive.half_dt_rate, drive.phase0, s, e - s, breaks, cum,
                    values, nseg, period, tl.first_output, drive_state, kg, tm, node_phase, phase)
        # The transmission error and its rate at the step ends (e' from the step's change).
        te = drive.error(node_phase)
        te_rate = np.diff(te, axis=1, prepend=te_last[:, None]) / tl.dt
        te_last = te[:, -1]
        if contact is None:
            te_force = kg * te + cm[:, None] * te_rate
            kp = gp = np.empty((nb, 0, SLOTS))
            err = np.empty((nb, 0, 2))
        else:
            nodes = np.concatenate([last_node[:, None], node_phase, drive_state[:, 1:2] + drive.phase0[:, None]], 1)
            kp, gp = contact.inputs(0.5 * (nodes[:, 1:] + nodes[:, :-1]), node_phase)
            te_force, err = np.empty((nb, 0)), np.stack([te, te_rate], axis=-1)  # the law takes e and e' apart
        last_node = node_phase[:, -1]
        out = np.empty((nb, e - s, rows.shape[1] + 1))
        newmark_batch(lam, c, u, g, cm, rows, settings.beta, settings.gamma, tl.dt, kg, tm, te_force,
                      contact is not None, kp, gp, backlash, err, state, out)
        # Only the recorded channels go through the anti-alias filters.
        outputs.append(decimator.push(np.swapaxes(out[:, :, :count], 1, 2)))
        force.append(_output_phase(out[:, :, -1], np.arange(s, e), tl))
    signals = drive.outputs() | {"phase": phase, "mesh_force": np.concatenate(force, axis=-1)}
    return np.concatenate(outputs, axis=-1), signals


def _contact_tables(scenarios: Sequence[Scenario]) -> ContactTables:
    return ContactTables([s.transmission.gearbox for s in scenarios], [[s.fault] if s.fault else [] for s in scenarios])


def _steady_modal(drive: _Drive, first: dict[str, np.ndarray]) -> np.ndarray:
    """(B, 2, 8) modal displacement and velocity of the periodic state at index 0: the linear mesh's, or with
    ``SolverSettings.contact`` the contact law's (from the exact propagator's)."""
    scenarios = drive.scenarios
    gearboxes = [s.transmission.gearbox for s in scenarios]
    rows = np.stack([ModalForm.from_gearbox(gb).bearing_rows for gb in gearboxes])
    systems = ExactSystems(gearboxes, drive.meshes, rows, drive.timeline.dt)
    start = first["phase"][:, 0]
    state = systems.start(np.zeros((len(scenarios), rows.shape[2])), start)
    out = np.empty((len(scenarios), 2, rows.shape[2]))
    for b, s in enumerate(scenarios):
        _steady(systems, drive, b, s, start[b], first["torque"][b, 0], state)
        out[b] = (_steady_contact(systems, drive, b, s, start[b], first["torque"][b, 0], state) if s.solver.contact
                  else systems.modal_state(b, state))
    return out


def _run_coupled(drive: _Drive, mix: np.ndarray, count: int, block_steps: int | None):
    tl, scenarios = drive.timeline, drive.scenarios
    forms = [CoupledForm.from_gearbox(s.transmission.gearbox) for s in scenarios]
    lam, c, u, gm, gl, rows, speed_row, angle_row = _stack(
        forms, "lam", "c", "u", "g_motor", "g_load", "bearing_rows", "speed_row", "angle_row")
    rows = mix @ rows  # the channels' rows
    cm = np.array([f.mesh_damping for f in forms])
    motor = np.stack([motor_array(s.transmission.motor) for s in scenarios])
    z1 = np.array([float(s.transmission.gearbox.pinion_teeth) for s in scenarios])
    nb = len(scenarios)

    # Index 0: the quasi-static state (running speed, static deflection under the mean Kg).
    first = drive.evaluate(2)
    state = np.zeros((nb, 3, lam.shape[1]))
    for b, f in enumerate(forms):
        torque = first["torque"][b, 0]
        e0 = drive.error_at(b, first["phase"][b, 0])
        eta = f.static_deflection(drive.meshes[b].mean, torque, e0)
        state[b, 0] = eta
        state[b, 1, f.rigid] = first["speed"][b, 0] * (2.0 * math.pi / 60.0) / f.speed_row[f.rigid]
        kg0 = drive.meshes[b].sample(first["phase"][b, 0])
        state[b, 2] = (f.g_motor + f.g_load) * torque + kg0 * e0 * f.u - f.lam * eta - kg0 * f.u * (f.u @ eta)
    decimator = tl.decimator()
    outputs = [decimator.push(np.einsum("brn,bn->br", rows, state[:, 2])[:, :count, None])]
    picked: dict[str, list[np.ndarray]] = {"speed": [], "phase": [], "torque": []}
    beta, gamma = scenarios[0].solver.beta, scenarios[0].solver.gamma
    for s, e in _blocks(tl.size, nb, block_steps):
        idx = np.arange(s, e)
        out = np.empty((nb, e - s, rows.shape[1]))
        aux = np.empty((nb, e - s, 4))
        coupled_batch(lam, c, u, gm, gl, rows, speed_row, angle_row, cm, beta, gamma, tl.dt, motor, z1,
                      drive.phase0, *drive.mesh, *drive.errors, drive.at(drive.torque, s, e - s), state, out, aux)
        outputs.append(decimator.push(np.swapaxes(out[:, :, :count], 1, 2)))
        for name, col in (("speed", 0), ("phase", 1), ("torque", 3)):
            picked[name].append(_output_phase(aux[..., col], idx, tl))
    signals = {k: np.concatenate(v, axis=-1) for k, v in picked.items()}
    return np.concatenate(outputs, axis=-1), {"load": drive.outputs()["load"]} | signals


def _period_nodes(drive: _Drive, b: int, s: Scenario, phase0: float, cycles: int = 1) -> tuple[np.ndarray, float]:
    """Phases over one period of scenario b's Kg and manufacturing errors from phase0 (its smallest multiple of
    at least ``cycles`` mesh cycles), about one internal step apart at its starting speed, and that step [s]."""
    gb = s.transmission.gearbox
    period = drive.meshes[b].period
    if s.errors is not None:  # the errors repeat with the revolutions of both wheels
        period = math.lcm(period, gb.pinion_teeth, gb.wheel_teeth)
    period *= math.ceil(cycles / period)
    rate = gb.pinion_teeth * drive.speed[b, 0] / 60.0  # mesh cycles per second at index 0
    n = max(1, math.ceil(period / (rate * drive.timeline.dt)))
    return phase0 + np.arange(n + 1) * (period / n), period / (n * rate)


def _steady(systems: ExactSystems, drive: _Drive, b: int, s: Scenario, phase0: float, torque: float, state) -> None:
    """Scenario b's periodic state at its starting speed, torque and phase (``SolverSettings.start``)."""
    phase, h = _period_nodes(drive, b, s, phase0)
    systems.periodic_state(b, phase, h, torque, drive.error(phase, b), state)


STEADY_CONTACT_ITERATIONS = 8
"""Most periods propagated to find the contact law's periodic state (``_steady_contact``)."""

STEADY_CONTACT_TOLERANCE = 1e-3
"""Change of the state over a period, relative to the state, at which the periodic state is taken as found."""

STEADY_CONTACT_CYCLES = 40
"""Fewest mesh cycles the contact law's periodic state is sought over (whole periods): over one cycle
I - Phi is nearly singular on a lightly damped mode, and the quasi-Newton step overshoots along it."""


def _steady_contact(linear: ExactSystems, drive: _Drive, b: int, s: Scenario, phase0: float, torque: float,
                    state) -> np.ndarray:
    """(2, 8) modal displacement and velocity of the contact law's periodic state from the linear mesh's in
    ``state`` (``linear.periodic_state``).

    The contact law's map over a period, P, is piecewise linear; its fixed point x = P(x) is found by
    quasi-Newton steps x <- x + (I - Phi)^-1 (P(x) - x) with Phi the linear mesh's map (``monodromy``), exact
    in one step where no contact event happens and contracting where the events change Phi little. Each
    step propagates one period; the iteration stops at STEADY_CONTACT_TOLERANCE, after
    STEADY_CONTACT_ITERATIONS periods, or at the first step that does not shrink the residual, keeping the
    best state (a rattling broken tooth may have no single periodic state).
    """
    phase, h = _period_nodes(drive, b, s, phase0, STEADY_CONTACT_CYCLES)
    error = drive.error(phase, b)
    gb = s.transmission.gearbox
    basis, vecs, inv = linear.basis_map(b, state)
    phi = (vecs @ linear.monodromy(b, phase, h, state) @ inv).real  # over [y, y']
    step = np.linalg.inv(np.eye(phi.shape[0]) - phi)
    n = basis.shape[1]
    sub = ContactSystems([gb], [[s.fault] if s.fault else []], np.zeros((1, 1, basis.shape[0])), h)
    modal = linear.modal_state(b, state)

    def residual(x: np.ndarray) -> np.ndarray:  # P(x) - x: one period's propagation
        sub_state = sub.start((basis @ x[:n])[None], (basis @ x[n:])[None], phase[:1], error[:1])
        sub.propagate(np.full(phase.size - 1, h), phase[None], np.full((1, phase.size), torque), error[None],
                      sub_state)
        end = sub.modal_state(0, sub_state)
        return np.concatenate([basis.T @ end[0], basis.T @ end[1]]) - x

    x = np.concatenate([basis.T @ modal[0], basis.T @ modal[1]])
    r = residual(x)
    for _ in range(STEADY_CONTACT_ITERATIONS - 1):
        if np.linalg.norm(r) <= STEADY_CONTACT_TOLERANCE * np.linalg.norm(x):
            break
        x_new = x + step @ r
        r_new = residual(x_new)
        if np.linalg.norm(r_new) >= np.linalg.norm(r):
            break  # not contracting here (impacts): keep the best state found
        x, r = x_new, r_new
    return np.stack([basis @ x[:n], basis @ x[n:]])


def _run_exact(drive: _Drive, mix: np.ndarray, block_steps: int | None):
    tl, scenarios = drive.timeline, drive.scenarios
    gearboxes = [s.transmission.gearbox for s in scenarios]
    modals = [ModalForm.from_gearbox(gb) for gb in gearboxes]
    # Rows over dt: the change of the output over a step is the mean acceleration over it.
    rows = mix @ np.stack([m.bearing_rows for m in modals]) / tl.dt
    systems = ExactSystems(gearboxes, drive.meshes, rows, tl.dt)
    nb = len(scenarios)
    edges = np.stack([drive.relative_phase(b, 2) for b in range(nb)])  # relative phase at indices 0, 1
    torque = drive.at(drive.torque, 0, 2)
    start = edges[:, 0] + drive.phase0
    eta0 = np.stack([m.static_deflection(mesh.mean, torque[b, 0], drive.error_at(b, start[b]))
                     for b, (m, mesh) in enumerate(zip(modals, drive.meshes, strict=True))])
    state = systems.start(eta0, start)
    steady = scenarios[0].solver.start in ("steady", "auto")
    search = [(systems, drive, b, s, start[b], torque[b, 0], state) for b, s in enumerate(scenarios)]
    if steady:  # each scenario writes its own rows of the state
        over_scenarios(_steady, nb, search.__getitem__)
    if scenarios[0].solver.contact:
        modal = np.stack(over_scenarios(_steady_contact, nb, search.__getitem__) if steady
                         else [systems.modal_state(b, state) for b in range(nb)])
        systems = ContactSystems(gearboxes, [[s.fault] if s.fault else [] for s in scenarios], rows, tl.dt)
        state = systems.start(modal[:, 0], modal[:, 1], start, drive.error(start[:, None])[:, 0])
        propagate = systems.propagate
    else:
        propagate = lambda *args: (systems.propagate(*args), None)  # noqa: E731
    # Nodes t_0, then the cell edges t_{i + 1/2}: the velocity jump over the cell around index i is dt times
    # the cell's mean acceleration, what the decimator expects. First the half step to t_{1/2}.
    half = lambda x: np.stack([x[:, 0], 0.5 * (x[:, 0] + x[:, 1])], axis=1)  # noqa: E731
    p = half(edges) + drive.phase0[:, None]
    propagate(np.array([0.5 * tl.dt]), p, half(torque), drive.error(p), state)
    decimator = tl.decimator()
    outputs = [decimator.push(np.zeros((nb, mix.shape[1], 1)))]  # index 0: in the discarded warm-up
    phase, force = np.empty((nb, tl.count)), []
    for s, e in _blocks(tl.size, nb, block_steps):
        p, tm = np.empty((nb, e - s + 1)), np.empty((nb, e - s + 1))
        edge_batch(drive.speed, drive.torque, tl.factor, drive.half_dt_rate, drive.phase0, s, e - s, tl.first_output,
                   edges, p, tm, phase)
        acc, f = propagate(np.full(e - s, tl.dt), p, tm, drive.error(p), state)
        outputs.append(decimator.push(np.swapaxes(acc, 1, 2)))
        if f is not None:  # the force at the cell edge half a step after each output sample
            force.append(_output_phase(f, np.arange(s, e), tl))
    signals = drive.outputs() | {"phase": phase}
    if force:
        signals["mesh_force"] = np.concatenate(force, axis=-1)
    return np.concatenate(outputs, axis=-1), signals

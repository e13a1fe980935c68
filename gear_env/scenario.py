"""Scenario: everything that decides one simulated run, as plain frozen data.

A scenario round-trips exactly through JSON (``to_json`` / ``from_json``) and
carries its own labels: the labels come from the scenario, never from the
signal. Everything random in a run (a random load's path, sensor noise) is
drawn from Generators seeded by ``Scenario.seed``, one independent stream per
purpose, so the same scenario gives the same arrays in any process.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np
import scipy.linalg

from gear_env.physics.decimate import FINAL_FACTOR, Decimator
from gear_env.physics.dynamics import mass_matrix, modal_analysis, stiffness_matrix
from gear_env.physics.errors import ManufacturingErrors
from gear_env.physics.faults import Fault, ToothBreakage, ToothCrack, ToothSpall, Wear
from gear_env.physics.loads import LoadProfile, SawtoothLoad
from gear_env.physics.motor import LoadSide, MotorStallError, motor_torque_from_load
from gear_env.physics.newmark import check_newmark_parameters, steps_per_output
from gear_env.physics.params import Gearbox, Transmission, check_range
from gear_env.physics.sensor_path import SensorPath
from gear_env.serialize import Serializable

__all__ = ["CHANNELS", "Channel", "MotorModel", "Scenario", "Sensor", "SolverSettings"]

Channel = Literal["x1", "y1", "x2", "y2"]
CHANNELS: tuple[Channel, ...] = get_args(Channel)
"""Acceleration channels: pinion bearing block (1) and wheel bearing block (2), x or y."""

Method = Literal["newmark", "exact"]
Start = Literal["auto", "static", "steady"]

MotorModel = Literal["quasi-static", "coupled"]
"""How the motor speed and the mesh phase are obtained.

``"quasi-static"`` (the paper): the speed is the motor's running speed for the
instantaneous load, the mesh phase its integral; vibration does not act back.
``"coupled"``: the motor torque follows the simulated motor-shaft speed and the
mesh phase the simulated pinion rotation, so the train's inertia filters the
load and torsional vibration feeds back into the mesh.
"""


@dataclass(frozen=True)
class SolverSettings(Serializable):
    """How the equations of motion are integrated.

    Attributes:
        method: ``"exact"`` (the default: exponential propagation split at every stiffness switch, exact
            up to roundoff for the piecewise-constant Kg and the piecewise-linear
            drive, and sampled on a grid of at least 4 x the sensor rate and
            ``EXACT_GRID_PER_MODE`` x ``max_mode_Hz``: within 0.5 % RMS of the
            same solution on a finer grid, and the fastest; quasi-static motor only; either mesh law) or
            ``"newmark"`` (implicit Newmark, the paper's integrator, compiled and batched; either motor
            model, the coupled one with the linear mesh only).
        beta, gamma: Newmark parameters; the default average-acceleration
            rule (1/4, 1/2) is unconditionally stable and adds no numerical
            damping. Must satisfy gamma >= 1/2, beta >= (gamma + 1/2)^2 / 4.
        max_frequency_error: accuracy criterion for Newmark's internal step:
            the relative frequency error Newmark makes on the highest
            eigenfrequency of the stiffest system (Kg = Kgmax) [-]. The step is
            the largest with an integer number of steps per output sample
            (a multiple of 4) that meets it. The exact method ignores it.
        warmup_s: simulated time before t = 0 whose start-up transient is
            discarded [s].
        start: how the run starts ``warmup_s`` before t = 0: ``"static"`` (at rest in the static deflection
            under the mean Kg; its transient decays with the slowest mode, 0.04-0.38 s over the realistic
            preset), ``"steady"`` (the periodic solution at the starting speed, torque and phase over whole
            periods of Kg and the manufacturing errors, from the exact propagator: the linear mesh's in one
            linear solve, the contact law's by quasi-Newton steps from it; a constant load then leaves no
            start-up transient above 1e-3 of the RMS, a varying one the response to its variation, and a
            rattling broken tooth, which may have no single periodic state, the best state the search found)
            or ``"auto"`` (the default: steady with the exact solver, static with Newmark).
        max_mode_Hz: the highest eigenfrequency (of the stiffest system, Kg =
            Kgmax) the exact solver's grid is built for [Hz]; a gearbox above it
            is refused. The grid depends on it and the sensor rate only, so every
            scenario of a batch shares it. 16 kHz keeps the grid at 4 x a 20 kHz
            sensor; the realistic preset's gear stages reach 8.4 kHz around the
            paper's, stages from design data (lighter gears) more.
        contact: ``True`` (the default): teeth only push, and pairs off their path touch once the load
            closes their gap (loss of contact and extended contact, see ``physics.contact``); quasi-static
            motor only. ``False``: the paper's linear mesh force Kg (delta - e) + c_m (delta' - e'), which
            pulls the teeth together wherever it is negative and lets a broken tooth's gears turn through
            each other (what ``gear-env reproduce`` integrates, and the coupled motor model's only mesh).
            The exact solver propagates the contact law between contact events located within a step
            (``physics.exact_contact``; it needs mass damping > 0), within 0.06 % RMS of converged Newmark
            for a loaded stage, at about 4 x the linear mesh's cost; Newmark applies it implicitly at every
            step.
    """

    method: Method = "exact"
    beta: float = 0.25
    gamma: float = 0.5
    max_frequency_error: float = 5e-5
    warmup_s: float = 0.1
    start: Start = "auto"
    max_mode_Hz: float = 16000.0
    contact: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.contact, bool):
            raise ValueError(f"SolverSettings.contact = {self.contact!r} must be True or False")
        if self.method not in get_args(Method):
            raise ValueError(f"SolverSettings.method = {self.method!r} must be one of {get_args(Method)}")
        check_newmark_parameters(self.beta, self.gamma)
        check_range("SolverSettings", "max_frequency_error", self.max_frequency_error, 0.0, 0.1, low_open=True)
        check_range("SolverSettings", "warmup_s", self.warmup_s, 0.0)
        check_range("SolverSettings", "max_mode_Hz", self.max_mode_Hz, 100.0, 1e6)
        if self.start not in get_args(Start):
            raise ValueError(f"SolverSettings.start = {self.start!r} must be one of {get_args(Start)}")


@dataclass(frozen=True)
class Sensor(Serializable):
    """What is measured, and how.

    Attributes:
        channels: bearing-block accelerations recorded, in this order (see ``CHANNELS``).
        sample_rate_Hz: output sampling rate [Hz] (the signals are anti-alias
            filtered to 0.4 of it before decimation).
        snr_dB: additive white Gaussian noise, per channel, at this
            signal-to-noise ratio 10 log10(mean(x^2) / sigma^2) [dB]; ``None``
            records the clean signal.
        path: what lies between the bearing block and the recorded signal
            (orientation, bearing noise, transfer resonances, gain, pink noise,
            mains, spikes; see ``SensorPath``): one for every channel, or a tuple
            of one per channel (each sensor sits elsewhere on the housing); the
            default is the ideal sensor.

    A once-per-revolution tachometer on the pinion shaft is always recorded
    (``Response.tacho_times_s``).
    """

    channels: tuple[Channel, ...] = CHANNELS
    sample_rate_Hz: float = 20000.0
    snr_dB: float | None = None
    path: SensorPath | tuple[SensorPath, ...] = SensorPath()

    def __post_init__(self) -> None:
        if not isinstance(self.channels, tuple) or not self.channels:
            raise ValueError(f"Sensor.channels = {self.channels!r} must be a non-empty tuple of {CHANNELS}")
        for ch in self.channels:
            if ch not in CHANNELS:
                raise ValueError(f"Sensor.channels contains {ch!r}; allowed: {CHANNELS}")
        if len(set(self.channels)) != len(self.channels):
            raise ValueError(f"Sensor.channels = {self.channels!r} repeats a channel")
        check_range("Sensor", "sample_rate_Hz", self.sample_rate_Hz, 0.0, low_open=True)
        if self.snr_dB is not None:
            check_range("Sensor", "snr_dB", self.snr_dB, -60.0, 200.0)
        if isinstance(self.path, tuple):
            if len(self.path) != len(self.channels) or not all(isinstance(p, SensorPath) for p in self.path):
                raise ValueError(f"Sensor.path is a tuple of {len(self.path)} entries for {len(self.channels)} "
                                 "channels: give one SensorPath per channel, or one SensorPath for all")
        elif not isinstance(self.path, SensorPath):
            raise ValueError(f"Sensor.path = {self.path!r} must be a SensorPath or a tuple of one per channel")
        for p in self.channel_paths:
            p.check(self.sample_rate_Hz)

    @property
    def channel_paths(self) -> tuple[SensorPath, ...]:
        """Each channel's path, in the order of ``channels``."""
        return self.path if isinstance(self.path, tuple) else (self.path,) * len(self.channels)

    def lead_samples(self) -> int:
        """Samples before t = 0 that the slowest channel's resonances filter from rest."""
        return max(p.lead_samples(self.sample_rate_Hz) for p in self.channel_paths)


@dataclass(frozen=True)
class Scenario(Serializable):
    """Everything that decides one simulated run.

    Attributes:
        transmission: motor and gear stage parameters.
        load: the load profile T_L(t).
        fault: a tooth fault, or ``None`` for a healthy gearbox.
        errors: manufacturing errors of the gears as a transmission error (run-out, pitch, profile;
            see ``ManufacturingErrors``), or ``None`` for perfect gears.
        sensor: channels, sampling rate, noise.
        duration_s: length of the output signal [s].
        seed: seeds the random load path and the sensor noise (>= 0).
        load_side: where the load torque acts (see ``LoadSide``); ``"motor"``
            is the paper-reproduction setting.
        motor_model: ``"quasi-static"`` (the paper) or ``"coupled"`` (see ``MotorModel``).
        solver: integration settings.
    """

    transmission: Transmission = Transmission()
    load: LoadProfile = SawtoothLoad()
    fault: Fault | None = None
    errors: ManufacturingErrors | None = None
    sensor: Sensor = Sensor()
    duration_s: float = 1.0
    seed: int = 0
    load_side: LoadSide = "motor"
    motor_model: MotorModel = "quasi-static"
    solver: SolverSettings = SolverSettings()

    def __post_init__(self) -> None:
        for name, kind, what in (("transmission", Transmission, "a Transmission"), ("sensor", Sensor, "a Sensor"),
                                 ("solver", SolverSettings, "SolverSettings"),
                                 ("load", LoadProfile, "a load profile (gear_env.physics.loads)"),
                                 ("fault", Fault | None, "a tooth fault (gear_env.physics.faults) or None"),
                                 ("errors", ManufacturingErrors | None, "ManufacturingErrors or None")):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"Scenario.{name} = {getattr(self, name)!r} must be {what}")
        check_range("Scenario", "duration_s", self.duration_s, 0.0, low_open=True)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"Scenario.seed = {self.seed!r} must be an integer >= 0")
        if self.load_side not in get_args(LoadSide):
            raise ValueError(f"Scenario.load_side = {self.load_side!r} must be one of {get_args(LoadSide)}")
        if self.motor_model not in get_args(MotorModel):
            raise ValueError(f"Scenario.motor_model = {self.motor_model!r} must be one of {get_args(MotorModel)}")
        if self.motor_model == "coupled" and (self.solver.method != "newmark" or self.solver.contact):
            raise ValueError("Scenario.motor_model = 'coupled' needs solver = SolverSettings(method='newmark', "
                             "contact=False): the exact solver takes the quasi-static motor only, and the coupled "
                             "mode integrates the linear mesh")
        if self.motor_model == "coupled" and self.solver.start == "steady":
            raise ValueError("Scenario.motor_model = 'coupled' integrates the linear mesh from its quasi-static start: "
                             "it takes SolverSettings.start = 'auto' or 'static'")
        if self.num_samples < 2:
            raise ValueError(
                f"Scenario.duration_s = {self.duration_s!r} gives fewer than 2 samples at "
                f"sensor.sample_rate_Hz = {self.sensor.sample_rate_Hz!r}"
            )
        if self.num_samples > MAX_SAMPLES:
            raise ValueError(
                f"Scenario.duration_s = {self.duration_s!r} at sensor.sample_rate_Hz = {self.sensor.sample_rate_Hz!r} "
                f"gives {self.num_samples:.4g} samples; at most {MAX_SAMPLES} (about 1 GB per channel and signal): "
                "shorten the duration or lower the rate"
            )
        warmup_samples = self.solver.warmup_s * self.sensor.sample_rate_Hz
        if warmup_samples > MAX_SAMPLES:
            raise ValueError(
                f"Scenario.solver.warmup_s = {self.solver.warmup_s!r} at sensor.sample_rate_Hz = "
                f"{self.sensor.sample_rate_Hz!r} gives {warmup_samples:.4g} warm-up samples; at most {MAX_SAMPLES}: "
                "a warm-up of a few times the slowest decay (0.1 s by default) is enough"
            )
        f_load = self.load.characteristic_frequency_Hz
        if f_load is not None and f_load > 0.5 * self.sensor.sample_rate_Hz:
            raise ValueError(
                f"Scenario.load = {self.load!r} varies at {f_load:g} Hz, above half the sample rate "
                f"({0.5 * self.sensor.sample_rate_Hz:g} Hz): the drive follows the load at the output samples, so "
                "it would alias away; at most half of sensor.sample_rate_Hz"
            )
        if self.solver.method == "exact" and _top_mode_Hz(self.transmission.gearbox) > self.solver.max_mode_Hz:
            raise ValueError(
                f"Scenario.transmission.gearbox has its highest eigenfrequency at "
                f"{_top_mode_Hz(self.transmission.gearbox):.5g} Hz (Kg = Kgmax), above SolverSettings.max_mode_Hz = "
                f"{self.solver.max_mode_Hz:g} Hz, the mode the exact solver's grid is built for: raise max_mode_Hz "
                f"(the grid then runs at {EXACT_GRID_PER_MODE} x it or more)"
            )
        if self.solver.method == "exact" and self.solver.contact and self.transmission.gearbox.mass_damping_per_s <= 0:
            raise ValueError(
                f"Scenario.transmission.gearbox.mass_damping_per_s = {self.transmission.gearbox.mass_damping_per_s!r}: "
                "the exact solver's contact law needs it > 0 (with the teeth apart and no mass damping the gears' "
                "relative rotation has no eigenbasis); give it a small value or use method = 'newmark'"
            )
        if self.solver.method == "newmark" and self.steps_per_sample > MAX_NEWMARK_STEPS_PER_SAMPLE:
            raise ValueError(
                f"Scenario.solver: Newmark would take {self.steps_per_sample} steps per output sample (the gear "
                f"stage's highest mode at {_top_mode_Hz(self.transmission.gearbox):.0f} Hz with max_frequency_error = "
                f"{self.solver.max_frequency_error!r} at {self.sensor.sample_rate_Hz:g} Hz); at most "
                f"{MAX_NEWMARK_STEPS_PER_SAMPLE}: raise max_frequency_error, or use method = 'exact'"
            )
        resonances = [r for p in self.sensor.channel_paths for r in p.resonances]
        if resonances:
            fs, factor = self.sensor.sample_rate_Hz, self.steps_per_sample
            needed = (_filter_span(factor, fs) + self.sensor.lead_samples() * factor) / (fs * factor)
            if self.solver.warmup_s < needed:
                slow = max(resonances, key=lambda r: r.decay_s)
                raise ValueError(
                    f"Scenario.solver.warmup_s = {self.solver.warmup_s!r} is shorter than the sensor path needs, "
                    f"{needed:.4g} s: 9 decay times of its slowest resonance ({slow.frequency_Hz:g} Hz, damping "
                    f"{slow.damping_ratio:g}) and the output filter's span; raise warmup_s"
                )
        if self.fault is not None:
            self.fault.check(self.transmission.gearbox)
        if self.errors is not None:
            self.errors.check(self.transmission.gearbox)
        peak = float(motor_torque_from_load(self.load.peak_Nm, self.transmission.gearbox, self.load_side))
        rating = self.transmission.rating
        if rating is not None and peak > rating.overload_limit * rating.rated_torque_Nm * (1 + 1e-12):
            raise ValueError(
                f"Scenario.load peaks at {self.load.peak_Nm:g} N m ({peak:g} N m at the pinion), "
                f"{peak / rating.rated_torque_Nm:.3g} x the stage's rated torque {rating.rated_torque_Nm:.4g} N m; "
                f"its overload limit (static capacity, ISO 6336) is {rating.overload_limit:.3g} x"
            )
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
        return int(round(self.duration_s * self.sensor.sample_rate_Hz))

    @property
    def steps_per_sample(self) -> int:
        """Internal integration steps per output sample (a multiple of 4, from the accuracy criterion)."""
        return _steps_per_sample(self.transmission.gearbox, self.sensor.sample_rate_Hz, self.solver)

    def generators(self) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
        """Independent (load, noise, sensor path) Generators from ``seed``: adding noise or a sensor path never
        changes the load path, and a sensor path never changes the white noise."""
        return tuple(np.random.default_rng(s) for s in np.random.SeedSequence(self.seed).spawn(3))

    @property
    def labels(self) -> dict[str, Any]:
        """Ground truth for learning, from the scenario itself.

        ``faulty`` is the main task's label: a local tooth fault (crack, spall, breakage) of severity > 0.
        Distributed wear is its own label, ``worn`` (it is told from the machine's own healthy history, not
        from a window alone). ``fault_type`` names the fault model ("healthy" without one);
        ``fault_wheel``/``fault_tooth`` are ``"all"``/-1 for wear and ``"none"``/-1 when healthy.

        The operating point: ``load_fraction`` is the load's midrange (half its minimum plus its peak) at
        the pinion over the stage's rated torque and ``line_load_N_per_mm`` the tangential force there over
        the face width (both NaN where the stage is not rated); ``static_deflection_m`` is the mesh's static
        deflection along the line of action at the load's minimum (its force over the mean mesh
        stiffness), and ``te_over_deflection`` the peak-to-peak of the manufacturing errors' pitch and
        profile parts over it (0 without errors, inf at no load): above about 1 the teeth can part.

        The nuisances: the gear stage's mean mesh stiffness and highest eigenfrequency (the mesh mode of
        the mean system), the ISO 1328 grade the errors were drawn at (-1 without), their size (largest
        run-out, largest single pitch deviation along the line of action, first profile harmonic; 0
        without errors), the white noise's SNR (NaN without) and the first channel's sensor path (NaN
        where a part is off).
        """
        f = self.fault
        local = isinstance(f, ToothCrack | ToothSpall | ToothBreakage)
        e, path, gb = self.errors, self.sensor.channel_paths[0], self.transmission.gearbox
        rating = self.transmission.rating
        low, high = (float(motor_torque_from_load(x, gb, self.load_side))
                     for x in (self.load.minimum_Nm, self.load.peak_Nm))
        deflection = low / gb.pinion_base_radius_m / gb.mean_mesh_stiffness_N_per_m
        shape = 0.0 if e is None else e.peak_to_peak_m(gb)
        pitch = [abs(a - b) for seq in (e.pinion_pitch_errors_m, e.wheel_pitch_errors_m) if seq
                 for a, b in zip(seq, seq[-1:] + seq[:-1], strict=True)] if e is not None else []
        return {
            "faulty": local and f.severity > 0,
            "worn": isinstance(f, Wear) and f.severity > 0,
            "fault_type": "healthy" if f is None else f.kind,
            "fault_wheel": f.wheel if local else ("all" if isinstance(f, Wear) else "none"),
            "fault_tooth": f.tooth if local else -1,
            "severity": 0.0 if f is None else float(f.severity),
            "load_family": self.load.kind,
            "load_frequency_Hz": self.load.characteristic_frequency_Hz,
            "load_peak_Nm": float(self.load.peak_Nm),
            "load_fraction": math.nan if rating is None else 0.5 * (low + high) / rating.rated_torque_Nm,
            "line_load_N_per_mm": (math.nan if rating is None else
                                   0.5 * (low + high) / gb.pitch_radii_m[0] / rating.face_width_m * 1e-3),
            "static_deflection_m": deflection,
            "te_over_deflection": (shape / deflection if deflection > 0 else math.inf) if shape else 0.0,
            "mean_mesh_stiffness_N_per_m": gb.mean_mesh_stiffness_N_per_m,
            "mesh_mode_Hz": _mesh_mode_Hz(gb),
            "accuracy_grade": -1 if e is None or e.accuracy_grade is None else e.accuracy_grade,
            "runout_m": 0.0 if e is None else max(e.pinion_runout_m, e.wheel_runout_m),
            "pitch_error_m": max(pitch, default=0.0),
            "profile_error_m": e.profile_errors_m[0] if e is not None and e.profile_errors_m else 0.0,
            "snr_dB": math.nan if self.sensor.snr_dB is None else self.sensor.snr_dB,
            "sensor_gain": path.gain,
            "sensor_orientation_deg": path.orientation_deg,
            "path_resonances": len(path.resonances),
            "bearing_noise_dB": math.nan if path.bearing_noise_dB is None else path.bearing_noise_dB,
            "pink_snr_dB": math.nan if path.pink_snr_dB is None else path.pink_snr_dB,
            "mains_Hz": math.nan if path.mains_Hz is None else path.mains_Hz,
            "spike_rate_Hz": path.spike_rate_Hz,
        }

    def to_json(self, indent: int | None = 2) -> str:
        """JSON text of the scenario; ``Scenario.from_json`` gives back an equal scenario."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> Scenario:
        """Parse ``to_json`` output; malformed JSON or fields raise ``ValueError``."""
        if not isinstance(text, str | bytes):
            raise ValueError(f"scenario JSON = {text!r} must be a str (Scenario.to_json output)")
        from gear_env.files import parse_json

        return cls.from_dict(parse_json(text, "scenario JSON"))


@functools.lru_cache(maxsize=512)
def _highest_mode_Hz(gb: Gearbox, mesh_stiffness_N_per_m: float) -> float:
    """The highest eigenfrequency at this Kg [Hz] (eigenvalues only: asked for every sampled scenario)."""
    lam = scipy.linalg.eigvalsh(stiffness_matrix(gb, mesh_stiffness_N_per_m), mass_matrix(gb))
    return float(np.sqrt(lam.max()) / (2.0 * np.pi))


def _mesh_mode_Hz(gb: Gearbox) -> float:
    """The highest eigenfrequency of the mean system (Kg at its time average) [Hz]."""
    return _highest_mode_Hz(gb, gb.mean_mesh_stiffness_N_per_m)


EXACT_GRID_PER_MODE = 5
"""The exact solver's grid rate over ``SolverSettings.max_mode_Hz``: measured within 0.5 % RMS of a finer
grid down to 2.6 grid points per period of the highest mode (2 kHz sensor, tests/test_exact.py)."""


def _top_mode_Hz(gb: Gearbox) -> float:
    """The highest eigenfrequency of the stiffest system (Kg = Kgmax) [Hz]."""
    return _highest_mode_Hz(gb, gb.mesh_stiffness_max_N_per_m)


@functools.lru_cache(maxsize=64)
def _filter_span(factor: int, sample_rate_Hz: float) -> int:
    """The anti-alias filters' span in internal samples (a Decimator built once per grid, not per scenario)."""
    return Decimator(factor, sample_rate_Hz, 10**9, 2).span


MAX_SAMPLES = 2**27
"""Output samples above which a scenario is refused before anything is allocated (its signals would take
about 1 GB each)."""

MAX_NEWMARK_STEPS_PER_SAMPLE = 4096
"""Newmark steps per output sample above which a scenario is refused: its run would take hours (the
defaults need 64-92 over the realistic preset)."""


@functools.lru_cache(maxsize=64)
def _steps_per_sample(gb: Gearbox, sample_rate_Hz: float, solver: SolverSettings) -> int:
    if solver.method == "exact":  # exact at any step: the grid samples the output and the drive
        need = EXACT_GRID_PER_MODE * solver.max_mode_Hz / sample_rate_Hz
        return FINAL_FACTOR * max(1, math.ceil(need / FINAL_FACTOR))
    # Cached: a modal analysis and a bisection per call cost more than a short simulation.
    f_top = float(modal_analysis(gb, gb.mesh_stiffness_max_N_per_m).frequencies_Hz.max())
    r = steps_per_output(f_top, sample_rate_Hz, solver.beta, solver.gamma, solver.max_frequency_error)
    return FINAL_FACTOR * math.ceil(r / FINAL_FACTOR)

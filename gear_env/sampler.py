"""ScenarioSampler: documented random distributions over scenarios.

One draw (``ScenarioSampler.sample(rng)``), in this order, all from the given
``numpy.random.Generator``:

1. Load family: uniform over ``load_families`` (or, when ``fixed_loads`` is set, one of
   those profiles, uniformly, as it is: e.g. the paper's two cases).
2. Mean load m ~ U(mean_torque_Nm); fluctuation amplitude A = U(amplitude_fraction)
   (default U(0.2, 1)) x the room left, min(max_peak_Nm - m, m - min_torque_Nm), so every load stays in
   [min_torque_Nm, max_peak_Nm] and never stalls the motor. With
   ``torque_reference = "stage"`` (the default) these three are per unit of the gear stage's rated
   torque (ISO 6336, ``Transmission.rating``), with ``"rated"`` of the motor's, both at the side where
   the load acts, and are scaled to N m first; ``"absolute"`` reads N m.
3. Frequency f (repetition frequency of periodic loads, fundamental of
   harmonics, bandwidth of the random load): log-uniform over the allowed
   set, the union of ``frequency_ranges_Hz`` minus
   ``excluded_frequency_ranges_Hz``. Constant and ramp loads have none.
4. Family parameters: sawtooth low/high m -+ A, rise fraction U(0.5, 1);
   sine amplitude A, phase U(0, 2 pi); square low/high m -+ A, duty U(0.2,
   0.8); harmonics: 2-4 harmonics with amplitudes A (1/k) / sum(1/k) and
   random phases; random: deviation A; digging: low/high m -+ A, rise
   fraction U(0.6, 0.95), cycle-to-cycle variation U(0, 0.3); ramp: from m -+ A
   to m +- A (direction random), starting at U(0, duration/2), lasting 0 (a
   step) with probability 1/2, else U(0, duration/4).
5. Fault: with probability ``fault_probability`` one fault, kind uniform over
   ``fault_kinds``; local faults on a wheel uniform over ``fault_wheels`` and a
   tooth uniform over its teeth, severity U(severity_range); spall centre
   U(0.1, 0.9) and width U(0.05, 0.3), cut to the contact path's ends; wear
   severity U(wear_severity_range).
6. Sensor: ``channels`` at ``sample_rate_Hz``; SNR U(snr_dB_range) dB, or clean
   if ``snr_dB_range`` is None.
7. Seed of the scenario (its random load path and noise): integers(2**63).
8. Realism: the enabled nuisances of ``realism`` (``gear_env.realism``): the
   gear stage drawn around ``transmission``, the manufacturing errors and the
   sensor path (one per channel), from a stream of the scenario's own seed
   (``Realism.stream``), not from ``rng``: a sampler with and one without
   nuisances draw the same loads, faults and seeds.

Two presets: ``ScenarioSampler()``, the calibrated realistic task (the default of the envs and the
recipes): ``REALISTIC_TRANSMISSION``, a stage rated by ISO 6336 with a motor sized to it, loads at
0.35-0.9 of the rated torque and never below 0.3 of it (the nominal regime: 110-290 N/mm of line load),
local faults, every nuisance; and ``ScenarioSampler.paper()``, the clean task of the paper (its stage,
motor and loads of 8-24 N m, no nuisance).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from gear_env.physics.errors import ManufacturingErrors
from gear_env.physics.faults import FAULT_KINDS, LOCAL_FAULT_KINDS, ToothBreakage, ToothCrack, ToothSpall, Wear
from gear_env.physics.loads import (
    LOAD_KINDS,
    ConstantLoad,
    DiggingLoad,
    HarmonicLoad,
    LoadProfile,
    RampLoad,
    RandomLoad,
    SawtoothLoad,
    SineLoad,
    SquareLoad,
)
from gear_env.physics.motor import LoadSide, motor_torque_from_load
from gear_env.physics.params import Transmission, check_range
from gear_env.physics.sensor_path import SensorPath
from gear_env.realism import REALISTIC_TRANSMISSION, Realism
from gear_env.scenario import CHANNELS, Channel, MotorModel, Scenario, Sensor, SolverSettings
from gear_env.serialize import Serializable

__all__ = ["Machine", "ScenarioSampler"]

TorqueReference = Literal["absolute", "rated", "stage"]
"""How the sampler's torque fields read: in N m, per unit of the motor's rated torque, or per unit of the gear
stage's rated torque."""

UNTIMED_FAMILIES = ("constant", "ramp")
"""Load families without a characteristic frequency: the frequency ranges do not filter them."""


@dataclass(frozen=True)
class Machine:
    """One gearbox as installed, as a sampler draws it (``ScenarioSampler.machine``): its gear stage, its
    manufacturing errors and its sensor path (one per channel where there are several). Every window of one
    machine shares them; its loads, fault, noise and seed are drawn per window."""

    transmission: Transmission
    errors: ManufacturingErrors | None
    path: SensorPath | tuple[SensorPath, ...]


@dataclass(frozen=True)
class ScenarioSampler(Serializable):
    """Draws scenarios from the distributions in the module docstring.

    Attributes:
        transmission: the machine (fixed for every draw).
        duration_s: signal length [s].
        load_families: load kinds to draw from (see ``LOAD_KINDS``).
        fixed_loads: if not empty, the loads to draw from instead (uniformly),
            each checked against the motor; the family and frequency fields
            then do not apply.
        frequency_ranges_Hz: allowed (low, high) ranges of the load frequency [Hz].
        excluded_frequency_ranges_Hz: ranges removed from the allowed ones [Hz].
        mean_torque_Nm: (low, high) range of the mean load [N m].
        amplitude_fraction: (low, high) of the fluctuation amplitude, as a fraction of the room the mean load
            leaves inside [min_torque_Nm, max_peak_Nm] [-].
        min_torque_Nm, max_peak_Nm: bounds every load stays within [N m];
            max_peak_Nm must not exceed the motor's breakdown torque.
        torque_reference: ``"absolute"`` (the three torque fields in N m), ``"rated"`` (per unit of the
            motor's rated torque) or ``"stage"`` (per unit of the gear stage's rated torque, which needs
            ``transmission.rating``), both referred to the load side: a rig's loads as fractions of its rating.
        fault_probability: probability that a scenario has a fault [-].
        fault_kinds: fault kinds to draw from (see ``FAULT_KINDS``); the default, the local faults only
            (``LOCAL_FAULT_KINDS``): wear is labelled ``worn``, not ``faulty``.
        fault_wheels: wheels local faults may sit on.
        severity_range: (low, high) severity of crack, spall and breakage [-].
        wear_severity_range: (low, high) severity of wear [-].
        channels, sample_rate_Hz: the sensor (see ``Sensor``).
        snr_dB_range: (low, high) SNR [dB], or None for clean signals.
        load_side, motor_model, solver: as in ``Scenario``, fixed; the solver defaults to the exact one, whose
            grid every drawn gear stage shares (Newmark's step would follow each one's highest mode).
        realism: the nuisances drawn per scenario and their ranges (``Realism``); the default draws all of
            them (the realistic task), ``Realism(nuisances=())`` none (the clean task of the paper).
    """

    transmission: Transmission = REALISTIC_TRANSMISSION
    duration_s: float = 0.5
    load_families: tuple[str, ...] = tuple(LOAD_KINDS)
    fixed_loads: tuple[LoadProfile, ...] = ()
    frequency_ranges_Hz: tuple[tuple[float, float], ...] = ((1.0, 40.0),)
    excluded_frequency_ranges_Hz: tuple[tuple[float, float], ...] = ()
    mean_torque_Nm: tuple[float, float] = (0.35, 0.9)
    amplitude_fraction: tuple[float, float] = (0.2, 1.0)
    min_torque_Nm: float = 0.3
    max_peak_Nm: float = 1.0
    torque_reference: TorqueReference = "stage"
    fault_probability: float = 0.5
    fault_kinds: tuple[str, ...] = LOCAL_FAULT_KINDS
    fault_wheels: tuple[str, ...] = ("pinion", "wheel")
    severity_range: tuple[float, float] = (0.2, 1.0)
    wear_severity_range: tuple[float, float] = (0.02, 0.2)
    channels: tuple[Channel, ...] = ("y1",)
    sample_rate_Hz: float = 20000.0
    snr_dB_range: tuple[float, float] | None = (10.0, 40.0)
    load_side: LoadSide = "motor"
    motor_model: MotorModel = "quasi-static"
    solver: SolverSettings = SolverSettings(method="exact")
    realism: Realism = Realism()

    def __post_init__(self) -> None:
        name = "ScenarioSampler"
        if not isinstance(self.transmission, Transmission):
            raise ValueError(f"{name}.transmission = {self.transmission!r} must be a Transmission")
        if not isinstance(self.solver, SolverSettings):
            raise ValueError(f"{name}.solver = {self.solver!r} must be a SolverSettings")
        for field, kinds in (("load_side", LoadSide), ("motor_model", MotorModel)):
            if getattr(self, field) not in get_args(kinds):
                raise ValueError(f"{name}.{field} = {getattr(self, field)!r} must be one of {get_args(kinds)}")
        check_range(name, "duration_s", self.duration_s, 0.0, low_open=True)
        check_range(name, "sample_rate_Hz", self.sample_rate_Hz, 0.0, low_open=True)
        _check_choices(name, "load_families", self.load_families, tuple(LOAD_KINDS))
        _check_choices(name, "fault_kinds", self.fault_kinds, tuple(FAULT_KINDS), allow_empty=True)
        _check_choices(name, "fault_wheels", self.fault_wheels, ("pinion", "wheel"))
        _check_choices(name, "channels", self.channels, CHANNELS)
        for field in ("frequency_ranges_Hz", "excluded_frequency_ranges_Hz"):
            if not isinstance(getattr(self, field), tuple):
                raise ValueError(f"{name}.{field} = {getattr(self, field)!r} must be a tuple of (low, high) pairs")
            for i, r in enumerate(getattr(self, field)):
                _check_pair(name, f"{field}[{i}]", r, 0.0, math.inf, low_open=True)
        if self.torque_reference not in get_args(TorqueReference):
            raise ValueError(f"{name}.torque_reference = {self.torque_reference!r} must be one of "
                             f"{get_args(TorqueReference)}")
        if self.torque_reference == "stage" and self.transmission.rating is None:
            raise ValueError(f"{name}.torque_reference = 'stage' needs a rated stage: transmission.rating is None "
                             "(build the transmission with gear_env.rig from design data, or use 'absolute')")
        check_range(name, "min_torque_Nm", self.min_torque_Nm, 0.0)
        per_nm = float(motor_torque_from_load(1.0, self.transmission.gearbox, self.load_side))
        limit = self.transmission.motor.breakdown_torque_Nm / per_nm / self.torque_unit_Nm
        bound = "the motor's breakdown torque"
        rating = self.transmission.rating
        if rating is not None:  # the stage's static capacity bounds the peaks too
            static = rating.overload_limit * rating.rated_torque_Nm / per_nm / self.torque_unit_Nm
            if static < limit:
                limit, bound = static, "the stage's overload limit (static capacity, ISO 6336)"
        try:
            check_range(name, "max_peak_Nm", self.max_peak_Nm, self.min_torque_Nm, limit, low_open=True)
        except ValueError as err:
            raise ValueError(f"{err}: its top is {bound}, in the units of torque_reference = "
                             f"{self.torque_reference!r}") from None
        _check_pair(name, "mean_torque_Nm", self.mean_torque_Nm, self.min_torque_Nm, self.max_peak_Nm)
        _check_pair(name, "amplitude_fraction", self.amplitude_fraction, 0.0, 1.0)
        check_range(name, "fault_probability", self.fault_probability, 0.0, 1.0)
        if self.fault_probability > 0 and not self.fault_kinds:
            raise ValueError(f"{name}.fault_kinds is empty but fault_probability = {self.fault_probability!r} > 0")
        _check_pair(name, "severity_range", self.severity_range, 0.0, 1.0, low_open=True)
        _check_pair(name, "wear_severity_range", self.wear_severity_range, 0.0, 1.0, low_open=True)
        if self.snr_dB_range is not None:
            _check_pair(name, "snr_dB_range", self.snr_dB_range, -60.0, 200.0)
        if not isinstance(self.realism, Realism):
            raise ValueError(f"{name}.realism = {self.realism!r} must be a Realism")
        if not isinstance(self.fixed_loads, tuple) or not all(isinstance(x, LoadProfile) for x in self.fixed_loads):
            raise ValueError(f"{name}.fixed_loads = {self.fixed_loads!r} must be a tuple of load profiles")
        for load in self.fixed_loads:  # the Scenario checks it against the motor
            Scenario(transmission=self.transmission, load=load, load_side=self.load_side, duration_s=self.duration_s,
                     sensor=self._sensor(None), solver=self.solver)
        timed = [f for f in self.load_families if f not in UNTIMED_FAMILIES and not self.fixed_loads]
        if timed and not self.allowed_frequency_ranges_Hz:
            raise ValueError(
                f"{name}: frequency_ranges_Hz = {self.frequency_ranges_Hz!r} minus excluded_frequency_ranges_Hz = "
                f"{self.excluded_frequency_ranges_Hz!r} leaves no frequency for the load families {timed}"
            )
        # Validates the fixed parts once (sensor, durations, solver, motor model).
        lightest = ConstantLoad(self.mean_torque_Nm[0] * self.torque_unit_Nm)
        try:
            fixed = Scenario(transmission=self.transmission, load=lightest,
                             sensor=self._sensor(None), duration_s=self.duration_s, load_side=self.load_side,
                             motor_model=self.motor_model, solver=self.solver)
        except ValueError as err:  # the sampler's fields, as the scenarios it draws would meet them
            raise ValueError(f"{name}: its scenarios would be refused: {err}") from None
        # The exact solver's grid must hold the stiffest gear stage the realism can draw.
        try:
            dataclasses.replace(fixed, transmission=dataclasses.replace(
                self.transmission, gearbox=self.realism.stiffest(self.transmission.gearbox)))
        except ValueError as err:
            raise ValueError(f"{name}: the realism's stiffest gear stage (the ends of its structure ranges) does not "
                             f"fit solver.max_mode_Hz: {err}") from None
        # The warm-up must hold the slowest sensor-path resonance the realism can draw.
        try:
            dataclasses.replace(fixed, sensor=dataclasses.replace(
                fixed.sensor, path=self.realism.slowest_path(self.sample_rate_Hz)))
        except ValueError as err:
            raise ValueError(f"{name}.solver.warmup_s = {self.solver.warmup_s!r} is too short for the realism's "
                             f"slowest transfer resonance (realism.resonance_low_Hz, resonance_damping): {err}"
                             ) from None

    @classmethod
    def paper(cls, **changes) -> ScenarioSampler:
        """The clean task of the paper: its stage and motor (``Transmission()``), loads of 8-24 N m in
        [2, 30] N m, no nuisance; ``changes`` replace any field."""
        return cls(**{"transmission": Transmission(), "torque_reference": "absolute", "mean_torque_Nm": (8.0, 24.0),
                      "min_torque_Nm": 2.0, "max_peak_Nm": 30.0, "realism": Realism(nuisances=())} | changes)

    @property
    def torque_unit_Nm(self) -> float:
        """N m per unit of the torque fields: 1, or the motor's or the stage's rated torque referred to the
        load side."""
        if self.torque_reference == "absolute":
            return 1.0
        gb = self.transmission.gearbox
        rated = (self.transmission.motor.full_load_torque_Nm if self.torque_reference == "rated"
                 else self.transmission.rating.rated_torque_Nm)
        return rated / float(motor_torque_from_load(1.0, gb, self.load_side))

    @property
    def allowed_frequency_ranges_Hz(self) -> tuple[tuple[float, float], ...]:
        """The allowed load frequencies as disjoint sorted ranges [Hz]."""
        ranges = _union(self.frequency_ranges_Hz)
        for lo, hi in self.excluded_frequency_ranges_Hz:
            ranges = [piece for a, b in ranges for piece in ((a, min(b, lo)), (max(a, hi), b)) if piece[1] > piece[0]]
        return tuple(ranges)

    def machine(self, seed: int) -> Machine:
        """The machine of a seed: the realism's gear stage, errors and sensor path, drawn as ``sample`` draws
        a scenario's from its seed (``Realism.stream``)."""
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed < 2**63:
            raise ValueError(f"seed = {seed!r} must be an integer in [0, 2**63)")
        return Machine(*self.realism.draw(Realism.stream(int(seed)), self.transmission, self.sample_rate_Hz,
                                          len(self.channels)))

    def sample(self, rng: np.random.Generator, machine: Machine | None = None) -> Scenario:
        """One scenario drawn from ``rng``; on ``machine`` (``ScenarioSampler.machine``) where given, else on
        the machine of its own seed. ``rng`` is drawn from the same way in both cases."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng = {rng!r} must be a numpy.random.Generator (np.random.default_rng(seed))")
        if machine is not None and not isinstance(machine, Machine):
            raise ValueError(f"machine = {machine!r} must be a Machine (ScenarioSampler.machine(seed))")
        if self.fixed_loads:
            load = self.fixed_loads[rng.integers(len(self.fixed_loads))]
        else:
            load = self._load(self.load_families[rng.integers(len(self.load_families))], rng)
        fault = self._fault(rng) if rng.random() < self.fault_probability else None
        snr = None if self.snr_dB_range is None else float(rng.uniform(*self.snr_dB_range))
        seed = int(rng.integers(2**63))
        machine = machine or self.machine(seed)
        return Scenario(
            transmission=machine.transmission,
            load=load,
            fault=fault,
            errors=machine.errors,
            sensor=dataclasses.replace(self._sensor(snr), path=machine.path),
            duration_s=self.duration_s,
            seed=seed,
            load_side=self.load_side,
            motor_model=self.motor_model,
            solver=self.solver,
        )

    def _sensor(self, snr: float | None) -> Sensor:
        return Sensor(channels=self.channels, sample_rate_Hz=self.sample_rate_Hz, snr_dB=snr)

    def _frequency(self, rng: np.random.Generator) -> float:
        ranges = self.allowed_frequency_ranges_Hz
        widths = np.array([math.log(b / a) for a, b in ranges])
        lo, hi = ranges[rng.choice(len(ranges), p=widths / widths.sum())]
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))

    def _load(self, family: str, rng: np.random.Generator):
        unit = self.torque_unit_Nm
        m = float(rng.uniform(*self.mean_torque_Nm)) * unit
        room = min(self.max_peak_Nm * unit - m, m - self.min_torque_Nm * unit)
        a = float(rng.uniform(*self.amplitude_fraction)) * room
        if family == "constant":
            return ConstantLoad(torque_Nm=m)
        if family == "ramp":
            sign = 1.0 if rng.random() < 0.5 else -1.0
            ramp = 0.0 if rng.random() < 0.5 else float(rng.uniform(0.0, self.duration_s / 4))
            return RampLoad(start_Nm=m - sign * a, end_Nm=m + sign * a,
                            start_time_s=float(rng.uniform(0.0, self.duration_s / 2)), ramp_duration_s=ramp)
        f = self._frequency(rng)
        if family == "sawtooth":
            return SawtoothLoad(low_Nm=m - a, high_Nm=m + a, frequency_Hz=f, rise_fraction=float(rng.uniform(0.5, 1.0)))
        if family == "sine":
            return SineLoad(mean_Nm=m, amplitude_Nm=a, frequency_Hz=f, phase_rad=float(rng.uniform(0, 2 * math.pi)))
        if family == "square":
            return SquareLoad(low_Nm=m - a, high_Nm=m + a, frequency_Hz=f, duty=float(rng.uniform(0.2, 0.8)))
        if family == "harmonics":
            k = np.arange(1, rng.integers(2, 5) + 1)
            weights = (1.0 / k) / (1.0 / k).sum()
            return HarmonicLoad.with_random_phases(rng, mean_Nm=m, fundamental_Hz=f,
                                                   amplitudes_Nm=tuple(float(x) for x in a * weights))
        if family == "random":
            return RandomLoad(mean_Nm=m, deviation_Nm=a, bandwidth_Hz=f)
        assert family == "digging", family  # load_families is validated against LOAD_KINDS
        return DiggingLoad(low_Nm=m - a, high_Nm=m + a, frequency_Hz=f, rise_fraction=float(rng.uniform(0.6, 0.95)),
                           variation=float(rng.uniform(0.0, 0.3)))

    def _fault(self, rng: np.random.Generator):
        kind = self.fault_kinds[rng.integers(len(self.fault_kinds))]
        if kind == "wear":
            return Wear(severity=float(rng.uniform(*self.wear_severity_range)))
        wheel = self.fault_wheels[rng.integers(len(self.fault_wheels))]
        gb = self.transmission.gearbox
        tooth = int(rng.integers(gb.pinion_teeth if wheel == "pinion" else gb.wheel_teeth))
        severity = float(rng.uniform(*self.severity_range))
        if kind == "spall":
            # Centre and extent drawn apart, then cut to the path's ends.
            centre, extent = float(rng.uniform(0.1, 0.9)), float(rng.uniform(0.05, 0.3))
            lo, hi = max(centre - 0.5 * extent, 0.0), min(centre + 0.5 * extent, 1.0)
            return ToothSpall(wheel=wheel, tooth=tooth, severity=severity, position=0.5 * (lo + hi), width=hi - lo)
        cls = {"crack": ToothCrack, "breakage": ToothBreakage}[kind]
        return cls(wheel=wheel, tooth=tooth, severity=severity)


def _check_choices(owner: str, name: str, values: tuple, allowed: tuple, allow_empty: bool = False) -> None:
    if not isinstance(values, tuple) or (not values and not allow_empty):
        raise ValueError(f"{owner}.{name} = {values!r} must be a non-empty tuple of {allowed}")
    for v in values:
        if v not in allowed:
            raise ValueError(f"{owner}.{name} contains {v!r}; allowed: {allowed}")
    if len(set(values)) != len(values):
        raise ValueError(f"{owner}.{name} = {values!r} repeats an entry")


def _check_pair(owner: str, name: str, pair: tuple, low: float, high: float, low_open: bool = False) -> None:
    if not isinstance(pair, tuple) or len(pair) != 2:
        raise ValueError(f"{owner}.{name} = {pair!r} must be a (low, high) pair")
    check_range(owner, f"{name}[0]", pair[0], low, high, low_open=low_open)
    check_range(owner, f"{name}[1]", pair[1], pair[0], high)


def _union(ranges: tuple[tuple[float, float], ...]) -> list[tuple[float, float]]:
    merged: list[tuple[float, float]] = []
    for lo, hi in sorted(ranges):
        if merged and lo <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(hi, merged[-1][1]))
        elif hi > lo:
            merged.append((lo, hi))
    return merged


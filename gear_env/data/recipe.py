"""Dataset recipes: what to sample, how much of it, and which features to store.

A recipe is a TOML file (``datasets/*.toml``)::

    name = "quick"
    seed = 0
    chunk_size = 16          # samples per chunk: the unit of work, of seeding and of an atomic write
    store_signals = true     # also store the raw sensor signals

    [sampler]                # ScenarioSampler fields; anything left out keeps its preset's value
    preset = "realistic"     # or "paper": ScenarioSampler.paper() (its stage, motor and loads, no nuisance)
    duration_s = 0.25
    [sampler.solver]
    method = "exact"

    [sampler.rig.gear]       # optional: the machine from design data (gear_env.physics.geometry)
    module_m = 0.002
    pinion_teeth = 32
    wheel_teeth = 80
    face_width_m = 0.02
    [sampler.rig.motor]      # a MotorNameplate; left out: the paper's motor
    rated_power_W = 2200.0
    [sampler.rig.structure]  # other Gearbox fields (masses, bearings, shafts, damping)
    block1_mass_kg = 3.0
    [sampler.rig.rating]     # how the stage is rated (ISO 6336, gear_env.physics.rating.Rating)
    material = "nitrided"

    [splits.train]
    size = 64
    [splits.test]
    size = 32
    sampler = { frequency_ranges_Hz = [[8.0, 16.0]] }   # replaces these sampler fields for this split

    [features.swvd]
    kind = "swvd"            # one of FEATURE_KINDS; the rest are the extractor's parameters
    n_freqs = 256

A recipe of machines with a history (what condition monitoring has: a machine's own healthy records)
has a ``[machines]`` table, and each split gives its number of ``machines`` instead of a ``size``::

    [machines]
    baseline_windows = 8     # healthy windows per machine: its history (0: none, or at least 2)
    windows = 8              # later windows per machine, healthy or faulty (the sampler's faults)
    baseline_sampler = { mean_torque_Nm = [0.5, 0.75] }   # the history's loads (load fields only)
    shared_fault = false     # true: the later windows share one fault, the first's (one machine, one
                             # condition, seen at several loads: the active env's load levels)

    [splits.train]
    machines = 48

Each machine (one drawn gear stage, errors and sensor path: ``ScenarioSampler.machine``) is one chunk:
its baseline windows first (healthy, from the sampler with ``baseline_sampler``'s fields), then its later
windows; the labels ``machine`` (its index in the split) and ``baseline`` tell them apart.

Every error names the file and the key.
"""

from __future__ import annotations

import hashlib
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gear_env.features import (
    ANGLE_EXTRACTORS,
    STFT,
    ConditionIndicators,
    EnvelopeOrderSpectrum,
    EnvelopeSpectrum,
    OrderSpectrum,
    OrderSTFT,
    OrderWignerVille,
    Spectrum,
    SynchronousAverage,
    WignerVille,
)
from gear_env.files import read_text
from gear_env.physics.geometry import GearDesign, MotorNameplate, rig
from gear_env.physics.motor import motor_torque_from_load, running_speed
from gear_env.physics.rating import Rating
from gear_env.sampler import ScenarioSampler
from gear_env.serialize import from_dict, to_dict

__all__ = ["ANGLE_KINDS", "BASELINE_FIELDS", "FEATURE_KINDS", "Machines", "Recipe", "RecipeError", "Split",
           "load_recipe", "parse_recipe"]

FEATURE_KINDS: dict[str, type] = {
    "spectrum": Spectrum,
    "envelope": EnvelopeSpectrum,
    "stft": STFT,
    "swvd": WignerVille,
    "order": OrderSpectrum,
    "tsa": SynchronousAverage,
    "order_stft": OrderSTFT,
    "order_swvd": OrderWignerVille,
    "indicators": ConditionIndicators,
    "envelope_order": EnvelopeOrderSpectrum,
}
"""Feature kinds a recipe may store, and the extractor each builds."""
ANGLE_KINDS = tuple(kind for kind, cls in FEATURE_KINDS.items() if cls in ANGLE_EXTRACTORS)
"""Kinds computed from the tachometer (angle domain); the others get ``fs_Hz`` from the sampler."""

_TOP_KEYS = ("name", "description", "seed", "chunk_size", "store_signals", "machines", "sampler", "splits",
             "features")

BASELINE_FIELDS = ("load_families", "fixed_loads", "frequency_ranges_Hz", "excluded_frequency_ranges_Hz",
                   "mean_torque_Nm", "amplitude_fraction", "min_torque_Nm", "max_peak_Nm", "snr_dB_range")
"""Sampler fields a machine's history may set apart from its later windows: how it was loaded and heard,
never the machine itself (stage, errors, path, sensor) nor its faults (a history is healthy)."""


class RecipeError(ValueError):
    """A recipe that cannot be built: the message names the file and the key."""


@dataclass(frozen=True)
class Machines:
    """The ``[machines]`` table: windows per machine."""

    baseline_windows: int
    windows: int
    shared_fault: bool = False

    @property
    def per_machine(self) -> int:
        return self.baseline_windows + self.windows


@dataclass(frozen=True)
class Split:
    """One split: how many samples, drawn from which sampler; in a recipe of machines, how many machines and
    the sampler of their healthy history (``baseline_sampler``: no faults, the history's loads)."""

    size: int
    sampler: ScenarioSampler
    machines: int = 0
    baseline_sampler: ScenarioSampler | None = None


@dataclass(frozen=True)
class Recipe:
    """A parsed, validated recipe (see the module docstring for the file format).

    Attributes:
        name, description: free text.
        seed: root of every chunk's seed (``chunk_seed``).
        chunk_size: samples per chunk (a recipe of machines: one machine's windows).
        store_signals: whether the raw signals are stored.
        machines: the ``[machines]`` table, None for a recipe of independent windows.
        splits: split name -> ``Split``, in file order.
        features: feature name -> extractor (time-domain ones built with the
            sampler's sampling rate; angle-domain ones take the tachometer).
        feature_params: feature name -> its kind and every field of its extractor (defaults included).
        text: the file's text; ``sha256`` its hash (the dataset's identity).
    """

    name: str
    description: str
    seed: int
    chunk_size: int
    store_signals: bool
    splits: dict[str, Split]
    features: dict[str, Any]
    feature_params: dict[str, dict]
    text: str
    sha256: str
    machines: Machines | None = None

    def chunks(self, split: str) -> int:
        """Number of chunks of a split (the last may be short)."""
        return -(-self.splits[split].size // self.chunk_size)

    def chunk_seed(self, split: str, chunk: int) -> np.random.SeedSequence:
        """Seed of one chunk: from the recipe seed, the split's position and the chunk index only,
        so that the data do not depend on how many workers build them or in which order."""
        return np.random.SeedSequence([self.seed, list(self.splits).index(split), chunk])


RECIPES = Path(__file__).resolve().parents[1] / "recipes"
"""The recipes shipped with the package (``datasets/`` in a checkout links here)."""


def recipe_path(recipe: str | Path) -> Path:
    """A recipe file, or the name of a shipped one (``"quick"`` for ``recipes/quick.toml``)."""
    path = Path(recipe)
    if path.exists() or path.suffix or len(path.parts) > 1:
        return path
    shipped = RECIPES / f"{path}.toml"
    if not shipped.exists():
        names = sorted(p.stem for p in RECIPES.glob("*.toml"))
        raise RecipeError(f"recipe = {str(recipe)!r} is neither a file nor a shipped recipe; shipped: {names}")
    return shipped


def load_recipe(path: str | Path) -> Recipe:
    """Read and validate a recipe file, or a shipped recipe by name (``recipe_path``)."""
    path = recipe_path(path)
    try:
        text = read_text(path, "recipe")
    except ValueError as err:
        raise RecipeError(str(err)) from None
    return parse_recipe(text, str(path))


def parse_recipe(text: str, where: str = "<recipe>") -> Recipe:
    """Validate recipe text; ``where`` names it in errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise RecipeError(f"{where}: not valid TOML: {err}") from None
    for key in data:
        if key not in _TOP_KEYS:
            raise RecipeError(f"{where}: unknown key {key!r}; allowed: {', '.join(_TOP_KEYS)}")
    for key in ("name", "seed", "splits", "features"):
        if key not in data:
            raise RecipeError(f"{where}: missing key {key!r}")
    name = _typed(where, "name", data["name"], str)
    description = _typed(where, "description", data.get("description", ""), str)
    seed = _typed(where, "seed", data["seed"], int)
    if seed < 0:
        raise RecipeError(f"{where}: seed = {seed} must be >= 0")
    machines, history = _machines(where, data)
    if machines is not None and "chunk_size" in data:
        raise RecipeError(f"{where}: chunk_size is set by [machines] (one machine's {machines.per_machine} windows "
                          "per chunk); remove it")
    chunk_size = machines.per_machine if machines else _typed(where, "chunk_size", data.get("chunk_size", 16), int)
    if chunk_size < 1:
        raise RecipeError(f"{where}: chunk_size = {chunk_size} must be >= 1")
    store_signals = _typed(where, "store_signals", data.get("store_signals", False), bool)
    base = _with_preset(where, _with_rig(where, "sampler", _typed(where, "sampler", data.get("sampler", {}), dict)))
    count = "machines" if machines else "size"
    splits = {}
    for split, spec in _typed(where, "splits", data["splits"], dict).items():
        spec = _typed(where, f"splits.{split}", spec, dict)
        for key in spec:
            if key not in (count, "sampler"):
                other = f" (a recipe {'with' if machines else 'without'} [machines] counts its splits in {count})"
                raise RecipeError(f"{where}: unknown key 'splits.{split}.{key}'; allowed: {count}, sampler"
                                  + (other if key in ("size", "machines") else ""))
        if count not in spec:
            raise RecipeError(f"{where}: missing key 'splits.{split}.{count}'")
        size = _typed(where, f"splits.{split}.{count}", spec[count], int)
        if size < 1:
            raise RecipeError(f"{where}: splits.{split}.{count} = {size} must be >= 1")
        overrides = _with_rig(where, f"splits.{split}.sampler",
                              _typed(where, f"splits.{split}.sampler", spec.get("sampler", {}), dict))
        key = f"splits.{split}.sampler" if overrides else "sampler"
        try:
            sampler = from_dict(ScenarioSampler, base | overrides, "ScenarioSampler")
        except ValueError as err:
            raise RecipeError(f"{where}: [{key}] {err}") from None
        if machines is None:
            splits[split] = Split(size=size, sampler=sampler)
            continue
        try:
            baseline = from_dict(ScenarioSampler, base | overrides | history | {"fault_probability": 0.0},
                                 "ScenarioSampler")
        except ValueError as err:
            raise RecipeError(f"{where}: [machines.baseline_sampler] (split {split!r}) {err}") from None
        splits[split] = Split(size=size * machines.per_machine, sampler=sampler, machines=size,
                              baseline_sampler=baseline)
    if not splits:
        raise RecipeError(f"{where}: splits is empty: at least one split is needed")
    rates = {s.sampler.sample_rate_Hz for s in splits.values()}
    durations = {s.sampler.duration_s for s in splits.values()}
    if len(rates) > 1 or len(durations) > 1:
        raise RecipeError(f"{where}: every split must share sampler.sample_rate_Hz and sampler.duration_s "
                          f"(features of one shape); got {sorted(rates)} Hz and {sorted(durations)} s")
    fs = rates.pop()
    features, params = {}, {}
    for fname, spec in _typed(where, "features", data["features"], dict).items():
        spec = dict(_typed(where, f"features.{fname}", spec, dict))
        kind = spec.pop("kind", None)
        if kind not in FEATURE_KINDS:
            raise RecipeError(f"{where}: features.{fname}.kind = {kind!r} must be one of {list(FEATURE_KINDS)}")
        cls = FEATURE_KINDS[kind]
        if "fs_Hz" in spec:
            raise RecipeError(f"{where}: features.{fname}.fs_Hz is set by sampler.sample_rate_Hz; remove it")
        args = spec if kind in ANGLE_KINDS else {"fs_Hz": fs} | spec
        if kind in ANGLE_KINDS and "revolutions" not in spec:
            raise RecipeError(f"{where}: features.{fname}.revolutions is required for kind {kind!r} "
                              "(it fixes the feature's shape)")
        try:
            features[fname] = from_dict(cls, args, cls.__name__)
        except (ValueError, TypeError) as err:
            raise RecipeError(f"{where}: [features.{fname}] {err}") from None
        # Every field, defaults included: a model's record then says exactly how its input was made
        # (the scale above all: dB features are fed to the network as they are, linear ones as log10).
        params[fname] = {"kind": kind} | to_dict(features[fname])
    angle = {fname: param["revolutions"] for fname, param in params.items() if param["kind"] in ANGLE_KINDS}
    for split, spec in splits.items() if angle else ():
        fewest, speed = _fewest_revolutions(spec.sampler)
        for fname, revolutions in angle.items():
            if revolutions > fewest:
                allowed = f"at most {fewest}, or" if fewest else "it needs"
                raise RecipeError(
                    f"{where}: features.{fname}.revolutions = {revolutions} exceeds the {fewest} whole pinion "
                    f"revolutions a window of split {split!r} may hold ({spec.sampler.duration_s:g} s at {speed:.0f} "
                    f"rpm, the motor's speed under the sampler's largest torque): {allowed} longer windows "
                    "(sampler.duration_s)")
    if not features and not store_signals:
        raise RecipeError(f"{where}: features is empty and store_signals is false: nothing to store")
    return Recipe(name=name, description=description, seed=seed, chunk_size=chunk_size,
                  store_signals=store_signals, splits=splits, features=features, feature_params=params,
                  text=text, sha256=hashlib.sha256(text.encode()).hexdigest(), machines=machines)


def _machines(where: str, data: dict) -> tuple[Machines | None, dict]:
    """The ``[machines]`` table (None without one) and its baseline sampler's fields."""
    if "machines" not in data:
        return None, {}
    spec = _typed(where, "machines", data["machines"], dict)
    allowed = ("baseline_windows", "windows", "baseline_sampler", "shared_fault")
    for key in spec:
        if key not in allowed:
            raise RecipeError(f"{where}: unknown key 'machines.{key}'; allowed: {', '.join(allowed)}")
    counts = {}
    for key in ("baseline_windows", "windows"):
        if key not in spec:
            raise RecipeError(f"{where}: missing key 'machines.{key}'")
        counts[key] = _typed(where, f"machines.{key}", spec[key], int)
    if counts["windows"] < 1:
        raise RecipeError(f"{where}: machines.windows = {counts['windows']} must be >= 1")
    if counts["baseline_windows"] < 0 or counts["baseline_windows"] == 1:
        raise RecipeError(f"{where}: machines.baseline_windows = {counts['baseline_windows']} must be 0 (no "
                          "history) or >= 2 (a history's spread needs two)")
    shared = _typed(where, "machines.shared_fault", spec.get("shared_fault", False), bool)
    history = _typed(where, "machines.baseline_sampler", spec.get("baseline_sampler", {}), dict)
    for key in history:
        if key not in BASELINE_FIELDS:
            raise RecipeError(f"{where}: machines.baseline_sampler.{key} cannot differ from the later windows' "
                              f"(the machine and its faults are shared); allowed: {', '.join(BASELINE_FIELDS)}")
    return Machines(**counts, shared_fault=shared), history


def slowest_speed_rpm(sampler: ScenarioSampler) -> float:
    """The slowest pinion speed [rpm] the sampler's scenarios run at: the motor's running speed under the
    sampler's largest torque (its fixed loads' largest peak where it draws from those)."""
    tr = sampler.transmission
    peak = (max(load.peak_Nm for load in sampler.fixed_loads) if sampler.fixed_loads
            else sampler.max_peak_Nm * sampler.torque_unit_Nm)
    torque = motor_torque_from_load(peak, tr.gearbox, sampler.load_side)
    return float(running_speed(tr.motor, torque))


def _fewest_revolutions(sampler: ScenarioSampler) -> tuple[int, float]:
    """(whole pinion revolutions, speed [rpm]) of the slowest window the sampler can draw, from the pulse at
    t = 0 to the last sample."""
    speed = slowest_speed_rpm(sampler)
    last_s = (round(sampler.duration_s * sampler.sample_rate_Hz) - 1) / sampler.sample_rate_Hz
    return int(np.floor(last_s * speed / 60.0)), speed


SAMPLER_PRESETS = ("realistic", "paper")
"""What a recipe's sampler starts from: ``ScenarioSampler()`` or ``ScenarioSampler.paper()``."""


def _with_preset(where: str, sampler: dict) -> dict:
    """The sampler table on top of its preset's fields (none for the realistic default)."""
    preset = sampler.get("preset", "realistic")
    if preset not in SAMPLER_PRESETS:
        raise RecipeError(f"{where}: sampler.preset = {preset!r} must be one of {', '.join(SAMPLER_PRESETS)}")
    rest = {k: v for k, v in sampler.items() if k != "preset"}
    return (to_dict(ScenarioSampler.paper()) if preset == "paper" else {}) | rest


def _with_rig(where: str, key: str, sampler: dict) -> dict:
    """The sampler table with a ``rig`` table (design data) replaced by the ``transmission`` it describes."""
    if "rig" not in sampler:
        return sampler
    if "transmission" in sampler:
        raise RecipeError(f"{where}: {key} sets both rig and transmission; keep one")
    spec = _typed(where, f"{key}.rig", sampler["rig"], dict)
    for part in spec:
        if part not in ("gear", "motor", "structure", "rating"):
            raise RecipeError(f"{where}: unknown key '{key}.rig.{part}'; allowed: gear, motor, structure, rating")
    try:
        gear = from_dict(GearDesign, _typed(where, f"{key}.rig.gear", spec.get("gear", {}), dict), "GearDesign")
        motor = spec.get("motor")
        motor = None if motor is None else from_dict(
            MotorNameplate, _typed(where, f"{key}.rig.motor", motor, dict), "MotorNameplate")
        structure = _typed(where, f"{key}.rig.structure", spec.get("structure", {}), dict)
        rating = from_dict(Rating, _typed(where, f"{key}.rig.rating", spec.get("rating", {}), dict), "Rating")
        transmission = rig(gear, motor, rating, **structure)
    except ValueError as err:
        raise RecipeError(f"{where}: [{key}.rig] {err}") from None
    return {k: v for k, v in sampler.items() if k != "rig"} | {"transmission": to_dict(transmission)}


def _typed(where: str, key: str, value: Any, kind: type) -> Any:
    if kind is int and isinstance(value, bool) or not isinstance(value, kind):
        raise RecipeError(f"{where}: {key} = {value!r} must be of type {kind.__name__}")
    return value

"""Mesh phase and the gearmesh stiffness Kg as a function of it (Section 2.3).

The mesh phase phi counts mesh cycles: phi(t) = Z1 * integral(n_pinion/60 dt)
(integrated on the internal grid by ``drive``).
Kg is a function of phi, not of t, so a varying speed stretches and squeezes
the stiffness wave (Fig. 4) and frequency-modulates the mesh.

Tooth pairs: pair j engages at phi = j and leaves at phi = j + c (contact
ratio c < 2), so mesh cycle k = floor(phi) has pair k in contact throughout
and pair k - 1 during its first c - 1. Pair j couples pinion tooth j mod Z1 and
wheel tooth j mod Z2 (both teeth 0 engage at phi = 0). Each pair is a
piecewise-constant spring along its contact coordinate s = phi - j in [0, c):
Kgmax/2 where two pairs share the load, Kgmin where it carries it alone, so a
healthy mesh is the paper's rectangular wave (Fig. 3). Tooth faults plug in
as ``ToothModifier`` objects that change the profile of the pairs a given
tooth takes part in.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numba
import numpy as np

from gear_env.physics.kernels import entry_kernel
from gear_env.physics.params import Gearbox

__all__ = [
    "MeshStiffness",
    "ToothModifier",
    "mesh_arrays",
    "mesh_integral",
    "mesh_segment",
    "mesh_segment_entry",
    "pair_profile",
    "pair_profiles",
]


def pair_profile(gearbox: Gearbox) -> tuple[np.ndarray, np.ndarray]:
    """Healthy stiffness of one tooth pair along its contact coordinate s.

    Returns (breaks, values): ``values[i]`` [N/m] holds on
    ``breaks[i] <= s < breaks[i + 1]``, with breaks from 0 to c.
    """
    c = gearbox.contact_ratio
    half_max = 0.5 * gearbox.mesh_stiffness_max_N_per_m
    kmin = gearbox.mesh_stiffness_min_N_per_m
    if c == 1.0:
        return np.array([0.0, 1.0]), np.array([kmin])
    return np.array([0.0, c - 1.0, 1.0, c]), np.array([half_max, kmin, half_max])


class ToothModifier(Protocol):
    """A change of the stiffness of the pairs some teeth take part in (see ``faults``)."""

    severity: float

    def check(self, gearbox: Gearbox) -> None:
        """Raise ``ValueError`` if the modifier does not fit this gearbox."""
        ...

    def period(self, gearbox: Gearbox) -> int:
        """Mesh cycles after which the modified pattern repeats."""
        ...

    def acts_on(self, pair: int, gearbox: Gearbox) -> bool:
        """Whether pair ``pair`` (engaging at phase ``pair``) is changed."""
        ...

    def apply(self, breaks: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the modified (breaks, values) of one pair's profile."""
        ...


@dataclass(frozen=True)
class MeshStiffness:
    """Kg(phi) as a piecewise-constant function, periodic over ``period`` cycles.

    Attributes:
        breaks: segment starts in phase, from 0 to ``period`` (last entry).
        values: Kg [N/m] on each segment (``len(breaks) - 1`` of them).
        period: period in mesh cycles: 1 for a healthy mesh, Z1, Z2 or
            lcm(Z1, Z2) when teeth of the pinion, the wheel or both differ.
    """

    breaks: np.ndarray
    values: np.ndarray
    period: int

    @classmethod
    def from_gearbox(cls, gearbox: Gearbox, modifiers: Sequence[ToothModifier] = ()) -> MeshStiffness:
        """Kg(phi) of a gearbox with tooth modifiers (cached: the same inputs give the same object)."""
        return _assemble(cls, gearbox, tuple(modifiers))

    @classmethod
    def _assemble(cls, gearbox: Gearbox, modifiers: Sequence[ToothModifier]) -> MeshStiffness:
        """Assemble Kg(phi) from the pairs' profiles (``pair_profiles``).

        A modifier of severity 0 changes nothing and is left out, so the result
        is the healthy mesh bit for bit (same period, same segments).
        """
        profiles, kinds = pair_profiles(gearbox, modifiers)
        period = kinds.size
        c = gearbox.contact_ratio

        def cycle(kind0: int, kind1: int) -> tuple[np.ndarray, np.ndarray]:
            # Pair k on s = u, pair k - 1 on s = u + 1 (while u < c - 1).
            b0, v0 = profiles[kind0]
            b1, v1 = profiles[kind1]
            cuts = np.union1d(b0[b0 < 1.0], b1[b1 >= 1.0] - 1.0)
            cuts = cuts[(cuts >= 0.0) & (cuts < 1.0)]
            return cuts, _piecewise(b0, v0, cuts) + np.where(cuts < c - 1.0, _piecewise(b1, v1, cuts + 1.0), 0.0)

        # A cycle depends only on the profiles of its two pairs: most cycles repeat one of a few.
        cycles: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        all_breaks, all_values = [], []
        for k in range(period):
            key = (int(kinds[k]), int(kinds[(k - 1) % period]))
            if key not in cycles:
                cycles[key] = cycle(*key)
            cuts, kg = cycles[key]
            all_breaks.append(k + cuts)
            all_values.append(kg)
        breaks = np.append(np.concatenate(all_breaks), float(period))
        values = np.concatenate(all_values)
        # Merge neighbouring segments of equal stiffness: fewer switches.
        keep = np.concatenate([[True], values[1:] != values[:-1]])
        return cls(breaks=np.append(breaks[:-1][keep], breaks[-1]), values=values[keep], period=period)

    def _cumulative(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(np.diff(self.breaks) * self.values)])

    def integral(self, phase: np.ndarray) -> np.ndarray:
        """Integral of Kg over phase from 0 to ``phase`` [N/m x cycles] (exact)."""
        phase = np.asarray(phase, dtype=float)
        out = np.empty(phase.size)
        _integrals(phase.ravel(), self.breaks, self._cumulative(), self.values, len(self.values),
                   float(self.period), out)
        return out.reshape(phase.shape)

    def sample(self, phase: np.ndarray) -> np.ndarray:
        """Kg [N/m] at the given phase values."""
        rest = np.mod(np.asarray(phase, dtype=float), self.period)
        idx = np.searchsorted(self.breaks, rest, side="right") - 1
        return self.values[np.clip(idx, 0, len(self.values) - 1)]

    def average(self, phase_a: np.ndarray, phase_b: np.ndarray) -> np.ndarray:
        """Mean of Kg [N/m] over each phase interval [a, b] (b > a), exactly."""
        a = np.asarray(phase_a, dtype=float)
        b = np.asarray(phase_b, dtype=float)
        return (self.integral(b) - self.integral(a)) / (b - a)

    @property
    def mean(self) -> float:
        """Average of Kg over a period of the phase [N/m]."""
        return float(self._cumulative()[-1] / self.period)


@functools.lru_cache(maxsize=256)
def _assemble(cls, gearbox: Gearbox, modifiers: tuple) -> MeshStiffness:
    mesh = cls._assemble(gearbox, modifiers)
    mesh.breaks.flags.writeable = False  # shared between callers
    mesh.values.flags.writeable = False
    return mesh


def pair_profiles(gearbox: Gearbox, modifiers: Sequence[ToothModifier] = ()) -> tuple[list, np.ndarray]:
    """The distinct pair profiles (breaks, values) and the profile of each pair over one period of the mesh.

    Returns (profiles, kinds): pair j (mod ``kinds.size``, the period in mesh cycles) has the profile
    ``profiles[kinds[j]]`` along its contact coordinate s in [0, c); ``profiles[0]`` is the healthy one
    when some pair is healthy. Modifiers of severity 0 are left out.
    """
    for m in modifiers:
        m.check(gearbox)
    modifiers = [m for m in modifiers if m.severity > 0]
    period = math.lcm(1, *(m.period(gearbox) for m in modifiers))
    acting = [tuple(i for i, m in enumerate(modifiers) if m.acts_on(pair, gearbox)) for pair in range(period)]
    keys = sorted(set(acting), key=len)
    profiles = []
    for key in keys:
        breaks, values = pair_profile(gearbox)
        for i in key:
            breaks, values = modifiers[i].apply(breaks, values)
        profiles.append((breaks, values))
    return profiles, np.array([keys.index(a) for a in acting], dtype=np.int64)


def _piecewise(breaks: np.ndarray, values: np.ndarray, s: np.ndarray) -> np.ndarray:
    idx = np.searchsorted(breaks, s, side="right") - 1
    inside = (idx >= 0) & (idx < len(values))
    return np.where(inside, values[np.clip(idx, 0, len(values) - 1)], 0.0)


def mesh_arrays(meshes: Sequence[MeshStiffness]) -> tuple[np.ndarray, ...]:
    """Padded (breaks, cumulative integral, values, segment counts, periods) for the kernel."""
    size = max(len(m.values) for m in meshes)
    breaks = np.zeros((len(meshes), size + 1))
    cum = np.zeros((len(meshes), size + 1))  # integral of Kg up to each break
    values = np.zeros((len(meshes), size))
    for b, m in enumerate(meshes):
        k = len(m.values)
        breaks[b, : k + 1] = m.breaks
        breaks[b, k + 1 :] = m.breaks[-1]
        cum[b, : k + 1] = m._cumulative()
        values[b, :k] = m.values
    counts = np.array([len(m.values) for m in meshes], dtype=np.int64)
    periods = np.array([float(m.period) for m in meshes])
    return breaks, cum, values, counts, periods


@numba.njit(fastmath={"contract"})
def mesh_segment(phase, breaks, count, period):
    """(whole periods, phase within the period, segment index) of ``phase`` (compiled)."""
    turns = math.floor(phase / period)
    rest = phase - turns * period
    k = np.searchsorted(breaks[: count + 1], rest, side="right") - 1
    return turns, rest, min(max(k, 0), count - 1)


@entry_kernel(fastmath={"contract"})
def mesh_segment_entry(phase, breaks, count, period):
    """``mesh_segment`` for callers in Python: an entry kernel, so it is cached (see physics.kernels)."""
    return mesh_segment(phase, breaks, count, period)


@numba.njit(fastmath={"contract"})
def mesh_integral(phase, breaks, cum, values, count, period):
    """Integral of Kg from 0 to ``phase`` (compiled; arrays as ``mesh_arrays`` gives one mesh)."""
    turns, rest, k = mesh_segment(phase, breaks, count, period)
    return turns * cum[count] + cum[k] + values[k] * (rest - breaks[k])


@entry_kernel(fastmath={"contract"})
def _integrals(phase, breaks, cum, values, count, period, out):
    for i in range(phase.size):
        out[i] = mesh_integral(phase[i], breaks, cum, values, count, period)

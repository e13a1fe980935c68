"""Mesh phase and the gearmesh stiffness Kg as a function of it (Section 2.3).

The mesh phase phi counts mesh cycles: phi(t) = Z1 * integral(n_pinion/60 dt).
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

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from gear_env.physics.params import Gearbox

__all__ = ["MeshStiffness", "ToothModifier", "mesh_phase", "pair_profile"]


def mesh_phase(pinion_speed_rpm: np.ndarray, dt_s: float, pinion_teeth: int) -> np.ndarray:
    """Mesh phase [mesh cycles] at the grid points, 0 at the first point.

    Trapezoidal integral of Z1 n/60 over a uniform grid of step ``dt_s``;
    between grid points the phase is taken as linear (the simulator's
    definition of the continuous phase).
    """
    rate = np.asarray(pinion_speed_rpm, dtype=float) * (pinion_teeth / 60.0)
    phase = np.zeros(rate.shape)
    np.cumsum(0.5 * dt_s * (rate[..., 1:] + rate[..., :-1]), axis=-1, out=phase[..., 1:])
    return phase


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
        """Assemble Kg(phi) from the pair profile and the tooth modifiers.

        A modifier of severity 0 changes nothing and is left out, so the result
        is the healthy mesh bit for bit (same period, same segments).
        """
        for m in modifiers:
            m.check(gearbox)
        modifiers = [m for m in modifiers if m.severity > 0]
        period = math.lcm(1, *(m.period(gearbox) for m in modifiers))
        base = pair_profile(gearbox)
        c = gearbox.contact_ratio

        def profile(pair: int) -> tuple[np.ndarray, np.ndarray]:
            breaks, values = base
            for m in modifiers:
                if m.acts_on(pair, gearbox):
                    breaks, values = m.apply(breaks, values)
            return breaks, values

        all_breaks, all_values = [], []
        for k in range(period):
            # Cycle k: pair k on s = u, pair k - 1 on s = u + 1 (while u < c - 1).
            b0, v0 = profile(k)
            b1, v1 = profile((k - 1) % period)
            cuts = np.union1d(b0[b0 < 1.0], b1[b1 >= 1.0] - 1.0)
            cuts = cuts[(cuts >= 0.0) & (cuts < 1.0)]
            kg = _piecewise(b0, v0, cuts) + np.where(cuts < c - 1.0, _piecewise(b1, v1, cuts + 1.0), 0.0)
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
        cum = self._cumulative()
        turns, rest = np.divmod(phase, self.period)
        return turns * cum[-1] + np.interp(rest, self.breaks, cum)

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


def _piecewise(breaks: np.ndarray, values: np.ndarray, s: np.ndarray) -> np.ndarray:
    idx = np.searchsorted(breaks, s, side="right") - 1
    inside = (idx >= 0) & (idx < len(values))
    return np.where(inside, values[np.clip(idx, 0, len(values) - 1)], 0.0)

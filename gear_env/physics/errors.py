"""Manufacturing errors of healthy gears as a transmission error e along the line of action.

A real gear is never the perfect involute of the model: each wheel runs out
(its teeth lie on a circle that is off its axis), its teeth are not equally
spaced (pitch errors) and their flanks deviate from the involute (profile
errors). Each adds to the mesh deflection a geometric displacement e that the
teeth must take up elastically, so the mesh force of Eq. (1) becomes

    F = Kg(t) (delta - e) + c_m (delta' - e'),   delta = v . q,

the usual transmission-error excitation of gear dynamics (e.g. Velex and
Maatar 1996, J. Sound Vib. 191). From the potential energy
V = 1/2 q^T Kbar q + 1/2 Kg (v . q - e)^2 the equations of motion gain the
force (Kg e + c_m e') v: M q'' + C q' + K(t) q = T + (Kg(t) e + c_m e') v.

e is a function of the mesh phase phi (mesh cycles), so it follows the speed:

    e(phi) = A1 sin(2 pi phi / Z1 + p1) + A2 sin(2 pi phi / Z2 + p2)        run-out, once per revolution
             + P1(phi) + P2(phi)                                           pitch errors, repeating per revolution
             + sum_k a_k sin(2 pi k phi + psi_k)                           profile error, once per mesh cycle

P1 interpolates the pinion's tooth errors linearly between knots at the
centres of the teeth's contact, phi = j + c/2 for pinion tooth j (pair j, see
``mesh``), periodic over Z1 cycles; P2 likewise for the wheel over Z2 cycles.
The pinion-periodic part (with the profile error) and the wheel-periodic part
are tabulated at ``TABLE_POINTS`` points per mesh cycle and are linear in
between: the tables are the model (a run-out is then within 1e-7 of its sine
and a third profile harmonic within 7e-4).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np

from gear_env.physics.kernels import entry_kernel, over_pieces
from gear_env.physics.params import Gearbox, check_range
from gear_env.serialize import Serializable

__all__ = ["MAX_ERROR_M", "TABLE_POINTS", "ManufacturingErrors", "error_at", "error_at_entry", "error_tables",
           "transmission_error"]

MAX_ERROR_M = 1e-4
"""Largest amplitude of any one error [m]: 100 um, the scale of a gear's backlash. A larger error
would open the tooth gap, which a linear mesh cannot represent."""

TABLE_POINTS = 256
"""Table points per mesh cycle."""

MAX_PROFILE_HARMONICS = 8


@dataclass(frozen=True)
class ManufacturingErrors(Serializable):
    """The transmission error of a healthy gear pair (see the module docstring) [m, rad].

    Attributes:
        pinion_runout_m, wheel_runout_m: run-out (eccentricity projected on the line of action) [m].
        pinion_runout_phase_rad, wheel_runout_phase_rad: its angle at phase 0 [rad].
        pinion_pitch_errors_m, wheel_pitch_errors_m: the error of each tooth [m], one per tooth (tooth 0
            first), or empty for none.
        profile_errors_m: amplitudes of the profile error's harmonics of the mesh frequency, 1, 2, ... [m].
        profile_phases_rad: their phases [rad], one per amplitude.
        accuracy_grade: the ISO 1328 grade they were drawn at (``gear_env.realism``), or None: a record, not
            an input to the solvers.
    """

    pinion_runout_m: float = 0.0
    pinion_runout_phase_rad: float = 0.0
    wheel_runout_m: float = 0.0
    wheel_runout_phase_rad: float = 0.0
    pinion_pitch_errors_m: tuple[float, ...] = ()
    wheel_pitch_errors_m: tuple[float, ...] = ()
    profile_errors_m: tuple[float, ...] = ()
    profile_phases_rad: tuple[float, ...] = ()
    accuracy_grade: int | None = None

    def __post_init__(self) -> None:
        name = "ManufacturingErrors"
        if self.accuracy_grade is not None and (isinstance(self.accuracy_grade, bool) or not isinstance(
                self.accuracy_grade, int) or not 0 <= self.accuracy_grade <= 12):
            raise ValueError(f"{name}.accuracy_grade = {self.accuracy_grade!r} must be None or an ISO 1328 grade, "
                             "an integer 0 .. 12")
        for amp in ("pinion_runout_m", "wheel_runout_m"):
            check_range(name, amp, getattr(self, amp), 0.0, MAX_ERROR_M)
        for phase in ("pinion_runout_phase_rad", "wheel_runout_phase_rad"):
            check_range(name, phase, getattr(self, phase))
        for seq, low in (("pinion_pitch_errors_m", -MAX_ERROR_M), ("wheel_pitch_errors_m", -MAX_ERROR_M),
                         ("profile_errors_m", 0.0), ("profile_phases_rad", -math.inf)):
            values = getattr(self, seq)
            if not isinstance(values, tuple):
                raise ValueError(f"{name}.{seq} = {values!r} must be a tuple of numbers")
            high = MAX_ERROR_M if seq.endswith("_m") else math.inf
            if all(type(x) is float and low <= x <= high and math.isfinite(x) for x in values):
                continue  # the common case, checked fast: a sampler draws 60 of them per scenario
            for i, x in enumerate(values):
                check_range(name, f"{seq}[{i}]", x, low, high)
        if len(self.profile_errors_m) > MAX_PROFILE_HARMONICS:
            raise ValueError(f"{name}.profile_errors_m has {len(self.profile_errors_m)} harmonics; at most "
                             f"{MAX_PROFILE_HARMONICS}")
        if len(self.profile_phases_rad) != len(self.profile_errors_m):
            raise ValueError(f"{name}.profile_phases_rad has {len(self.profile_phases_rad)} entries for "
                             f"{len(self.profile_errors_m)} profile_errors_m: give one phase per amplitude")

    def check(self, gearbox: Gearbox) -> None:
        """Raise ``ValueError`` unless there is one pitch error per tooth (or none)."""
        for seq, teeth in (("pinion_pitch_errors_m", gearbox.pinion_teeth), ("wheel_pitch_errors_m",
                                                                              gearbox.wheel_teeth)):
            n = len(getattr(self, seq))
            if n not in (0, teeth):
                raise ValueError(f"ManufacturingErrors.{seq} has {n} entries; the {seq.split('_')[0]} has "
                                 f"{teeth} teeth: give one per tooth, or none")

    def __call__(self, phase: np.ndarray, gearbox: Gearbox) -> np.ndarray:
        """e [m] at mesh phases ``phase`` [cycles] (from the tables, as the solvers use it)."""
        phase = np.asarray(phase, float)
        out = np.empty(phase.shape)
        tables, periods = error_tables([gearbox], [self])
        transmission_error(phase.reshape(1, -1), tables, periods, out.reshape(1, -1))
        return out

    def peak_to_peak_m(self, gearbox: Gearbox) -> float:
        """Peak-to-peak of the pitch and profile parts of e over a revolution of both wheels [m]: the part
        the teeth take up by deflecting (a run-out, at shaft frequency, is followed by the rotation instead)."""
        shape = dataclasses.replace(self, pinion_runout_m=0.0, wheel_runout_m=0.0)
        pinion, wheel = shape.tables(gearbox)
        # e at the tables' points, j / TABLE_POINTS cycles, is the sum of the two tables' entries there (the
        # solvers' interpolation between points adds nothing at them), over a revolution of both wheels.
        j = np.arange(math.lcm(gearbox.pinion_teeth, gearbox.wheel_teeth) * TABLE_POINTS)
        e = pinion[j % (pinion.size - 1)] + wheel[j % (wheel.size - 1)]
        return float(e.max() - e.min())

    def tables(self, gearbox: Gearbox) -> tuple[np.ndarray, np.ndarray]:
        """The pinion-periodic and wheel-periodic tables (Z1 and Z2 cycles, ``TABLE_POINTS`` per cycle, with
        the first point repeated at the end)."""
        self.check(gearbox)
        c = gearbox.contact_ratio
        parts = []
        for teeth, amp, phase, pitch, profile in (
            (gearbox.pinion_teeth, self.pinion_runout_m, self.pinion_runout_phase_rad, self.pinion_pitch_errors_m,
             True),
            (gearbox.wheel_teeth, self.wheel_runout_m, self.wheel_runout_phase_rad, self.wheel_pitch_errors_m,
             False),
        ):
            phi = np.arange(teeth * TABLE_POINTS + 1) / TABLE_POINTS
            table = amp * np.sin(2.0 * np.pi * phi / teeth + phase)
            if pitch:  # linear between the knots j + c/2, periodic: one knot more on each side
                values = np.asarray(pitch)
                table += np.interp(phi, np.arange(-1, teeth + 1) + 0.5 * c, np.r_[values[-1], values, values[0]])
            if profile and self.profile_errors_m:  # one mesh cycle, repeated
                cycle = sum(a * np.sin(2.0 * np.pi * k * phi[:TABLE_POINTS] + psi) for k, (a, psi) in
                            enumerate(zip(self.profile_errors_m, self.profile_phases_rad, strict=True), 1))
                table += np.append(np.tile(cycle, teeth), cycle[0])
            table[-1] = table[0]  # periodic to the bit
            parts.append(table)
        return parts[0], parts[1]


def error_tables(gearboxes: Sequence[Gearbox], errors: Sequence[ManufacturingErrors | None]):
    """Padded tables (B, 2, n) and periods (B, 2) [cycles] for ``transmission_error``; None gives e = 0."""
    made = [e.tables(gb) if e is not None else None for gb, e in zip(gearboxes, errors, strict=True)]
    size = max([t.size for pair in made if pair is not None for t in pair], default=2)
    tables = np.zeros((len(made), 2, size))
    periods = np.zeros((len(made), 2))  # 0: no errors
    for b, pair in enumerate(made):
        for j, t in enumerate(pair or ()):
            tables[b, j, : t.size] = t
            periods[b, j] = (t.size - 1) / TABLE_POINTS
    return tables, periods


@numba.njit(fastmath={"contract"}, inline="always")
def _lookup(table, points, i, frac):
    k = i % points  # the table's point at or below the phase (a non-negative remainder)
    return table[k] + frac * (table[k + 1] - table[k])


@numba.njit(fastmath={"contract"})
def error_at(tables, periods, phase):
    """e [m] at one mesh phase, from one scenario's ``error_tables`` rows (compiled)."""
    if periods[0] == 0.0:  # no errors
        return 0.0
    x = phase * TABLE_POINTS
    i = math.floor(x)
    frac = x - i
    i = int(i)
    return (_lookup(tables[0], int(periods[0] * TABLE_POINTS), i, frac)
            + _lookup(tables[1], int(periods[1] * TABLE_POINTS), i, frac))


@entry_kernel(fastmath={"contract"})
def error_at_entry(tables, periods, phase):
    """``error_at`` for callers in Python: an entry kernel, so it is cached (see physics.kernels)."""
    return error_at(tables, periods, phase)


def transmission_error(phase: np.ndarray, tables: np.ndarray, periods: np.ndarray, out: np.ndarray) -> None:
    """e [m] at the mesh phases ``phase`` (B, N) into ``out`` (B, N), from ``error_tables``; on the kernel
    threads, even for one scenario."""
    over_pieces(_error_piece, phase.shape[0], phase.shape[1],
                lambda b, start, stop: (phase[b], tables[b], periods[b], out[b], start, stop))


@entry_kernel(nogil=True)
def _error_piece(phase, tables, periods, out, start, stop):
    for i in range(start, stop):
        out[i] = error_at(tables, periods, phase[i])

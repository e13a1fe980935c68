"""The exact solver with the contact law: exponential propagation between contact events.

The contact law (``contact``) makes the mesh force piecewise linear in the
state: on a segment of the phase where the pairs on the path have stiffness
K_on, the pair about to engage k_a (gap g_a(phi) until it does) and the pair
that just left k_r (gap g_r(phi)), the force is

    F = sum over the touching springs of k_j (delta - e - g_j) + c_m (delta' - e'),

and a spring touches while delta - e > g_j (g = 0 on the path). When F would
be <= 0 the drive flanks are apart and F = 0, unless delta - e has crossed
the backlash, -j_bn: then the pairs on the path touch on their back flanks,
F = K_on (delta - e + j_bn) + c_m (delta' - e') while that is negative (the
back flank's spring: stiffness K_on, gap -j_bn). Each combination of
touching springs (a mode) is a linear system with stiffness K = the sum of their k_j, mesh
damping c_m if any touches, and the forcing w = K e + sum k_j g_j + c_m e'
along the mesh, which the exact solver propagates like the linear mesh
(``exact``), with the torque and e linear and w quadratic over a sub-step
(through its values at both ends and the middle: the gaps curve, and a
linear w left 0.7 % RMS at the default grid). A mode changes where delta - e
crosses a gap (or the backlash) or F crosses zero: after each sub-step the
mode the state calls for is checked, and where it differs the crossing is located by BISECTIONS
halvings on the cubic through delta and delta' at both ends, the state is
carried there exactly and into the new mode's eigenbasis. Between events and
stiffness switches the propagation is exact, so the accuracy is set by the
gaps' interpolation, the located events and events shorter than a step,
which are missed: ``tests/test_contact.py`` checks it against ``solve_ivp``
and converged Newmark runs with the same law.

The free level (no spring touches, no mesh damping) needs mass damping:
with alpha = 0 the gears' relative rotation has a double zero eigenvalue
and no eigenbasis (``Scenario`` refuses it).
"""

from __future__ import annotations

import cmath
import functools
from collections.abc import Sequence

import numba
import numpy as np

from gear_env.physics.contact import gap_table
from gear_env.physics.dynamics import ModalForm
from gear_env.physics.exact import _levels, _phi012, _regular_table
from gear_env.physics.kernels import entry_kernel, over_scenarios
from gear_env.physics.mesh import MeshStiffness, ToothModifier, mesh_segment_entry, pair_profiles
from gear_env.physics.params import Gearbox

__all__ = ["BISECTIONS", "MAX_EVENTS_PER_STEP", "ContactSystems", "contact_segments"]

BISECTIONS = 30
"""Halvings that place a contact event on the cubic within a sub-step: to 2^-30 of it."""

MAX_EVENTS_PER_STEP = 16
"""Mode changes located within one step; past them (a chattering contact) the step ends in its current mode."""

_ON, _APPROACH, _RECESS, _BACK = 1, 2, 4, 8
_MODES = 9  # the drive flank's combinations of springs (bits 0-2), and the back flank alone (8)


def contact_segments(gearbox: Gearbox, modifiers: Sequence[ToothModifier]) -> dict[str, np.ndarray]:
    """The phase segments over one period of the mesh on which the touching candidates are fixed.

    Returns arrays over the segments: ``breaks`` (their starts, and the period last), ``kon`` (the pairs on
    the path, Kg), ``kapp`` and ``papp`` (the next pair's stiffness at the start of its path and the phase
    it engages at), ``krec`` and ``prec`` (the last pair's stiffness at the end of its path and the phase it
    left at), with the breaks of Kg and every engagement (an integer phase) and departure (j + c) in them.
    """
    mesh = MeshStiffness.from_gearbox(gearbox, modifiers)
    profiles, kinds = pair_profiles(gearbox, modifiers)
    period = kinds.size
    c = gearbox.contact_ratio
    cycles = np.arange(period, dtype=float)
    breaks = np.unique(np.concatenate([mesh.breaks, cycles, cycles + (c - 1.0)]))
    breaks = breaks[np.concatenate([[True], np.diff(breaks) > 1e-12])]  # k + (c - 1) computed twice
    breaks = np.append(breaks[breaks < period - 1e-12], float(period))
    mid = 0.5 * (breaks[:-1] + breaks[1:])
    nxt = np.floor(mid) + 1.0
    left = np.floor(mid - c)
    return {
        "breaks": breaks,
        "kon": mesh.sample(mid),
        "kapp": np.array([profiles[kinds[int(j) % period]][1][0] for j in nxt]),
        "papp": nxt,
        "krec": np.array([profiles[kinds[int(j) % period]][1][-1] for j in left]),
        "prec": left + c,
    }


@functools.lru_cache(maxsize=64)
def _contact_model(gearbox: Gearbox, modifiers: tuple[ToothModifier, ...]) -> tuple:
    """(segments, levels' (Kg, damped) keys, level of each (segment, mode), the levels' decompositions) of one
    scenario's stage; cached, since a simulation builds the systems twice (the steady search's, the run's)."""
    sg = contact_segments(gearbox, modifiers)
    table, index = {}, np.empty((sg["kon"].size, _MODES), np.int64)
    for i in range(sg["kon"].size):
        for mode in range(8):
            k = ((sg["kon"][i] if mode & _ON else 0.0) + (sg["kapp"][i] if mode & _APPROACH else 0.0)
                 + (sg["krec"][i] if mode & _RECESS else 0.0))
            index[i, mode] = table.setdefault((float(k), mode != 0), len(table))
        index[i, _BACK] = index[i, _ON]  # the back flank: the path's stiffness and the mesh damping, gap -j_bn
    for x in (index, *sg.values()):
        x.flags.writeable = False
    return sg, list(table), index, _levels(gearbox, list(table))


class ContactSystems:
    """Every mode's state matrix for B scenarios, decomposed and padded for the kernel (``propagate``).

    Args:
        gearboxes: each scenario's gear stage.
        modifiers: each scenario's tooth modifiers (its fault, or none).
        rows: (B, r, 8) rows that map the modal velocity to the outputs (as ``ExactSystems``).
        h: the regular step [s] whose factors are precomputed.
    """

    def __init__(self, gearboxes: Sequence[Gearbox], modifiers: Sequence[Sequence[ToothModifier]],
                 rows: np.ndarray, h: float):
        models = [_contact_model(gb, tuple(mods)) for gb, mods in zip(gearboxes, modifiers, strict=True)]
        segs, keys, level_of, levels = (list(x) for x in zip(*models, strict=True))
        b_count, n_lev, m = len(segs), max(len(k) for k in keys), levels[0][0][1].size
        n_seg = max(sg["kon"].size for sg in segs)
        self.lam = np.zeros((b_count, n_lev, m), complex)
        self.forcing = np.zeros_like(self.lam)
        self.te_forcing = np.zeros_like(self.lam)
        self.vecs = np.zeros((b_count, n_lev, m, m), complex)
        self.inv = np.zeros_like(self.vecs)
        self.kg = np.zeros((b_count, n_lev))
        self.cm = np.zeros((b_count, n_lev))
        self.kept = np.zeros((b_count, n_lev), np.int64)
        self.pairs = np.zeros((b_count, n_lev), np.int64)
        self.out_rows = np.zeros((b_count, n_lev, 2, rows.shape[1], m))
        self.mesh_rows = np.zeros((b_count, n_lev, 2, 2, m))  # delta and delta' (real, imaginary parts)
        self.level_of = np.zeros((b_count, n_seg, _MODES), np.int64)
        self.breaks = np.zeros((b_count, n_seg + 1))
        self.nseg = np.array([sg["kon"].size for sg in segs], np.int64)
        self.period = np.array([sg["breaks"][-1] for sg in segs])
        self.segments = np.zeros((b_count, 6, n_seg))  # kon, kapp, papp, krec, prec, j_bn (the same on each)
        self.gaps = np.stack([np.stack(gap_table(gb)) for gb in gearboxes])
        self.mesh_damping = np.array([ModalForm.from_gearbox(gb).mesh_damping for gb in gearboxes])
        self._bases = []
        for b, (gb, sg, key, lv) in enumerate(zip(gearboxes, segs, keys, levels, strict=True)):
            modal = ModalForm.from_gearbox(gb)
            n_b = sg["kon"].size
            self.breaks[b, : n_b + 1], self.breaks[b, n_b + 1:] = sg["breaks"], sg["breaks"][-1]
            for row, name in enumerate(("kon", "kapp", "papp", "krec", "prec")):
                self.segments[b, row, :n_b] = sg[name]
            self.segments[b, 5] = gb.normal_backlash_m
            self.level_of[b, :n_b] = level_of[b]
            for j, ((kg, damped), (basis, lam, vecs, inv, forcing, te_forcing, pairs)) in enumerate(
                    zip(key, lv, strict=True)):
                n = basis.shape[1]
                self.lam[b, j], self.forcing[b, j], self.te_forcing[b, j] = lam, forcing, te_forcing
                self.vecs[b, j], self.inv[b, j] = vecs, inv
                self.kg[b, j], self.cm[b, j] = kg, modal.mesh_damping if damped else 0.0
                self.pairs[b, j], self.kept[b, j] = pairs, m - pairs
                u = basis.T @ modal.u
                for dst, o in ((self.out_rows[b, j], rows[b] @ basis @ vecs[n:]),
                               (self.mesh_rows[b, j], np.stack([u @ vecs[:n], u @ vecs[n:]]))):
                    o[:, :pairs] *= 2.0  # 2 Re(o z) counts the conjugate too
                    o[:, m - pairs:] = 0.0  # the conjugates: never propagated
                    dst[0], dst[1] = o.real, o.imag
            self._bases.append((basis, basis.T @ modal.u))
        self.h = float(h)
        self.regular = np.empty((b_count, n_lev, 12, m))
        _regular(self.lam, self.forcing, self.te_forcing, self.h, self.regular)

    def start(self, eta: np.ndarray, eta_dot: np.ndarray, phase0: np.ndarray, error0: np.ndarray
              ) -> tuple[np.ndarray, ...]:
        """Kernel state at modal displacements eta (B, 8) and velocities eta_dot (B, 8) with no part along the
        free rotation, phases phase0 (B,) and transmission errors error0 (B,) [m].

        The state: the eigen-coordinates (real and imaginary parts), (whole periods, segment, mode) and the
        outputs at the current node; the mode is the one the state calls for (with e' taken as zero).
        """
        z = np.zeros((2, *self.lam.shape[::2]))
        cursor = np.empty((len(self._bases), 3))
        for b, (basis, u) in enumerate(self._bases):
            turns, rest, seg = mesh_segment_entry(float(phase0[b]), self.breaks[b], int(self.nseg[b]),
                                                  float(self.period[b]))
            y, y_dot = basis.T @ eta[b], basis.T @ eta_dot[b]
            mode = _desired_entry(float(u @ y - error0[b]), float(u @ y_dot), rest, seg, self.segments[b],
                                  self.gaps[b], self.mesh_damping[b])[0]
            zb = self.inv[b, self.level_of[b, seg, mode]] @ np.concatenate([y, y_dot])
            z[0, b], z[1, b] = zb.real, zb.imag
            cursor[b] = turns, seg, mode
        return z, cursor, np.zeros((len(self._bases), self.out_rows.shape[3]))

    def modal_state(self, b: int, state: tuple[np.ndarray, ...]) -> np.ndarray:
        """(2, 8): scenario b's modal displacement and velocity in ``state`` (from ``start`` or ``propagate``)."""
        lev = int(self.level_of[b, int(state[1][b, 1]), int(state[1][b, 2])])
        kept, pairs = int(self.kept[b, lev]), int(self.pairs[b, lev])
        z = state[0][0, b, :kept] + 1j * state[0][1, b, :kept]
        x = (self.vecs[b, lev] @ np.concatenate([z, np.conj(z[:pairs])])).real
        basis = self._bases[b][0]
        n = basis.shape[1]
        return np.stack([basis @ x[:n], basis @ x[n:]])

    def propagate(self, steps: np.ndarray, phase: np.ndarray, torque: np.ndarray, error: np.ndarray,
                  state: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``state`` over the nodes (as ``ExactSystems.propagate``).

        Returns the changes of the outputs (B, N - 1, r) from node to node and the mesh force (B, N - 1) [N]
        at the nodes 1 .. N - 1.
        """
        out = np.empty((phase.shape[0], steps.size, self.out_rows.shape[3]))
        force = np.empty((phase.shape[0], steps.size))
        z, cursor, last = state
        over_scenarios(_contact_scenario, phase.shape[0], lambda b: (
            steps, phase[b], torque[b], error[b], self.h, self.breaks[b], self.nseg[b], self.period[b],
            self.segments[b], self.gaps[b], self.mesh_damping[b], self.level_of[b], self.lam[b], self.forcing[b],
            self.te_forcing[b], self.kg[b], self.cm[b], self.vecs[b], self.inv[b], self.kept[b], self.pairs[b],
            self.out_rows[b], self.mesh_rows[b], self.regular[b], z[0, b], z[1, b], cursor[b], last[b], out[b],
            force[b]))
        return out, force


# The kernel's every step reads the gap tables and applies the law. It does so on scalars: a helper that takes
# an array, or a row's view, costs numba reference counts (atomic operations) on each call, which had made the
# check cost more than the propagation.
@numba.njit(fastmath={"contract"}, inline="always")
def _sample(sigma, n):
    """(i, t): the gap tables' sample (of n) below sigma cycles off the path, clipped to 0 .. 1, and the
    fraction past it: the gap is g[i] + t (g[i + 1] - g[i])."""
    x = min(max(sigma, 0.0), 1.0) * (n - 1)
    i = min(int(x), n - 2)
    return i, x - i


@numba.njit(fastmath={"contract"}, inline="always")
def _gap(gaps, row, sigma):
    """The gap sigma cycles off the path from row ``row`` of the gap tables (0: approach, 1: recess)."""
    i, t = _sample(sigma, gaps.shape[1])
    return gaps[row, i] + t * (gaps[row, i + 1] - gaps[row, i])


@numba.njit(fastmath={"contract"}, inline="always")
def _law(x, v, kon, kapp, ga, krec, gr, back, cm):
    """(mode, force) the contact law gives at deflection x = delta - e and its rate v = delta' - e' with the
    path's stiffness kon, the approaching and receding pairs' kapp, krec at gaps ga, gr and the backlash
    ``back``: the touching springs as bits (``_BACK`` on the back flank, where the force is negative), 0 when
    apart."""
    mode, f = 0, 0.0
    if kon > 0.0 and x > 0.0:
        mode, f = mode | _ON, f + kon * x
    if kapp > 0.0 and x > ga:
        mode, f = mode | _APPROACH, f + kapp * (x - ga)
    if krec > 0.0 and x > gr:
        mode, f = mode | _RECESS, f + krec * (x - gr)
    f += cm * v
    if mode != 0:
        return (mode, f) if f > 0.0 else (0, 0.0)
    if kon > 0.0 and x < -back:  # the backlash crossed: the pairs on the path touch on their back flanks
        # f holds the damper's cm v already: a second cm * v here would be shared with the line above by the
        # compiler, unfused, and round the drive flanks' force differently from the kernel before the back flanks.
        f += kon * (x + back)
        if f < 0.0:
            return _BACK, f
    return 0, 0.0


@numba.njit(fastmath={"contract"}, inline="always")
def _desired(x, v, rest, seg, segments, gaps, cm):
    """``_law`` at phase ``rest`` within the period on segment ``seg``."""
    return _law(x, v, segments[0, seg], segments[1, seg], _gap(gaps, 0, segments[2, seg] - rest), segments[3, seg],
                _gap(gaps, 1, rest - segments[4, seg]), segments[5, seg], cm)


@entry_kernel(fastmath={"contract"})
def _desired_entry(x, v, rest, seg, segments, gaps, cm):
    """``_desired`` for callers in Python: an entry kernel, so it is cached (see physics.kernels)."""
    return _desired(x, v, rest, seg, segments, gaps, cm)


@numba.njit(fastmath={"contract"}, inline="always")
def _gap_force(rest, seg, mode, segments, gaps):
    """sum k_j g_j over the touching springs with a gap [N] (the back flank's is -j_bn)."""
    f = 0.0
    if mode & _BACK:
        return -segments[0, seg] * segments[5, seg]
    if mode & _APPROACH:
        f += segments[1, seg] * _gap(gaps, 0, segments[2, seg] - rest)
    if mode & _RECESS:
        f += segments[3, seg] * _gap(gaps, 1, rest - segments[4, seg])
    return f


@numba.njit(fastmath={"contract"}, inline="always")
def _mesh_state(zr, zi, rows, lev, kept):
    """delta and delta' at eigen-coordinates (zr, zi) of level ``lev`` (its rows, not a view: see ``_sample``)."""
    x, v = 0.0, 0.0
    for k in range(kept):
        x += rows[lev, 0, 0, k] * zr[k] - rows[lev, 1, 0, k] * zi[k]
        v += rows[lev, 0, 1, k] * zr[k] - rows[lev, 1, 1, k] * zi[k]
    return x, v


@numba.njit(fastmath={"contract"})
def _phi3(x, ex):
    """phi3(x) = (e^x - 1 - x - x^2/2) / x^3 from ex = e^x; its series below |x| = 0.1, where the closed form
    cancels."""
    if abs(x) < 0.1:
        return 1.0 / 6.0 + x * (1.0 / 24.0 + x * (1.0 / 120.0 + x * (1.0 / 720.0 + x * (1.0 / 5040.0 + x * (
            1.0 / 40320.0 + x * (1.0 / 362880.0))))))
    return (ex - 1.0 - x - 0.5 * x * x) / (x * x * x)


def _regular(lam: np.ndarray, forcing: np.ndarray, te_forcing: np.ndarray, h: float, out: np.ndarray) -> None:
    """``exact``'s regular factors (rows 0-9, by its kernel: compiled once for both solvers) and
    h phi3(l h) u (rows 10, 11) for the gaps' curvature."""
    linear = np.empty(out.shape[:2] + (10, out.shape[3]))
    _regular_table(lam, forcing, te_forcing, h, linear)
    out[:, :, :10] = linear
    _curvature_rows(lam, te_forcing, h, out)


@entry_kernel()
def _curvature_rows(lam, te_forcing, h, out):
    for b in range(lam.shape[0]):
        for j in range(lam.shape[1]):
            for k in range(lam.shape[2]):
                x = te_forcing[b, j, k] * h * _phi3(lam[b, j, k] * h, cmath.exp(lam[b, j, k] * h))
                out[b, j, 10, k], out[b, j, 11, k] = x.real, x.imag


@numba.njit(fastmath={"contract"}, inline="always")
def _forcing(s, kg, damp, ea, de, p0, dp, base, seg, mode, segments, gaps):
    """w = K e + c_m e' + sum k_j g_j at step fraction s."""
    return kg * (ea + de * s) + damp + _gap_force(p0 + dp * s - base, seg, mode, segments, gaps)


@numba.njit(fastmath={"contract"}, inline="always")
def _hermite(xa, va, xb, vb, span, t):
    """delta and delta' at fraction t of a sub-step of ``span`` seconds, on the cubic through both ends."""
    ma, mb = va * span, vb * span
    t2, t3 = t * t, t * t * t
    x = (2.0 * t3 - 3.0 * t2 + 1.0) * xa + (t3 - 2.0 * t2 + t) * ma + (3.0 * t2 - 2.0 * t3) * xb + (t3 - t2) * mb
    d = (6.0 * t2 - 6.0 * t) * (xa - xb) + (3.0 * t2 - 4.0 * t + 1.0) * ma + (3.0 * t2 - 2.0 * t) * mb
    return x, d / span


@numba.njit(fastmath={"contract"})
def _advance(zr, zi, tr, ti, lev, sa, sb, hstep, f0, df, ea, de, p0, dp, base, seg, mode, segments, gaps, lam,
             forcing, te_forcing, kg, cm, kept):
    """(tr, ti): the state (zr, zi) at step fraction sa carried to sb in mode ``mode``, exactly for the torque
    linear and w quadratic over sa .. sb (through its values at both ends and the middle: the gaps curve)."""
    hs = (sb - sa) * hstep
    fa, fb = f0 + df * sa, f0 + df * sb
    damp = cm[lev] * de / hstep
    wa = _forcing(sa, kg[lev], damp, ea, de, p0, dp, base, seg, mode, segments, gaps)
    wb = _forcing(sb, kg[lev], damp, ea, de, p0, dp, base, seg, mode, segments, gaps)
    w2 = 0.0  # w is linear on the path; the gaps off it curve
    if mode & (_APPROACH | _RECESS):
        w2 = 2.0 * (wa + wb) - 4.0 * _forcing(0.5 * (sa + sb), kg[lev], damp, ea, de, p0, dp, base, seg, mode,
                                              segments, gaps)
    w1 = wb - wa - w2
    for k in range(kept[lev]):
        x = lam[lev, k] * hs
        e0, e1, e2 = _phi012(x)
        w = wa * e1 + w1 * e2
        if w2 != 0.0:  # off the path only: phi3 costs a division as dear as the rest
            w += 2.0 * w2 * _phi3(x, e0)
        z = e0 * complex(zr[k], zi[k]) + forcing[lev, k] * hs * (fa * e1 + (fb - fa) * e2) + te_forcing[lev, k] * hs * w
        tr[k], ti[k] = z.real, z.imag


@numba.njit(fastmath={"contract"}, inline="always")
def _switch(zr, zi, old, new, vecs, inv, kept, pairs, full, x):
    """Carry the state from level ``old``'s eigenbasis into level ``new``'s (through the physical state)."""
    m = full.size
    nk = kept[old]
    for k in range(nk):
        full[k] = complex(zr[k], zi[k])
    for k in range(pairs[old]):
        full[nk + k] = complex(zr[k], -zi[k])
    for i in range(m):
        acc = 0j
        for j in range(m):
            acc += vecs[old, i, j] * full[j]
        x[i] = acc.real
    for k in range(m):
        zr[k] = zi[k] = 0.0
    for k in range(kept[new]):
        acc = 0j
        for j in range(m):
            acc += inv[new, k, j] * x[j]
        zr[k], zi[k] = acc.real, acc.imag


@numba.njit(fastmath={"contract"})
def _contact_step(p0, dp, hstep, f0, df, ea, de, h, turn, seg, mode, lev, breaks, nseg, period, segments, gaps,
                  cmesh, level_of, lam, forcing, te_forcing, kg, cm, vecs, inv, kept, pairs, mesh_rows, zr, zi, tr,
                  ti, full, x):
    """One step with whatever contact events and segment breaks it holds, on the state (zr, zi).

    Phase p0 + dp s, torque f0 + df s and transmission error ea + de s are linear in the step's fraction s.
    On a regular step (no break, the regular length) (tr, ti) must hold its end as ``_contact_scenario`` propagated
    it, the law's mode having changed there.
    Returns (turn, seg, mode, lev, force): the cursor after the step and the law's force at its end, where
    its mode was last checked.
    """
    rate = de / hstep
    n = gaps.shape[1]
    s, events = 0.0, 0
    fend = 0.0
    while True:
        base = turn * period
        nxt = base + breaks[seg + 1]
        end = (nxt - p0) / dp if nxt < p0 + dp else 1.0
        if not (s == 0.0 and end == 1.0 and hstep == h):  # a regular step's end is in (tr, ti) already
            _advance(zr, zi, tr, ti, lev, s, end, hstep, f0, df, ea, de, p0, dp, base, seg, mode, segments, gaps,
                     lam, forcing, te_forcing, kg, cm, kept)
        xd, vd = _mesh_state(tr, ti, mesh_rows, lev, kept[lev])
        want, fend = _desired(xd - ea - de * end, vd - rate, p0 + dp * end - base, seg, segments, gaps, cmesh)
        if want != mode and events < MAX_EVENTS_PER_STEP:
            # Locate the change on the cubic through delta and delta' at both ends (cheap), then carry the
            # state there exactly; if the cubic placed it a little early, the next pass finds it again.
            xa, va = _mesh_state(zr, zi, mesh_rows, lev, kept[lev])
            span = (end - s) * hstep
            lo, hi = 0.0, 1.0
            kon, kapp, papp, krec, prec, back = (segments[0, seg], segments[1, seg], segments[2, seg],
                                                 segments[3, seg], segments[4, seg], segments[5, seg])
            for _ in range(BISECTIONS):  # ``_desired`` on scalars (see ``_sample``)
                mid = 0.5 * (lo + hi)
                xm, vm = _hermite(xa, va, xd, vd, span, mid)
                sm = s + (end - s) * mid
                rest = p0 + dp * sm - base
                q, t = _sample(papp - rest, n)
                ga = gaps[0, q] + t * (gaps[0, q + 1] - gaps[0, q])
                q, t = _sample(rest - prec, n)
                gr = gaps[1, q] + t * (gaps[1, q + 1] - gaps[1, q])
                if _law(xm - ea - de * sm, vm - rate, kon, kapp, ga, krec, gr, back, cmesh)[0] != mode:
                    hi = mid
                else:
                    lo = mid
            hi = s + (end - s) * hi
            _advance(zr, zi, tr, ti, lev, s, hi, hstep, f0, df, ea, de, p0, dp, base, seg, mode, segments, gaps,
                     lam, forcing, te_forcing, kg, cm, kept)
            xd, vd = _mesh_state(tr, ti, mesh_rows, lev, kept[lev])
            mode = _desired(xd - ea - de * hi, vd - rate, p0 + dp * hi - base, seg, segments, gaps, cmesh)[0]
            for k in range(kept[lev]):
                zr[k], zi[k] = tr[k], ti[k]
            new = level_of[seg, mode]
            if new != lev:
                _switch(zr, zi, lev, new, vecs, inv, kept, pairs, full, x)
                lev = new
            s = hi
            events += 1
            continue
        for k in range(kept[lev]):
            zr[k], zi[k] = tr[k], ti[k]
        s = end
        if end >= 1.0:
            return turn, seg, mode, lev, fend
        seg += 1
        if seg == nseg:
            seg = 0
            turn += 1.0
        # The candidates change at the break: the mode the state calls for on the new segment.
        xd, vd = _mesh_state(zr, zi, mesh_rows, lev, kept[lev])
        mode = _desired(xd - ea - de * s, vd - rate, nxt - turn * period, seg, segments, gaps, cmesh)[0]
        new = level_of[seg, mode]
        if new != lev:
            _switch(zr, zi, lev, new, vecs, inv, kept, pairs, full, x)
            lev = new


@entry_kernel(fastmath={"contract"}, nogil=True)
def _contact_scenario(steps, phase, tm, te, h, breaks, nseg, period, segments, gaps, cmesh, level_of, lam,
                      forcing, te_forcing, kg, cm, vecs, inv, kept, pairs, out_rows, mesh_rows, regular, zr, zi,
                      cursor, last, out, force):
    m, n = zr.size, gaps.shape[1]
    full = np.empty(m, np.complex128)
    x = np.empty(m)
    tr, ti = np.empty(m), np.empty(m)
    at, w = np.array([0.0, 1.0, 0.5]), np.empty(3)  # w at the step's start, end and middle
    turn, seg, mode = cursor[0], int(cursor[1]), int(cursor[2])
    lev = level_of[seg, mode]
    fend = 0.0
    for i in range(steps.size):
        p0, dp, hstep = phase[i], phase[i + 1] - phase[i], steps[i]
        f0, df, ea, de = tm[i], tm[i + 1] - tm[i], te[i], te[i + 1] - te[i]
        base = turn * period
        kon, kapp, papp, krec, prec, back = (segments[0, seg], segments[1, seg], segments[2, seg], segments[3, seg],
                                             segments[4, seg], segments[5, seg])
        fast = False
        if not base + breaks[seg + 1] < p0 + dp and hstep == h:
            # A regular step, nearly every one: the precomputed factors and the law at the step's end, inline
            # (the arithmetic of ``_forcing``, ``_mesh_state`` and ``_desired``, on scalars: see ``_sample``).
            # Only where the law's mode changes there, at a segment break or on an irregular step does the step
            # go through ``_contact_step``, which locates the events.
            rate = de / hstep
            damp = cm[lev] * rate
            curved = mode & (_APPROACH | _RECESS)  # an off-path spring touches: its gap enters w, and curves
            for j in range(3 if curved else 2):
                rest = p0 + dp * at[j] - base
                g = -kon * back if mode & _BACK else 0.0
                if mode & _APPROACH:
                    q, t = _sample(papp - rest, n)
                    g += kapp * (gaps[0, q] + t * (gaps[0, q + 1] - gaps[0, q]))
                if mode & _RECESS:
                    q, t = _sample(rest - prec, n)
                    g += krec * (gaps[1, q] + t * (gaps[1, q + 1] - gaps[1, q]))
                w[j] = kg[lev] * (ea + de * at[j]) + damp + g
            wa, wb = w[0], w[1]
            w2 = 2.0 * (wa + wb) - 4.0 * w[2] if curved else 0.0
            w1 = wb - wa - w2
            xd, vd = 0.0, 0.0
            for k in range(kept[lev]):
                tr[k] = (regular[lev, 0, k] * zr[k] - regular[lev, 1, k] * zi[k] + regular[lev, 2, k] * f0
                         + regular[lev, 4, k] * df + regular[lev, 6, k] * wa + regular[lev, 8, k] * w1
                         + 2.0 * regular[lev, 10, k] * w2)
                ti[k] = (regular[lev, 0, k] * zi[k] + regular[lev, 1, k] * zr[k] + regular[lev, 3, k] * f0
                         + regular[lev, 5, k] * df + regular[lev, 7, k] * wa + regular[lev, 9, k] * w1
                         + 2.0 * regular[lev, 11, k] * w2)
                xd += mesh_rows[lev, 0, 0, k] * tr[k] - mesh_rows[lev, 1, 0, k] * ti[k]
                vd += mesh_rows[lev, 0, 1, k] * tr[k] - mesh_rows[lev, 1, 1, k] * ti[k]
            rest = p0 + dp * 1.0 - base
            q, t = _sample(papp - rest, n)
            ga = gaps[0, q] + t * (gaps[0, q + 1] - gaps[0, q])
            q, t = _sample(rest - prec, n)
            gr = gaps[1, q] + t * (gaps[1, q + 1] - gaps[1, q])
            want, fend = _law(xd - ea - de * 1.0, vd - rate, kon, kapp, ga, krec, gr, back, cmesh)
            if want == mode:
                fast = True
                for k in range(kept[lev]):
                    zr[k], zi[k] = tr[k], ti[k]
        if not fast:
            turn, seg, mode, lev, fend = _contact_step(
                p0, dp, hstep, f0, df, ea, de, h, turn, seg, mode, lev, breaks, nseg, period, segments, gaps,
                cmesh, level_of, lam, forcing, te_forcing, kg, cm, vecs, inv, kept, pairs, mesh_rows, zr, zi, tr, ti,
                full, x)
        for r in range(out.shape[1]):
            y = 0.0
            for k in range(kept[lev]):
                y += out_rows[lev, 0, r, k] * zr[k] - out_rows[lev, 1, r, k] * zi[k]
            out[i, r] = y - last[r]
            last[r] = y
        force[i] = fend
    cursor[0], cursor[1], cursor[2] = turn, seg, mode

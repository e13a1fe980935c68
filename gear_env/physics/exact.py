"""Exponential propagation for piecewise-constant Kg: exact up to roundoff, and the fastest solver.

Between two stiffness switches the modal system is linear time-invariant,
x' = A_k x + b T_M(t) with x = [eta, eta'] and T_M linear between nodes.
In the eigenbasis of A_k each component evolves as

    z(t + h) = exp(l h) z + b_k h [f_a phi1(l h) + (f_b - f_a) phi2(l h)]
                          + u_k h [w_a phi1(l h) + (w_b - w_a) phi2(l h)],

phi1(x) = (e^x - 1)/x and phi2(x) = (e^x - 1 - x)/x^2, exact for a linear
torque f. The second line is the transmission error's force along the mesh
(``errors``): w = Kg_k e + c_m e' with e linear between nodes, so w is
linear too and the step stays exact. At each switch (a phase breakpoint of ``MeshStiffness``, located by
the linear phase between nodes) the state moves to the next level's
eigenbasis through a precomputed transition matrix. A step with no switch in
it, the common case, uses factors precomputed for the regular step. The step
size therefore does not limit accuracy, only how finely the output is
sampled (``simulate`` samples at 4 x the sensor rate).

The state is real, so the coordinates on conjugate eigenvalues are
conjugate: only one of each pair is propagated (7 complex coordinates for
the 14 states), and the outputs take twice its real part.

The free rotation of the train (the null vector of diag(lam) + Kg u u^T,
the same for every Kg) is unforced, since the torques balance, and the
bearings do not see it. It is removed first: that leaves A_k nonsingular and
its eigenvectors well conditioned however small the mass damping.
"""

from __future__ import annotations

import cmath
import collections
import functools
import threading
from collections.abc import Sequence

import numba
import numpy as np

from gear_env.physics.dynamics import ModalForm
from gear_env.physics.kernels import entry_kernel, generated_module, over_scenarios
from gear_env.physics.mesh import MeshStiffness, mesh_arrays, mesh_segment_entry
from gear_env.physics.params import Gearbox

__all__ = ["ExactSystems", "exact_velocities", "rotation_free_basis"]


def rotation_free_basis(modal: ModalForm) -> np.ndarray:
    """(8, 7) orthonormal modal basis that leaves out the free rotation of the train.

    The modes of Kbar with lam = 0 (the two shaft lines turning freely) share
    the damping alpha, and within them the mesh strains only the direction of
    u; the basis keeps that direction and the modes with lam > 0. In it the
    equations keep their form (diagonal lam and c plus the rank-one mesh term)
    for every Kg.
    """
    zero = modal.lam == 0.0
    basis = np.zeros((modal.lam.size, modal.lam.size - int(zero.sum()) + 1))
    basis[~zero, :-1] = np.eye(basis.shape[1] - 1)
    basis[zero, -1] = modal.u[zero] / np.linalg.norm(modal.u[zero])
    return basis


_LEVELS: collections.OrderedDict = collections.OrderedDict()
"""Decompositions by (gearbox, Kg, damped), least recently used first, at most ``_LEVELS_KEPT``: the healthy levels
of a gear stage recur every episode of a task whose stage is not drawn."""
_LEVELS_KEPT = 1024
_LEVELS_LOCK = threading.Lock()  # a batch's steady searches run on threads (kernels.over_scenarios)


def _levels(gearbox: Gearbox, keys: Sequence[tuple[float, bool]]) -> list[tuple[np.ndarray, ...]]:
    """Eigen-decompositions of the state matrix at each (Kg, damped) of ``keys``: Kg [N/m], and without the
    mesh damping c_m unless ``damped`` (the teeth apart: ``exact_contact``). Those not cached are decomposed
    together, one stacked LAPACK call (the same bits as one call each).

    Each is (basis, lam, vecs, inv, forcing, te_forcing, pairs): the eigenvalues are
    ordered as the ``pairs`` with positive imaginary part, then the real
    ones, then the conjugates of the first, in the same order. A real state
    has conjugate components on conjugate eigenvalues, so only the first
    ``lam.size - pairs`` are propagated.
    """
    keys = [(float(kg), bool(damped)) for kg, damped in keys]
    with _LEVELS_LOCK:
        missing = [k for k in dict.fromkeys(keys) if (gearbox, *k) not in _LEVELS]
        if missing:
            _LEVELS.update({(gearbox, *k): level
                            for k, level in zip(missing, _decompose(gearbox, missing), strict=True)})
        out = []
        for k in keys:
            _LEVELS.move_to_end((gearbox, *k))
            out.append(_LEVELS[(gearbox, *k)])
        while len(_LEVELS) > _LEVELS_KEPT:
            _LEVELS.popitem(last=False)
    return out


def _decompose(gearbox: Gearbox, keys: list[tuple[float, bool]]) -> list[tuple[np.ndarray, ...]]:
    modal = ModalForm.from_gearbox(gearbox)
    basis = rotation_free_basis(modal)
    n = basis.shape[1]
    u = basis.T @ modal.u
    stiffness, damping = basis.T @ (modal.lam[:, None] * basis), basis.T @ (modal.c[:, None] * basis)
    uu = np.outer(u, u)
    a = np.zeros((len(keys), 2 * n, 2 * n))
    a[:, :n, n:] = np.eye(n)
    for i, (kg, damped) in enumerate(keys):
        a[i, n:, :n] = -(stiffness + kg * uu)
        a[i, n:, n:] = -(damping + (modal.mesh_damping if damped else 0.0) * uu)
    lam_all, vecs_all = np.linalg.eig(a)
    lams, vecs, ups = [], [], []
    for (kg, _), lam, vec in zip(keys, lam_all, vecs_all, strict=True):
        # LAPACK (dgeev) returns a conjugate pair consecutively, positive imaginary part first, with
        # conjugate eigenvectors: pair by position (equal eigenvalues, e.g. at Kg = 0, stay apart).
        up = np.flatnonzero(lam.imag > 0)
        order = np.concatenate([up, np.flatnonzero(lam.imag == 0), up + 1])
        if sorted(order) != list(range(lam.size)) or np.any(lam[up + 1] != np.conj(lam[up])):
            raise np.linalg.LinAlgError(f"the eigenvalues at Kg = {kg} N/m do not come in conjugate pairs")
        lams.append(lam[order])
        vecs.append(vec[:, order])
        ups.append(up.size)
    invs = np.linalg.inv(np.stack(vecs))
    g = basis.T @ modal.g
    out = []
    for lam, vec, inv, pairs in zip(lams, vecs, invs, ups, strict=True):
        result = (basis, lam, vec, inv, inv[:, n:] @ g, inv[:, n:] @ u, pairs)
        for x in result[:-1]:
            x.flags.writeable = False
        out.append(result)
    return out


class ExactSystems:
    """The state matrix at each stiffness level of B scenarios, decomposed and padded for the kernel.

    Args:
        gearboxes: each scenario's gear stage.
        meshes: Kg of each scenario.
        rows: (B, r, 8) rows that map the modal velocity to the outputs (scaled by 1 / dt, their changes
            over a step are the cell-mean accelerations).
        h: the regular step [s] whose factors are precomputed.
    """

    def __init__(self, gearboxes: Sequence[Gearbox], meshes: Sequence[MeshStiffness], rows: np.ndarray, h: float):
        per = [np.unique(mesh.values, return_inverse=True) for mesh in meshes]
        levels = [_levels(gb, [(kg, True) for kg in lv]) for gb, (lv, _) in zip(gearboxes, per, strict=True)]
        m = levels[0][0][1].size
        shape = (len(meshes), max(len(lv) for lv in levels), m)
        b_count, n_lev, _ = shape
        self.lam = np.zeros(shape, complex)
        self.forcing = np.zeros(shape, complex)
        self.te_forcing = np.zeros(shape, complex)
        self.kg_level = np.zeros(shape[:2])
        self.mesh_damping = np.array([ModalForm.from_gearbox(gb).mesh_damping for gb in gearboxes])
        self.pairs = np.zeros(shape[:2], np.int64)
        self.kept = np.zeros(shape[:2], np.int64)
        self.trans = np.zeros((b_count, n_lev, n_lev, m, m), complex)
        # Output rows (real, imaginary parts), doubled on the pairs: 2 Re(o z) counts the conjugate too.
        self.out_rows = np.zeros((b_count, n_lev, 2, rows.shape[1], m))
        self.seg_level = np.zeros((b_count, max(mesh.values.size for mesh in meshes)), np.int64)
        self._levels = []
        for b, (lv, (_, seg_level)) in enumerate(zip(levels, per, strict=True)):
            for j, (basis, lam, vecs, inv, forcing, te_forcing, pairs) in enumerate(lv):
                self.lam[b, j], self.forcing[b, j], self.pairs[b, j], self.kept[b, j] = lam, forcing, pairs, m - pairs
                self.te_forcing[b, j], self.kg_level[b, j] = te_forcing, per[b][0][j]
                o = rows[b] @ basis @ vecs[m // 2:]
                o[:, :pairs] *= 2.0
                o[:, m - pairs:] = 0.0  # the conjugates: counted by the doubled pairs, never propagated
                self.out_rows[b, j] = o.real, o.imag
                for i, level in enumerate(lv):
                    self.trans[b, i, j] = inv @ level[2]  # from level i's eigenbasis to level j's
            self.seg_level[b, : seg_level.size] = seg_level
            self._levels.append(lv)
        self.mesh = mesh_arrays(meshes)
        self._systems = (list(gearboxes), list(meshes), rows)
        self.h = float(h)
        # exp(l h), h phi1(l h) b, h phi2(l h) b, h phi1(l h) u, h phi2(l h) u as (real, imaginary) rows.
        self.regular = np.empty((b_count, n_lev, 10, m))
        _regular_table(self.lam, self.forcing, self.te_forcing, self.h, self.regular)

    def start(self, eta0: np.ndarray, phase0: np.ndarray) -> tuple[np.ndarray, ...]:
        """Kernel state at rest at modal displacements eta0 (B, 8) and phases phase0 (B,).

        eta0 must have no part along the free rotation (a static deflection has none).
        The state: the eigen-coordinates (real and imaginary parts), (whole periods, segment) of
        the phase, and the outputs at the current node.
        """
        breaks, _, _, nseg, period = self.mesh
        z = np.zeros((2, *self.lam.shape[::2]))
        cursor = np.empty((len(self._levels), 2))
        for b, lv in enumerate(self._levels):
            turns, _, seg = mesh_segment_entry(float(phase0[b]), breaks[b], int(nseg[b]), float(period[b]))
            cursor[b] = turns, seg
            basis, _, _, inv, _, _, _ = lv[self.seg_level[b, seg]]
            zb = inv @ np.concatenate([basis.T @ eta0[b], np.zeros(basis.shape[1])])
            z[0, b], z[1, b] = zb.real, zb.imag
        return z, cursor, np.zeros((len(self._levels), self.out_rows.shape[3]))

    def modal_state(self, b: int, state: tuple[np.ndarray, ...]) -> np.ndarray:
        """(2, 8): scenario b's modal displacement and velocity in ``state`` (from ``start`` or ``propagate``)."""
        lev = int(self.seg_level[b, int(state[1][b, 1])])
        basis, _, vecs, _, _, _, pairs = self._levels[b][lev]
        kept = int(self.kept[b, lev])
        z = state[0][0, b, :kept] + 1j * state[0][1, b, :kept]
        x = (vecs @ np.concatenate([z, np.conj(z[:pairs])])).real
        n = basis.shape[1]
        return np.stack([basis @ x[:n], basis @ x[n:]])

    def periodic_state(self, b: int, phase: np.ndarray, h: float, torque: float, error: np.ndarray, state) -> None:
        """Set scenario b's eigen-coordinates in ``state`` (from ``start`` at phase[0]) to the periodic solution.

        At a constant mesh rate and torque the system is periodic over the phase interval phase[0] ..
        phase[-1] (nodes h apart, spanning a whole number of Kg's periods and a period of the error e given at
        them). The state after one period is Phi z + r: Phi (``monodromy``) and r, the forced response from
        rest (one propagation over the period's nodes). The periodic state solves (I - Phi) z = r, one linear
        solve; every mode is damped, so I - Phi is regular.
        """
        gb, mesh, rows = (x[b] for x in self._systems)
        n = phase.size - 1
        sub = ExactSystems([gb], [mesh], rows[None], h)
        sub_state = sub.start(np.zeros((1, ModalForm.from_gearbox(gb).lam.size)), phase[:1])
        sub.propagate(np.full(n, h), phase[None], np.full((1, n + 1), torque), error[None], sub_state)
        m = self.lam.shape[2]
        pairs = int(self.pairs[b, self.seg_level[b, int(state[1][b, 1])]])
        kept = m - pairs
        forced = sub_state[0][0, 0, :kept] + 1j * sub_state[0][1, 0, :kept]
        r = np.concatenate([forced, np.conj(forced[:pairs])])
        z = np.linalg.solve(np.eye(m) - self.monodromy(b, phase, h, state), r)
        state[0][:, b] = 0.0
        state[0][0, b, :kept], state[0][1, b, :kept] = z[:kept].real, z[:kept].imag

    def monodromy(self, b: int, phase: np.ndarray, h: float, state) -> np.ndarray:
        """Scenario b's homogeneous map over the phase interval phase[0] .. phase[-1] (n steps h apart, a whole
        number of Kg's periods) in the eigenbasis of the level at ``state``'s segment (from ``start`` at
        phase[0]): the power of the product of each segment's exp(l h) and the transitions between levels over
        one period of Kg."""
        m = self.lam.shape[2]
        turn, seg = float(state[1][b, 0]), int(state[1][b, 1])
        lev0 = lev = int(self.seg_level[b, seg])
        breaks, _, _, nseg, period = self.mesh
        rate = (phase[-1] - phase[0]) / ((phase.size - 1) * h)  # mesh cycles per second
        stop = phase[0] + period[b]
        phi, at = np.eye(m, dtype=complex), phase[0]
        while True:  # segment by segment, as the kernel splits a step at a switch
            nxt = turn * period[b] + breaks[b, seg + 1]
            end = min(nxt, stop)
            phi = np.exp(self.lam[b, lev] * ((end - at) / rate))[:, None] * phi
            if nxt >= stop:
                break
            at, seg = nxt, seg + 1
            if seg == nseg[b]:
                seg, turn = 0, turn + 1.0
            new = int(self.seg_level[b, seg])
            if new != lev:
                phi, lev = self.trans[b, lev, new] @ phi, new
        assert lev == lev0, "a whole period of Kg ends on the level it started on"
        return np.linalg.matrix_power(phi, round((phase[-1] - phase[0]) / period[b]))

    def basis_map(self, b: int, state) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(basis, vecs, inv) of scenario b's level at ``state``'s segment: modal displacements are basis @ y,
        the state [y, y'] is vecs @ z for the eigen-coordinates z (all of them, conjugates included)."""
        basis, _, vecs, inv, _, _, _ = self._levels[b][int(self.seg_level[b, int(state[1][b, 1])])]
        return basis, vecs, inv

    def propagate(self, steps: np.ndarray, phase: np.ndarray, torque: np.ndarray, error: np.ndarray,
                  state: tuple[np.ndarray, ...]) -> np.ndarray:
        """Advance ``state`` over the nodes; the changes of the outputs (B, N - 1, r) from node to node.

        Args:
            steps: (N - 1,) node spacings [s]; a step equal to ``h`` uses the precomputed factors.
            phase, torque, error: (B, N) mesh phase [cycles], motor torque [N m] and transmission error [m]
                at the nodes, linear in between; node 0 is where the state is.
            state: from ``start`` or the previous call; updated.
        """
        out = np.empty((phase.shape[0], steps.size, self.out_rows.shape[3]))
        breaks, _, _, nseg, period = self.mesh
        z, cursor, last = state
        over_scenarios(_scenario_kernel(int(self.kept.max())), phase.shape[0], lambda b: (
            steps, phase[b], torque[b], error[b], self.h, breaks[b], nseg[b], period[b], self.seg_level[b],
            self.lam[b], self.forcing[b], self.te_forcing[b], self.kg_level[b], self.mesh_damping[b], self.regular[b],
            self.pairs[b], self.kept[b], self.trans[b], self.out_rows[b], z[0, b], z[1, b], cursor[b], last[b],
            out[b]))
        return out


# Called by kernels, so never cached alone (see physics.kernels). Called by kernels with and without
# fastmath, so it sets its own (physics.kernels: a callee that leaves it unset inherits it from whichever
# caller compiles it first, and the process then gives other bits).
@numba.njit(fastmath=False)
def _phi012(x):
    """exp(x), phi1(x), phi2(x); series below |x| = 1e-3, where the closed forms cancel."""
    ex = cmath.exp(x)
    if abs(x) < 1e-3:
        return ex, 1.0 + x / 2.0 + x * x / 6.0 + x**3 / 24.0, 0.5 + x / 6.0 + x * x / 24.0 + x**3 / 120.0
    return ex, (ex - 1.0) / x, (ex - 1.0 - x) / (x * x)


@numba.njit(fastmath=False)
def _regular_factors(lam, forcing, te_forcing, h, out):
    for b in range(lam.shape[0]):
        for j in range(lam.shape[1]):
            for k in range(lam.shape[2]):
                e0, e1, e2 = _phi012(lam[b, j, k] * h)
                out[b, j, 0, k], out[b, j, 1, k] = e0.real, e0.imag
                for row, x in enumerate((forcing[b, j, k] * h * e1, forcing[b, j, k] * h * e2,
                                         te_forcing[b, j, k] * h * e1, te_forcing[b, j, k] * h * e2)):
                    out[b, j, 2 + 2 * row, k], out[b, j, 3 + 2 * row, k] = x.real, x.imag


@entry_kernel()
def _regular_table(lam, forcing, te_forcing, h, out):
    """``_regular_factors`` called from Python: an entry kernel, so it can be cached (see physics.kernels)."""
    _regular_factors(lam, forcing, te_forcing, h, out)


@numba.njit(fastmath={"contract"})
def _generic_step(p0, p1, hstep, f0, df, t0, dt0, turn, seg, lev, breaks, nseg, period, seg_level, lam, forcing,
                  te_forcing, kg_level, cm, pairs, kept, trans, zr, zi, full):
    """One step split at the stiffness switches in it (or of irregular length); returns (turn, seg, lev).

    Torque f0 + df x and transmission error t0 + dt0 x are linear in the step's fraction x.
    """
    m = zr.size
    damp = cm * dt0 / hstep  # c_m e', constant over the step
    s = 0.0
    while True:
        nxt = turn * period + breaks[seg + 1]
        end = (nxt - p0) / (p1 - p0) if nxt < p1 else 1.0
        hs = (end - s) * hstep
        fa = f0 + df * s
        fb = f0 + df * end
        wa = kg_level[lev] * (t0 + dt0 * s) + damp
        wb = kg_level[lev] * (t0 + dt0 * end) + damp
        for k in range(kept[lev]):
            e0, e1, e2 = _phi012(lam[lev, k] * hs)
            z = (e0 * complex(zr[k], zi[k]) + forcing[lev, k] * hs * (fa * e1 + (fb - fa) * e2)
                 + te_forcing[lev, k] * hs * (wa * e1 + (wb - wa) * e2))
            zr[k], zi[k] = z.real, z.imag
        if end >= 1.0:
            return turn, seg, lev
        s = end
        seg += 1
        if seg == nseg:
            seg = 0
            turn += 1.0
        new = seg_level[seg]
        if new != lev:
            # The whole state (the kept components and the conjugates of the pairs) into the new basis.
            nk = kept[lev]
            for k in range(nk):
                full[k] = complex(zr[k], zi[k])
            for k in range(pairs[lev]):
                full[nk + k] = complex(zr[k], -zi[k])
            for k in range(kept[new]):
                acc = 0j
                for j in range(m):
                    acc += trans[lev, new, k, j] * full[j]
                zr[k], zi[k] = acc.real, acc.imag
            lev = new


def _kernel_source(kept: int) -> str:
    """Source of the one-scenario kernel with the first ``kept`` eigen-coordinates unrolled into scalars.

    A regular step without a switch (nearly every step) updates the
    coordinates in registers: z <- exp(l h) z + h phi1 b f0 + h phi2 b (f1 - f0) + h phi1 u w0 + h phi2 u (w1 - w0).
    Steps with a switch go through ``_generic_step`` on arrays. Unrolled, a
    step without a switch measured 1.6x faster than the loop, which
    round-trips z through memory (1.3x on average over a healthy mesh's steps).
    """
    ks = range(kept)

    def load_factors(indent: str) -> list[str]:
        return [indent + f"e{k}, s{k}, a{k}, b{k}, c{k}, d{k}, g{k}, j{k}, m{k}, n{k} = f[0, {k}], f[1, {k}], "
                f"f[2, {k}], f[3, {k}], f[4, {k}], f[5, {k}], f[6, {k}], f[7, {k}], f[8, {k}], f[9, {k}]"
                for k in ks] + [indent + "o = out_rows[lev]", indent + "kgl = kg_level[lev]"]

    def load_state(indent: str) -> list[str]:
        return [indent + f"zr{k}, zi{k} = zr[{k}], zi[{k}]" for k in ks]

    def store_state(indent: str) -> list[str]:
        return [indent + f"zr[{k}], zi[{k}] = zr{k}, zi{k}" for k in ks]

    lines = [
        "def propagate(steps, phase, tm, te, h, breaks, nseg, period, seg_level, lam, forcing, te_forcing, kg_level,",
        "              cm, regular, pairs, kept, trans, out_rows, zr, zi, cursor, last, out):",
        "    full = np.empty(zr.size, np.complex128)",
        "    cmh = cm / h",
        "    turn = cursor[0]",
        "    seg = int(cursor[1])",
        "    lev = seg_level[seg]",
        "    f = regular[lev]",
        *load_factors("    "),
        *load_state("    "),
        "    for i in range(steps.size):",
        "        f0 = tm[i]",
        "        df = tm[i + 1] - f0",
        "        ea = te[i]",
        "        de = te[i + 1] - ea",
        "        if turn * period + breaks[seg + 1] >= phase[i + 1] and steps[i] == h:",
        "            wa = kgl * ea + cmh * de",
        "            dw = kgl * de",
        *[f"            zr{k}, zi{k} = (e{k} * zr{k} - s{k} * zi{k} + a{k} * f0 + c{k} * df + g{k} * wa + m{k} * dw, "
          f"e{k} * zi{k} + s{k} * zr{k} + b{k} * f0 + d{k} * df + j{k} * wa + n{k} * dw)" for k in ks],
        "        else:",
        *store_state("            "),
        "            turn, seg, new = _generic_step(phase[i], phase[i + 1], steps[i], f0, df, ea, de, turn, seg, lev,",
        "                                           breaks, nseg, period, seg_level, lam, forcing, te_forcing,",
        "                                           kg_level, cm, pairs, kept, trans, zr, zi, full)",
        *load_state("            "),
        "            if new != lev:",
        "                lev = new",
        "                f = regular[lev]",
        *load_factors("                "),
        "        for r in range(out.shape[1]):",
        "            y = " + " + ".join(f"(o[0, r, {k}] * zr{k} - o[1, r, {k}] * zi{k})" for k in ks),
        "            out[i, r] = y - last[r]",
        "            last[r] = y",
        *store_state("    "),
        "    cursor[0] = turn",
        "    cursor[1] = seg",
    ]
    return "\n".join(lines) + "\n"


@functools.cache
def _scenario_kernel(kept: int):
    """The compiled one-scenario kernel for ``kept`` propagated coordinates (compiled on first use, then cached
    on disk); a batch runs it per scenario (``over_scenarios``)."""
    source = "import numpy as np\n\nfrom gear_env.physics.exact import _generic_step\n\n\n" + _kernel_source(kept)
    module, cacheable = generated_module(f"exact_kernel_{kept}", source)
    # "contract" lets LLVM fuse multiply-adds; the operation order stays fixed. Only this entry kernel is cached
    # (see physics.kernels), with ``_generic_step`` compiled into it.
    return (entry_kernel if cacheable else numba.njit)(fastmath={"contract"}, nogil=True)(module.propagate)


def exact_velocities(
    gearbox: Gearbox,
    mesh: MeshStiffness,
    t: np.ndarray,
    phase: np.ndarray,
    motor_torque: np.ndarray,
    eta0: np.ndarray,
    error: np.ndarray | None = None,
) -> np.ndarray:
    """Bearing velocities (x1, y1, x2, y2) [m/s] at the nodes ``t``, for one scenario.

    Args:
        gearbox: the gear stage.
        mesh: Kg as a function of the phase.
        t: increasing node times [s]; the phase, the torque and the error are linear between them.
        phase: mesh phase at the nodes [cycles], increasing.
        motor_torque: T_M at the nodes [N m].
        eta0: modal displacement at t[0], with no free rotation (the velocity starts at zero).
        error: transmission error e at the nodes [m] (``errors``); None for none.
    """
    steps = np.diff(np.asarray(t, float))
    rows = ModalForm.from_gearbox(gearbox).bearing_rows
    systems = ExactSystems([gearbox], [mesh], rows[None], float(np.median(steps)))
    state = systems.start(np.asarray(eta0, float)[None], np.asarray(phase[:1], float))
    error = np.zeros(len(t)) if error is None else np.asarray(error, float)
    jumps = systems.propagate(steps, np.asarray(phase, float)[None], np.asarray(motor_torque, float)[None],
                              error[None], state)
    return np.concatenate([np.zeros((1, 4)), np.cumsum(jumps[0], axis=0)])

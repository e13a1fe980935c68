"""Exact propagation for piecewise-constant Kg (the reference solution).

Between two stiffness switches the modal system is linear time-invariant,
x' = A_k x + b T_M(t) with x = [eta, eta'] and T_M linear between grid nodes.
In the eigenbasis of A_k each component evolves as

    z(t + h) = exp(l h) z + b_k h [f_a phi1(l h) + (f_b - f_a) phi2(l h)],

phi1(x) = (e^x - 1)/x and phi2(x) = (e^x - 1 - x)/x^2, exact for a linear
torque. At each switch (a phase breakpoint of ``MeshStiffness``, located by
the linear phase between nodes) the state moves to the next segment's
eigenbasis. The only error left is roundoff.
"""

from __future__ import annotations

import cmath

import numba
import numpy as np

from gear_env.physics.dynamics import ModalForm
from gear_env.physics.mesh import MeshStiffness

__all__ = ["exact_velocities"]


def exact_velocities(
    modal: ModalForm,
    mesh: MeshStiffness,
    t: np.ndarray,
    phase: np.ndarray,
    motor_torque: np.ndarray,
    eta0: np.ndarray,
) -> np.ndarray:
    """Bearing velocities (x1, y1, x2, y2) [m/s] at the nodes ``t``.

    Args:
        modal: the modal equations.
        mesh: Kg as a function of the phase.
        t: increasing node times [s]; the phase and the torque are linear between them.
        phase: mesh phase at the nodes [cycles], increasing.
        motor_torque: T_M at the nodes [N m].
        eta0: modal displacement at t[0] (the velocity starts at zero).
    """
    levels, seg_level = np.unique(mesh.values, return_inverse=True)
    n = modal.lam.size
    lam_e = np.empty((levels.size, 2 * n), complex)
    vecs = np.empty((levels.size, 2 * n, 2 * n), complex)
    inv = np.empty_like(vecs)
    forcing = np.empty((levels.size, 2 * n), complex)
    for j, kg in enumerate(levels):
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -(np.diag(modal.lam) + kg * np.outer(modal.u, modal.u))
        a[n:, n:] = -(np.diag(modal.c) + modal.mesh_damping * np.outer(modal.u, modal.u))
        lam_e[j], vecs[j] = np.linalg.eig(a)
        inv[j] = np.linalg.inv(vecs[j])
        forcing[j] = inv[j][:, n:] @ modal.g
    x0 = np.concatenate([eta0, np.zeros(n)])
    out = np.empty((t.size, modal.bearing_rows.shape[0]))
    _propagate(
        np.asarray(t, float), np.asarray(phase, float), np.asarray(motor_torque, float),
        mesh.breaks, seg_level.astype(np.int64), float(mesh.period),
        lam_e, vecs, inv, forcing, modal.bearing_rows, x0, out,
    )
    return out


@numba.njit(cache=True)
def _phi12(x):
    if abs(x) < 1e-3:
        return 1.0 + x / 2.0 + x * x / 6.0 + x**3 / 24.0, 0.5 + x / 6.0 + x * x / 24.0 + x**3 / 120.0
    ex = cmath.exp(x)
    return (ex - 1.0) / x, (ex - 1.0 - x) / (x * x)


@numba.njit(cache=True)
def _propagate(t, phase, tm, breaks, seg_level, period, lam_e, vecs, inv, forcing, rows, x0, out):
    m = x0.size
    n = m // 2
    nseg = seg_level.size
    turn = np.floor(phase[0] / period)
    rest = phase[0] - turn * period
    seg = np.searchsorted(breaks, rest, side="right") - 1
    seg = min(max(seg, 0), nseg - 1)
    lev = seg_level[seg]
    z = inv[lev] @ (x0 + 0j)
    out[0] = rows @ x0[n:]
    for i in range(t.size - 1):
        p0 = phase[i]
        p1 = phase[i + 1]
        h = t[i + 1] - t[i]
        f0 = tm[i]
        f1 = tm[i + 1]
        s = 0.0
        while True:
            nxt = turn * period + breaks[seg + 1]
            end = (nxt - p0) / (p1 - p0) if nxt < p1 else 1.0
            hs = (end - s) * h
            fa = f0 + (f1 - f0) * s
            fb = f0 + (f1 - f0) * end
            for k in range(m):
                lh = lam_e[lev, k] * hs
                e1, e2 = _phi12(lh)
                z[k] = cmath.exp(lh) * z[k] + forcing[lev, k] * hs * (fa * e1 + (fb - fa) * e2)
            if end >= 1.0:
                break
            s = end
            seg += 1
            if seg == nseg:
                seg = 0
                turn += 1.0
            new = seg_level[seg]
            if new != lev:
                x = (vecs[lev] @ z).real
                z = inv[new] @ (x + 0j)
                lev = new
        x = (vecs[lev] @ z).real
        out[i + 1] = rows @ x[n:]

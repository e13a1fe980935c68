"""The drive on the internal grid, compiled: speed and torque between drive nodes, mesh phase, Kg.

Load, motor torque and quasi-static speed are known at drive nodes every
``factor`` internal steps (one per output sample); in between they are
linear. The phase integrates the linear speed exactly (trapezoid), step by
step in a fixed order, so any split into blocks gives the same bits. Kg for
the step ending at node i is its exact average over the cell [i - 1/2, i + 1/2]
(phase midpoints), which places a stiffness switch inside a step at its
exact fraction of the step.
"""

from __future__ import annotations

import numba
import numpy as np

from gear_env.physics.kernels import entry_kernel, over_scenarios
from gear_env.physics.mesh import mesh_integral, mesh_segment, mesh_segment_entry

__all__ = ["drive_batch", "drive_block", "drive_phases", "edge_batch", "start_state"]


@numba.njit(fastmath={"contract"}, inline="always")
def _value(nodes, k, r, factor):
    """Node values at internal index k factor + r (0 <= r < factor), linear between nodes."""
    return nodes[k] + (r / factor) * (nodes[k + 1] - nodes[k])


@numba.njit(fastmath={"contract"}, inline="always")
def _next(k, r, factor):
    r += 1
    if r == factor:
        return k + 1, 0
    return k, r


@entry_kernel(fastmath={"contract"})  # called from Python only: cached (see physics.kernels)
def drive_phases(speed, factor, half_dt_rate, start, count, phase_start, out):
    """Phases at indices start .. start + count - 1 into ``out``, phase_start at ``start``."""
    k, r = start // factor, start % factor
    v = _value(speed, k, r, factor)
    p = phase_start
    for n in range(count):
        out[n] = p
        k, r = _next(k, r, factor)
        v_next = _value(speed, k, r, factor)
        p += half_dt_rate * (v + v_next)
        v = v_next


@numba.njit(fastmath={"contract"}, inline="always")
def _walk(h, turns, k, breaks, count, period):
    """Segment of phase h >= the previous one, walking on from (turns, k); a jump back restarts."""
    rest = h - turns * period
    if rest < breaks[k]:
        t, r, kk = mesh_segment(h, breaks, count, period)
        return t, kk, r
    while rest >= breaks[k + 1]:
        k += 1
        if k == count:
            k = 0
            turns += 1.0
            rest = h - turns * period
    return turns, k, rest


@numba.njit(fastmath={"contract"})
def drive_block(speed, torque, factor, half_dt_rate, phase0, start, count, breaks, cum, values, nseg, period,
                first_output, state, kg, tm, node_phase, out_phase):
    """Kg, torque and absolute phase for the steps ending at nodes start .. start + count - 1 (one scenario).

    ``state`` carries (relative phase at start - 1, at start, segment turns, segment index, integral of
    Kg at the cell edge start - 1/2) from block to block; the absolute phase is relative + phase0.
    The absolute phase at the output samples (nodes first_output + j factor) goes to ``out_phase[j]``.
    """
    p_prev, p_cur = state[0], state[1]
    turns, seg = state[2], int(state[3])
    i_left = state[4]
    k, r = start // factor, start % factor
    v = _value(speed, k, r, factor)
    j_out, r_out = (start - first_output) // factor, (start - first_output) % factor
    for n in range(count):
        if r_out == 0 and 0 <= j_out < out_phase.size:
            out_phase[j_out] = p_cur + phase0
        j_out, r_out = _next(j_out, r_out, factor)
        tm[n] = _value(torque, k, r, factor)
        node_phase[n] = p_cur + phase0
        k, r = _next(k, r, factor)
        v_next = _value(speed, k, r, factor)
        p_next = p_cur + half_dt_rate * (v + v_next)
        h = 0.5 * (p_cur + p_next) + phase0
        turns, seg, rest = _walk(h, turns, seg, breaks, nseg, period)
        i_right = turns * cum[nseg] + cum[seg] + values[seg] * (rest - breaks[seg])
        width = 0.5 * (p_next - p_prev)
        kg[n] = (i_right - i_left) / width if width > 0.0 else values[seg]
        p_prev, p_cur, i_left, v = p_cur, p_next, i_right, v_next
    state[0], state[1], state[2], state[3], state[4] = p_prev, p_cur, turns, seg, i_left


@entry_kernel(parallel=True)
def drive_batch(speed, torque, factor, half_dt_rate, phase0, start, count, breaks, cum, values, nseg, period,
                first_output, state, kg, tm, node_phase, out_phase):
    """``drive_block`` for B scenarios at once (leading axis B; parallel over scenarios)."""
    for b in numba.prange(speed.shape[0]):
        drive_block(speed[b], torque[b], factor, half_dt_rate[b], phase0[b], start, count, breaks[b], cum[b],
                    values[b], nseg[b], period[b], first_output, state[b], kg[b], tm[b], node_phase[b], out_phase[b])


@entry_kernel(fastmath={"contract"}, nogil=True)
def _edge_block(speed, torque, factor, half_dt_rate, phase0, start, count, first_output, state, phase, tm,
                out_phase):
    p_prev, p_cur = state[0], state[1]
    k, r = (start - 1) // factor, (start - 1) % factor
    t_cur = _value(torque, k, r, factor)
    k, r = _next(k, r, factor)  # index i = start + n below
    t_prev, t_cur, v_cur = t_cur, _value(torque, k, r, factor), _value(speed, k, r, factor)
    j_out, r_out = (start - first_output) // factor, (start - first_output) % factor
    for n in range(count + 1):
        # Node n: the cell edge i - 1/2, between indices i - 1 and i.
        phase[n] = 0.5 * (p_prev + p_cur) + phase0
        tm[n] = 0.5 * (t_prev + t_cur)
        if n == count:
            break
        if r_out == 0 and 0 <= j_out < out_phase.size:
            out_phase[j_out] = p_cur + phase0
        j_out, r_out = _next(j_out, r_out, factor)
        k, r = _next(k, r, factor)
        v_next = _value(speed, k, r, factor)
        p_prev, p_cur = p_cur, p_cur + half_dt_rate * (v_cur + v_next)
        t_prev, t_cur, v_cur = t_cur, _value(torque, k, r, factor), v_next
    state[0], state[1] = p_prev, p_cur


def edge_batch(speed, torque, factor, half_dt_rate, phase0, start, count, first_output, state, phase, tm, out_phase):
    """Phase and torque at the cell edges start - 1/2 .. start + count - 1/2 (B scenarios, on the kernel
    threads).

    The phase at an edge is the mean of its two neighbours', the torque exactly
    its linear value. ``state`` (B, 2) carries the relative phase at indices
    start - 1 and start from block to block (the phases are the same bits as
    ``drive_phases``'); the absolute phase is relative + phase0. The absolute
    phase at the output samples (indices first_output + j factor) in the block
    goes to ``out_phase[:, j]``. phase, tm: (B, count + 1), written.
    """
    over_scenarios(_edge_block, speed.shape[0], lambda b: (
        speed[b], torque[b], factor, half_dt_rate[b], phase0[b], start, count, first_output, state[b], phase[b],
        tm[b], out_phase[b]))


def start_state(speed: np.ndarray, factor: int, half_dt_rate: float, phase0: float, breaks, cum, values, nseg,
                period) -> np.ndarray:
    """``drive_block``'s state before the step ending at node 1 (phase at nodes 0 and 1)."""
    p = np.empty(2)
    drive_phases(speed, factor, half_dt_rate, 0, 2, 0.0, p)
    h = 0.5 * (p[0] + p[1]) + phase0
    turns, rest, k = mesh_segment_entry(h, breaks, nseg, period)
    return np.array([p[0], p[1], turns, k, mesh_integral(h, breaks, cum, values, nseg, period)])

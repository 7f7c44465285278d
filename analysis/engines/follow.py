"""The path-following half of the guidance tick, for one vehicle i of every configuration: the
virtual target p_d(ell), the frame R_F^I(ell) and k1, k2 of the path tables
(:func:`analysis.engines.tables.path_point`), the coordination state xi (2.13)
(:func:`~analysis.engines.tables.coordination_state`, or a virtual vehicle's own xi, Remark 12),
the errors p_F = R_F^T (p - p_d), R_W^F = R_F^T R_W^I and the law (3.1)-(3.2)
(:func:`analysis.guidance.path_following.path_following_law`), into the tick's signal array.

:func:`follow_rows` runs those scalar kernels configuration by configuration. :func:`follow`,
in compiled code, is the same operations in the same order on LANES configurations at a time,
so that every configuration gets the bits of the scalar kernels: each lane's table rows and
outputs are read and written as vectors and transposed (:func:`analysis.lanes.load_rows`,
:func:`~analysis.lanes.store_rows`), its single values loaded one by one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils, config
from numba.core.errors import TypingError
from numba.extending import intrinsic

from analysis.engines.signals import SIGNALS
from analysis.engines.tables import NODE_WIDTH, coordination_state, hermite_weights, path_point
from analysis.guidance.path_following import path_following_law
from analysis.kernels import kernel
from analysis.lanes import (
    LANES,
    cell_index,
    gather,
    index_splat,
    load_rows,
    mask_splat,
    select,
    splat,
    store_rows,
)

ELL, ELL_DOT, TARGET, P_F, E_R, PSI, XI, CHI, Q_C, R_C, V_C, Q_CMD, R_CMD = (
    SIGNALS.index(k)
    for k in ("ell", "ell_dot", "target", "p_F", "e_R", "Psi", "xi", "chi_I", "q_c", "r_c", "v_c",
              "q_cmd", "r_cmd")
)  # fmt: skip
"""The signal columns written here; v_c holds w1 . t = R_W^F[0, 0] until the coordination half
of the tick replaces it by the speed command (4.2). That half writes the others (xi_dot,
u_coord, v_d, v_cmd), which the vector code leaves at 0."""


@kernel
def follow_rows(T, i, virtual, g, ell, xiv, chi, pos, R, v, sig):  # pragma: no cover - compiled
    """Vehicle i of every configuration b: its signals sig[b, i] from ell, xiv, chi_I (B, n),
    the plant outputs position (B, n, 3), R_W^I (B, n, 3, 3), v (B, n), the tables ``T``
    (:meth:`analysis.engines.tables.FleetTables.arrays`) and the gains ``g``
    (:meth:`analysis.engines.controller.ControllerSetup.gains`): k_ell, k_R, d, rate limit."""
    k_ell, k_R, d, rate = g[0], g[1], g[2], g[7]
    p_d, p_F, F, R_W_F = np.empty(3), np.empty(3), np.empty((3, 3)), np.empty((3, 3))
    for b in range(ell.shape[0]):
        xi = xiv[b, i] if virtual else coordination_state(T, i, ell[b, i])
        k1, k2 = path_point(T, i, ell[b, i], p_d, F)
        for a in range(3):  # p_F = R_F^T (p - p_d), R_W^F = R_F^T R_W^I
            p_F[a] = (F[0, a] * (pos[b, i, 0] - p_d[0]) + F[1, a] * (pos[b, i, 1] - p_d[1])
                      + F[2, a] * (pos[b, i, 2] - p_d[2]))  # fmt: skip
            for c in range(3):
                R_W_F[a, c] = (
                    F[0, a] * R[b, i, 0, c] + F[1, a] * R[b, i, 1, c] + (F[2, a] * R[b, i, 2, c])
                )
        ld, q_c, r_c, e1, e2, psi = path_following_law(p_F, R_W_F, v[b, i], k1, k2, k_ell, k_R, d)
        s = sig[b, i]
        s[ELL], s[ELL_DOT] = ell[b, i], ld
        s[TARGET], s[TARGET + 1], s[TARGET + 2] = p_d[0], p_d[1], p_d[2]
        s[P_F], s[P_F + 1], s[P_F + 2] = p_F[0], p_F[1], p_F[2]
        s[E_R], s[E_R + 1], s[PSI] = e1, e2, psi
        s[XI], s[CHI] = xi, chi[b, i]
        s[Q_C], s[R_C] = q_c, r_c
        s[Q_CMD], s[R_CMD] = min(max(q_c, -rate), rate), min(max(r_c, -rate), rate)
        s[V_C] = R_W_F[0, 0]


def _check(T: Any, arrays) -> None:
    tuple_ = isinstance(T, types.BaseTuple)
    items: list[Any] = [T[k] for k in range(len(T))] if tuple_ else []
    if not (len(items) == 14 and isinstance(items[1], types.Array)
            and items[1].dtype == types.intp
            and all(isinstance(a, types.Array) and a.layout == "C" and a.dtype == types.float64
                    for a in (*(items[k] for k in (0, 2, 7, 8, 9, 12, 13)), *arrays))):  # fmt: skip
        raise TypingError("follow: the tables' tuple and C-contiguous float64 arrays expected")


@intrinsic
def _follow_lanes(typingctx, T, i, virtual, g, ell, xiv, chi, pos, R, v, sig):
    """:func:`follow_rows`, LANES configurations at a time (lanes past the last configuration
    repeat it); ``sig`` rows of len(SIGNALS) values and table nodes of NODE_WIDTH, as the tick
    and :meth:`~analysis.engines.tables.FleetTables.arrays` make them."""
    _check(T, (g, ell, xiv, chi, pos, R, v, sig))
    signature = types.void(T, i, virtual, g, ell, xiv, chi, pos, R, v, sig)

    def codegen(context, builder, signature, args):
        def array(ty, value):
            return context.make_array(ty)(context, builder, value)

        tab = [array(signature.args[0][k], builder.extract_value(args[0], k)) for k in range(14)]
        g_a, ell_a, xiv_a, chi_a, pos_a, R_a, v_a, sig_a = (
            array(signature.args[k], args[k]) for k in range(3, 11)
        )
        intp = context.get_value_type(types.intp)
        i_ = context.cast(builder, args[1], signature.args[1], types.intp)

        def const(k: int) -> ir.Value:
            return ir.Constant(intp, k)

        def shape(a, k: int) -> ir.Value:
            return builder.extract_value(a.shape, k)

        def scalar(a, k) -> ir.Value:
            return builder.load(builder.gep(a.data, [k]))

        def lanes(x: ir.Value):
            return splat(builder, x)

        h, length, t_final = (lanes(scalar(tab[k], i_)) for k in (0, 2, 9))
        last = index_splat(builder, builder.sub(scalar(tab[1], i_), const(2)))
        end0 = lanes(scalar(tab[8], builder.mul(i_, const(2))))
        end1 = lanes(scalar(tab[8], builder.add(builder.mul(i_, const(2)), const(1))))
        nodes, width = tab[12], shape(tab[12], 2)
        node_row = builder.mul(i_, shape(tab[7], 1))  # i N
        k_ell, k_R, d, rate = (lanes(scalar(g_a, const(k))) for k in (0, 1, 2, 7))
        zero = lanes(ir.Constant(ir.DoubleType(), 0.0))
        one = lanes(ir.Constant(ir.DoubleType(), 1.0))
        is_virtual = mask_splat(builder, context.cast(builder, args[2], signature.args[2],
                                                      types.boolean))  # fmt: skip
        B, n, S = shape(ell_a, 0), shape(ell_a, 1), shape(sig_a, 2)
        last_row = builder.sub(B, const(1))

        def lane(x: ir.Value, k: int) -> ir.Value:
            return builder.extract_element(x, ir.Constant(ir.IntType(32), k))

        with cgutils.for_range(builder, builder.sdiv(builder.add(B, const(LANES - 1)),
                                                     const(LANES))) as block:  # fmt: skip
            first = builder.mul(block.index, const(LANES))
            # lanes past the last configuration repeat it: same inputs, the same values stored
            rows = [builder.select(builder.icmp_signed("<", r, last_row), r, last_row)
                    for r in (builder.add(first, const(k)) for k in range(LANES))]  # fmt: skip
            at = [builder.add(builder.mul(r, n), i_) for r in rows]  # element (b, i) of (B, n)
            at3, at9, atS = ([builder.mul(x, k) for x in at] for k in (const(3), const(9), S))

            def get(a, bases=at, offset: int = 0):
                return gather(builder, a.data, bases, offset)

            ell_ = get(ell_a)
            x = ell_ / h  # _cell
            j, j_float = cell_index(x, last)
            s = (x - j_float).clamp(zero, one)
            cell = [builder.add(node_row, lane(j, k)) for k in range(LANES)]  # i N + j
            nodes_j = load_rows(builder, nodes.data, [builder.mul(c, width) for c in cell],
                                2 * NODE_WIDTH)  # the rows of nodes j and j + 1  # fmt: skip
            a0, a1 = nodes_j[:NODE_WIDTH], nodes_j[NODE_WIDTH:]
            c0, c1, c2, c3 = hermite_weights.py_func(s, h)  # path_point
            F = [[c0 * a0[m] + c1 * a0[m + 9] + c2 * a1[m] + c3 * a1[m + 9]
                  for m in range(3 + 3 * a, 6 + 3 * a)] for a in range(3)]  # fmt: skip
            p_d = [c0 * a0[a] + c1 * a0[3 + 3 * a] + c2 * a1[a] + c3 * a1[3 + 3 * a]
                   for a in range(3)]  # fmt: skip
            before, beyond = ell_.less(0.0), ell_.greater(length)
            outside = builder.or_(before, beyond)
            end = select(beyond, length, zero)
            p_d = [select(outside, p + (ell_ - end) * F[a][0], p) for a, p in enumerate(p_d)]
            k1 = select(outside, zero, a0[21] * (1.0 - s) + a1[21] * s)
            k2 = select(outside, zero, a0[22] * (1.0 - s) + a1[22] * s)
            xit, slope = tab[7], tab[13]  # coordination_state (2.13)
            inside = (c0 * get(xit, cell) + c1 * get(slope, cell) + c2 * get(xit, cell, 1)
                      + c3 * get(slope, cell, 1))  # fmt: skip
            eta = select(before, ell_ / end0, select(beyond, t_final + (ell_ - length) / end1,
                                                     inside))  # fmt: skip
            xi = select(is_virtual, get(xiv_a), eta)
            p = load_rows(builder, pos_a.data, at3, 3)
            RW9 = load_rows(builder, R_a.data, at9, 9)
            RW = [RW9[3 * a : 3 * a + 3] for a in range(3)]
            p_F = np.empty(3, dtype=object)
            R_W_F = np.empty((3, 3), dtype=object)
            for a in range(3):
                p_F[a] = (F[0][a] * (p[0] - p_d[0]) + F[1][a] * (p[1] - p_d[1])
                          + F[2][a] * (p[2] - p_d[2]))  # fmt: skip
                for c in range(3):
                    R_W_F[a, c] = F[0][a] * RW[0][c] + F[1][a] * RW[1][c] + F[2][a] * RW[2][c]
            ld, q_c, r_c, e1, e2, psi = path_following_law.py_func(p_F, R_W_F, get(v_a), k1, k2,
                                                                   k_ell, k_R, d)  # fmt: skip
            row = [zero] * len(SIGNALS)  # xi_dot, u_coord, v_d, v_cmd: the coordination half's
            for col, value in ((ELL, ell_), (ELL_DOT, ld), (TARGET, p_d[0]),
                               (TARGET + 1, p_d[1]), (TARGET + 2, p_d[2]), (P_F, p_F[0]),
                               (P_F + 1, p_F[1]), (P_F + 2, p_F[2]), (E_R, e1), (E_R + 1, e2),
                               (PSI, psi), (XI, xi), (CHI, get(chi_a)), (Q_C, q_c), (R_C, r_c),
                               (Q_CMD, q_c.clamp(-rate, rate)), (R_CMD, r_c.clamp(-rate, rate)),
                               (V_C, R_W_F[0, 0])):  # fmt: skip
                row[col] = value
            store_rows(builder, sig_a.data, atS, row)
        return context.get_dummy_value()

    return signature, codegen


follow = follow_rows if config.DISABLE_JIT else _follow_lanes  # type: ignore[attr-defined]
"""The compiled vector code, or the scalar kernels where numba is disabled."""

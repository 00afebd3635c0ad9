"""The compiled clearance kernel of the certified check: per configuration and per checked pair,
sphere lower / upper bounds on the pair's distance and the linear coefficient of the motion bound.

It runs the broadphase's compiled forward kinematics, sphere placement and primitive signed
distances (:mod:`manipplan.collision._kernels`: the one sphere model), so the certified check
and the broadphase see the same geometry. numba compiles it on first use (cached on disk).
"""

from __future__ import annotations

import math

import numpy as np

# the compiled helpers of the sphere broadphase, bound on first use (keeps import light)
_fk = _place = _obstacle_sd = None
_KERNEL = None


def _clearance_batch(Q, parents, jplace, jtype, jaxis, jq, b_joint, b_local, b_r, s_b0, s_b1,  # noqa: ANN001, ANN201, PLR0913
                     otype, oinv, oparam, p_a, p_b, p_world, gj, anc, w_a, w_b, row_w, out_lb, out_ub, out_A):
    """Per row of Q and per pair: lower and upper bounds on the pair's distance from the spheres
    (each sphere contains part of its body: distance minus / plus the radius) and the linear
    coefficient ``A`` of the motion bound from the current axis distances, with the weights
    ``w_a[row_w[m]], w_b[row_w[m]]`` (G, P, dof) of row m's curve (compiled by numba)."""
    M = Q.shape[0]
    P = p_a.shape[0]
    ns = s_b0.shape[0]
    dof = gj.shape[0]
    oMi = np.empty((parents.shape[0], 4, 4))
    Ms = np.empty((4, 4))
    Ls = np.empty((4, 4))
    bc = np.empty((b_joint.shape[0], 3))
    R = np.zeros((ns, dof))
    for m in range(M):
        g = row_w[m]
        _fk(Q[m], parents, jplace, jtype, jaxis, jq, oMi, Ms, Ls)
        _place(oMi, b_joint, b_local, bc)
        # distance bound of each body's points from each ancestor joint axis, now
        for i in range(dof):
            j = gj[i]
            if jtype[j] != 1:
                for s in range(ns):
                    R[s, i] = 1.0 if anc[s, i] else 0.0
                continue
            ax = oMi[j, 0, 0] * jaxis[j, 0] + oMi[j, 0, 1] * jaxis[j, 1] + oMi[j, 0, 2] * jaxis[j, 2]
            ay = oMi[j, 1, 0] * jaxis[j, 0] + oMi[j, 1, 1] * jaxis[j, 1] + oMi[j, 1, 2] * jaxis[j, 2]
            az = oMi[j, 2, 0] * jaxis[j, 0] + oMi[j, 2, 1] * jaxis[j, 1] + oMi[j, 2, 2] * jaxis[j, 2]
            ox, oy, oz = oMi[j, 0, 3], oMi[j, 1, 3], oMi[j, 2, 3]
            for s in range(ns):
                if not anc[s, i]:
                    R[s, i] = 0.0
                    continue
                best = 0.0
                for b in range(s_b0[s], s_b1[s]):
                    vx = bc[b, 0] - ox
                    vy = bc[b, 1] - oy
                    vz = bc[b, 2] - oz
                    t = vx * ax + vy * ay + vz * az
                    px = vx - t * ax
                    py = vy - t * ay
                    pz = vz - t * az
                    dd = math.sqrt(px * px + py * py + pz * pz) + b_r[b]
                    if dd > best:
                        best = dd
                R[s, i] = best * (1.0 + 1e-9) + 1e-9
        for p in range(P):
            sa = p_a[p]
            lb = np.inf
            ub = np.inf
            acc = 0.0
            if p_world[p]:
                k = p_b[p]
                for b in range(s_b0[sa], s_b1[sa]):
                    v = _obstacle_sd(bc[b, 0], bc[b, 1], bc[b, 2], k, otype, oinv, oparam)
                    if v - b_r[b] < lb:
                        lb = v - b_r[b]
                    if max(v, 0.0) + b_r[b] < ub:
                        ub = max(v, 0.0) + b_r[b]
                for i in range(dof):
                    acc += w_a[g, p, i] * R[sa, i]
            else:
                sb = p_b[p]
                for b in range(s_b0[sa], s_b1[sa]):
                    for c in range(s_b0[sb], s_b1[sb]):
                        dx = bc[b, 0] - bc[c, 0]
                        dy = bc[b, 1] - bc[c, 1]
                        dz = bc[b, 2] - bc[c, 2]
                        v = math.sqrt(dx * dx + dy * dy + dz * dz)
                        if v - b_r[b] - b_r[c] < lb:
                            lb = v - b_r[b] - b_r[c]
                        if v + b_r[b] + b_r[c] < ub:
                            ub = v + b_r[b] + b_r[c]
                for i in range(dof):
                    acc += w_a[g, p, i] * R[sa, i] + w_b[g, p, i] * R[sb, i]
            out_lb[m, p] = lb - 1e-7
            out_ub[m, p] = ub + 1e-7
            out_A[m, p] = acc


def kernel():  # noqa: ANN202
    """The compiled :func:`_clearance_batch` (numba; cached on disk like the broadphase)."""
    global _KERNEL, _fk, _place, _obstacle_sd
    if _KERNEL is None:
        from ..._numba import njit
        from .. import _kernels

        _fk, _place, _obstacle_sd = _kernels._fk, _kernels._place, _kernels._obstacle_sd
        _KERNEL = njit(cache=True)(_clearance_batch)
    return _KERNEL

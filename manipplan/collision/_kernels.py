"""Numba kernels of the sphere broadphase (see :mod:`manipplan.collision.broadphase`).

Only plain arrays go in and out. ``flag_states`` computes, for each configuration, the list of
collision pairs that the conservative sphere test cannot clear; everything it clears is
certainly free under coal (the spheres contain every triangle of the link meshes, obstacles
are tested as solids, padding and a small epsilon are added).
"""

from __future__ import annotations

import math

import numpy as np

from manipplan._numba import njit

JT_FIXED, JT_REVOLUTE, JT_PRISMATIC = 0, 1, 2
OB_BOX, OB_SPHERE, OB_CYLINDER, OB_CAPSULE = 0, 1, 2, 3
EPS = 1e-7  # [m] safety margin against round-off


@njit(cache=True)
def _fk(q, parents, jplace, jtype, jaxis, jq, oMi, M, L):
    """oMi[j] = oMi[parent] @ jplace[j] @ motion_j(q[jq[j]]) for j >= 1 (oMi[0] = I).
    M and L are (4, 4) scratch buffers."""
    nj = parents.shape[0]
    for a in range(4):
        for b in range(4):
            oMi[0, a, b] = 1.0 if a == b else 0.0
    for j in range(1, nj):
        t = jtype[j]
        p = parents[j]
        if t == JT_FIXED:  # oMi[j] = oMi[p] @ jplace[j]
            for a in range(3):
                for b in range(4):
                    acc = 0.0
                    for k in range(4):
                        acc += oMi[p, a, k] * jplace[j, k, b]
                    oMi[j, a, b] = acc
            oMi[j, 3, 0] = 0.0
            oMi[j, 3, 1] = 0.0
            oMi[j, 3, 2] = 0.0
            oMi[j, 3, 3] = 1.0
            continue
        for a in range(4):
            for b in range(4):
                M[a, b] = 1.0 if a == b else 0.0
        if t == JT_REVOLUTE:
            th = q[jq[j]]
            x, y, z = jaxis[j, 0], jaxis[j, 1], jaxis[j, 2]
            c, s = math.cos(th), math.sin(th)
            C = 1.0 - c
            M[0, 0] = c + x * x * C
            M[0, 1] = x * y * C - z * s
            M[0, 2] = x * z * C + y * s
            M[1, 0] = y * x * C + z * s
            M[1, 1] = c + y * y * C
            M[1, 2] = y * z * C - x * s
            M[2, 0] = z * x * C - y * s
            M[2, 1] = z * y * C + x * s
            M[2, 2] = c + z * z * C
        elif t == JT_PRISMATIC:
            d = q[jq[j]]
            M[0, 3] = jaxis[j, 0] * d
            M[1, 3] = jaxis[j, 1] * d
            M[2, 3] = jaxis[j, 2] * d
        for a in range(3):
            for b in range(4):
                acc = 0.0
                for k in range(4):
                    acc += jplace[j, a, k] * M[k, b]
                L[a, b] = acc
        L[3, 0] = 0.0
        L[3, 1] = 0.0
        L[3, 2] = 0.0
        L[3, 3] = 1.0
        for a in range(3):
            for b in range(4):
                acc = 0.0
                for k in range(4):
                    acc += oMi[p, a, k] * L[k, b]
                oMi[j, a, b] = acc
        oMi[j, 3, 0] = 0.0
        oMi[j, 3, 1] = 0.0
        oMi[j, 3, 2] = 0.0
        oMi[j, 3, 3] = 1.0


@njit(cache=True)
def _place(oMi, joint, local, out):
    for i in range(joint.shape[0]):
        j = joint[i]
        x, y, z = local[i, 0], local[i, 1], local[i, 2]
        for a in range(3):
            out[i, a] = oMi[j, a, 0] * x + oMi[j, a, 1] * y + oMi[j, a, 2] * z + oMi[j, a, 3]


@njit(cache=True, inline="always")
def _primitive_sd_grad(t, x, y, z, p0, p1, p2):
    """Signed distance (<= 0 inside) of the point (x, y, z), in a primitive's own frame, to the
    solid primitive of type ``t`` with parameters ``p0, p1, p2`` (box: half extents; sphere:
    radius; cylinder / capsule: radius, half length along z), and its unit gradient there
    (one-sided on the medial set inside a box: the first axis of largest depth). The one
    primitive SDF of the package: the broadphase, the certified bounds and the control points
    of CHOMP and the potential field all evaluate it."""
    gx, gy, gz = 0.0, 0.0, 1.0
    if t == OB_BOX:
        sx = -1.0 if x < 0 else 1.0
        sy = -1.0 if y < 0 else 1.0
        sz = -1.0 if z < 0 else 1.0
        qx, qy, qz = abs(x) - p0, abs(y) - p1, abs(z) - p2
        ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
        no = math.sqrt(ox * ox + oy * oy + oz * oz)
        if no > 0.0:
            return no, sx * ox / no, sy * oy / no, sz * oz / no
        if qx >= qy and qx >= qz:
            return qx, sx, 0.0, 0.0
        if qy >= qz:
            return qy, 0.0, sy, 0.0
        return qz, 0.0, 0.0, sz
    if t == OB_SPHERE:
        nn = math.sqrt(x * x + y * y + z * z)
        if nn > 0.0:
            gx, gy, gz = x / nn, y / nn, z / nn
        return nn - p0, gx, gy, gz
    if t == OB_CYLINDER:
        rxy = math.sqrt(x * x + y * y)
        urx, ury = (x / rxy, y / rxy) if rxy > 0.0 else (1.0, 0.0)
        uz = -1.0 if z < 0 else 1.0
        dr = rxy - p0
        dz = abs(z) - p1
        a, b = max(dr, 0.0), max(dz, 0.0)
        nn = math.sqrt(a * a + b * b)
        if nn > 0.0:
            return nn, a * urx / nn, a * ury / nn, b * uz / nn
        if dr > dz:
            return dr, urx, ury, 0.0
        return dz, 0.0, 0.0, uz
    # capsule along z
    zc = min(max(z, -p1), p1)
    vz = z - zc
    nn = math.sqrt(x * x + y * y + vz * vz)
    if nn > 0.0:
        return nn - p0, x / nn, y / nn, vz / nn
    return nn - p0, 1.0, 0.0, 0.0


@njit(cache=True, inline="always")
def _obstacle_sd_grad(px, py, pz, k, otype, oinv, oparam):
    """Signed distance from a world point to solid obstacle k (<= 0 inside; ``oinv[k]``: world to
    obstacle frame) and its unit gradient in the world frame."""
    x = oinv[k, 0, 0] * px + oinv[k, 0, 1] * py + oinv[k, 0, 2] * pz + oinv[k, 0, 3]
    y = oinv[k, 1, 0] * px + oinv[k, 1, 1] * py + oinv[k, 1, 2] * pz + oinv[k, 1, 3]
    z = oinv[k, 2, 0] * px + oinv[k, 2, 1] * py + oinv[k, 2, 2] * pz + oinv[k, 2, 3]
    sd, gx, gy, gz = _primitive_sd_grad(otype[k], x, y, z, oparam[k, 0], oparam[k, 1], oparam[k, 2])
    # world gradient: R^T g, with R = oinv[k, :3, :3] (world to obstacle)
    wx = oinv[k, 0, 0] * gx + oinv[k, 1, 0] * gy + oinv[k, 2, 0] * gz
    wy = oinv[k, 0, 1] * gx + oinv[k, 1, 1] * gy + oinv[k, 2, 1] * gz
    wz = oinv[k, 0, 2] * gx + oinv[k, 1, 2] * gy + oinv[k, 2, 2] * gz
    return sd, wx, wy, wz


@njit(cache=True, inline="always")
def _obstacle_sd(px, py, pz, k, otype, oinv, oparam):
    """Signed distance from a world point to solid obstacle k (<= 0 inside)."""
    x = oinv[k, 0, 0] * px + oinv[k, 0, 1] * py + oinv[k, 0, 2] * pz + oinv[k, 0, 3]
    y = oinv[k, 1, 0] * px + oinv[k, 1, 1] * py + oinv[k, 1, 2] * pz + oinv[k, 1, 3]
    z = oinv[k, 2, 0] * px + oinv[k, 2, 1] * py + oinv[k, 2, 2] * pz + oinv[k, 2, 3]
    return _primitive_sd_grad(otype[k], x, y, z, oparam[k, 0], oparam[k, 1], oparam[k, 2])[0]


@njit(cache=True)
def _state_flags(q, parents, jplace, jtype, jaxis, jq,
                 g_joint, g_local, g_r, b_joint, b_local, b_r, g_b0, g_b1,
                 otype, oinv, oparam,
                 wp_g, wp_k, wp_pad, sp_a, sp_b,
                 g_grp, r_joint, r_local, r_r, gpad,
                 oMi, M, L, gc, bc, rc, rclear, out_pairs):
    """Flag the pairs the spheres cannot clear at q. Returns how many (ids in out_pairs):
    world pair i -> id i, self pair i -> id len(wp_g) + i."""
    _fk(q, parents, jplace, jtype, jaxis, jq, oMi, M, L)
    _place(oMi, g_joint, g_local, gc)
    _place(oMi, b_joint, b_local, bc)
    # rigid groups (everything moving with one group joint) vs obstacles, first
    _place(oMi, r_joint, r_local, rc)
    for r in range(r_joint.shape[0]):
        for k in range(otype.shape[0]):
            rclear[r, k] = _obstacle_sd(rc[r, 0], rc[r, 1], rc[r, 2], k, otype, oinv, oparam) - r_r[r] > gpad + EPS
    n = 0
    nw = wp_g.shape[0]
    for i in range(nw):
        g = wp_g[i]
        k = wp_k[i]
        if rclear[g_grp[g], k]:
            continue
        m = wp_pad[i] + EPS
        if _obstacle_sd(gc[g, 0], gc[g, 1], gc[g, 2], k, otype, oinv, oparam) - g_r[g] > m:
            continue
        for b in range(g_b0[g], g_b1[g]):
            if _obstacle_sd(bc[b, 0], bc[b, 1], bc[b, 2], k, otype, oinv, oparam) - b_r[b] <= m:
                out_pairs[n] = i
                n += 1
                break
    for i in range(sp_a.shape[0]):
        a = sp_a[i]
        c = sp_b[i]
        dx = gc[a, 0] - gc[c, 0]
        dy = gc[a, 1] - gc[c, 1]
        dz = gc[a, 2] - gc[c, 2]
        rr = g_r[a] + g_r[c] + EPS
        if dx * dx + dy * dy + dz * dz > rr * rr:
            continue
        hit = False
        for ba in range(g_b0[a], g_b1[a]):
            if hit:
                break
            # a ball missing c's bounding sphere misses every ball of c (they lie inside it)
            dx = bc[ba, 0] - gc[c, 0]
            dy = bc[ba, 1] - gc[c, 1]
            dz = bc[ba, 2] - gc[c, 2]
            rr = b_r[ba] + g_r[c] + EPS
            if dx * dx + dy * dy + dz * dz > rr * rr:
                continue
            for bb in range(g_b0[c], g_b1[c]):
                dx = bc[ba, 0] - bc[bb, 0]
                dy = bc[ba, 1] - bc[bb, 1]
                dz = bc[ba, 2] - bc[bb, 2]
                rr = b_r[ba] + b_r[bb] + EPS
                if dx * dx + dy * dy + dz * dz <= rr * rr:
                    hit = True
                    break
        if hit:
            out_pairs[n] = nw + i
            n += 1
    return n


@njit(cache=True)
def _scratch(parents, g_joint, b_joint, r_joint, otype):
    """Work buffers of _state_flags: joint placements, FK temporaries, sphere centres, and the
    rigid-group-vs-obstacle table."""
    return (np.empty((parents.shape[0], 4, 4)), np.empty((4, 4)), np.empty((4, 4)),
            np.empty((g_joint.shape[0], 3)), np.empty((b_joint.shape[0], 3)),
            np.empty((r_joint.shape[0], 3)), np.empty((r_joint.shape[0], otype.shape[0]), dtype=np.bool_))


@njit(cache=True)
def flag_states(Q, parents, jplace, jtype, jaxis, jq,
                g_joint, g_local, g_r, b_joint, b_local, b_r, g_b0, g_b1,
                otype, oinv, oparam, wp_g, wp_k, wp_pad, sp_a, sp_b,
                g_grp, r_joint, r_local, r_r, gpad):
    """For each row of Q: (count, pair ids) of the pairs needing the exact narrowphase."""
    M = Q.shape[0]
    npairs = wp_g.shape[0] + sp_a.shape[0]
    counts = np.zeros(M, dtype=np.int64)
    pairs = np.empty((M, max(npairs, 1)), dtype=np.int64)
    oMi, Ms, Ls, gc, bc, rc, rclear = _scratch(parents, g_joint, b_joint, r_joint, otype)
    for m in range(M):
        counts[m] = _state_flags(Q[m], parents, jplace, jtype, jaxis, jq,
                                 g_joint, g_local, g_r, b_joint, b_local, b_r, g_b0, g_b1,
                                 otype, oinv, oparam, wp_g, wp_k, wp_pad, sp_a, sp_b,
                                 g_grp, r_joint, r_local, r_r, gpad,
                                 oMi, Ms, Ls, gc, bc, rc, rclear, pairs[m])
    return counts, pairs


@njit(cache=True)
def fk_all(q, parents, jplace, jtype, jaxis, jq):
    """All joint placements (for testing the kernel FK against Pinocchio)."""
    oMi = np.empty((parents.shape[0], 4, 4))
    _fk(q, parents, jplace, jtype, jaxis, jq, oMi, np.empty((4, 4)), np.empty((4, 4)))
    return oMi


@njit(cache=True)
def segment_first_flag(a, d, n, order, start, parents, jplace, jtype, jaxis, jq,
                       g_joint, g_local, g_r, b_joint, b_local, b_r, g_b0, g_b1,
                       otype, oinv, oparam, wp_g, wp_k, wp_pad, sp_a, sp_b,
                       g_grp, r_joint, r_local, r_r, gpad, out_pairs):
    """Walk the states a + d * order[i] / n for i >= start; stop at the first state the
    spheres cannot clear. Returns (i, count) with its flagged pair ids in out_pairs, or
    (len(order), 0) when every remaining state is cleared."""
    q = np.empty(a.shape[0])
    oMi, Ms, Ls, gc, bc, rc, rclear = _scratch(parents, g_joint, b_joint, r_joint, otype)
    for i in range(start, order.shape[0]):
        s = order[i] / n
        for k in range(a.shape[0]):
            q[k] = a[k] + d[k] * s
        c = _state_flags(q, parents, jplace, jtype, jaxis, jq,
                         g_joint, g_local, g_r, b_joint, b_local, b_r, g_b0, g_b1,
                         otype, oinv, oparam, wp_g, wp_k, wp_pad, sp_a, sp_b,
                         g_grp, r_joint, r_local, r_r, gpad,
                         oMi, Ms, Ls, gc, bc, rc, rclear, out_pairs)
        if c > 0:
            return i, c
    return order.shape[0], 0


@njit(cache=True, inline="always")
def _frame_axis(oMi, j, frame_rot, axis, r):
    """Component r of a frame's axis in the world: (R_joint j @ frame_rot @ axis)[r]."""
    acc = 0.0
    for c in range(3):
        rr = 0.0
        for k in range(3):
            rr += oMi[j, r, k] * frame_rot[k, c]
        acc += rr * axis[c]
    return acc


@njit(cache=True)
def axis_eval(q, parents, jplace, jtype, jaxis, jq, frame_joint, frame_rot, axis, basis, gj, anc,
              oMi, out_a, out_f, out_J, want_j):
    """A frame's axis in the world, its projections on ``basis`` and their Jacobian.

    ``out_a`` = R_world_frame(q) @ axis, with R from the kernel FK (``frame_joint``'s placement
    times the frame's constant rotation ``frame_rot``); ``out_f`` = basis @ out_a; if ``want_j``,
    ``out_J[:, i]`` = basis @ (ω_i × out_a), ω_i the world axis of group joint i when it moves the
    frame (``anc[i]``, revolute), else 0. ``oMi`` is an (njoints, 4, 4) scratch buffer."""
    M = np.empty((4, 4))
    L = np.empty((4, 4))
    _fk(q, parents, jplace, jtype, jaxis, jq, oMi, M, L)
    for r in range(3):
        out_a[r] = _frame_axis(oMi, frame_joint, frame_rot, axis, r)
    for m in range(basis.shape[0]):
        out_f[m] = basis[m, 0] * out_a[0] + basis[m, 1] * out_a[1] + basis[m, 2] * out_a[2]
    if not want_j:
        return
    for i in range(gj.shape[0]):
        g = gj[i]
        if not anc[i] or jtype[g] != JT_REVOLUTE:
            for m in range(basis.shape[0]):
                out_J[m, i] = 0.0
            continue
        wx = oMi[g, 0, 0] * jaxis[g, 0] + oMi[g, 0, 1] * jaxis[g, 1] + oMi[g, 0, 2] * jaxis[g, 2]
        wy = oMi[g, 1, 0] * jaxis[g, 0] + oMi[g, 1, 1] * jaxis[g, 1] + oMi[g, 1, 2] * jaxis[g, 2]
        wz = oMi[g, 2, 0] * jaxis[g, 0] + oMi[g, 2, 1] * jaxis[g, 1] + oMi[g, 2, 2] * jaxis[g, 2]
        cx = wy * out_a[2] - wz * out_a[1]
        cy = wz * out_a[0] - wx * out_a[2]
        cz = wx * out_a[1] - wy * out_a[0]
        for m in range(basis.shape[0]):
            out_J[m, i] = basis[m, 0] * cx + basis[m, 1] * cy + basis[m, 2] * cz


@njit(cache=True)
def axis_angles(Q, parents, jplace, jtype, jaxis, jq, frame_joint, frame_rot, axis, direction):
    """Angle [rad] between a frame's axis (in the world) and ``direction``, per row of Q."""
    n = Q.shape[0]
    out = np.empty(n)
    oMi = np.empty((parents.shape[0], 4, 4))
    M = np.empty((4, 4))
    L = np.empty((4, 4))
    for m in range(n):
        _fk(Q[m], parents, jplace, jtype, jaxis, jq, oMi, M, L)
        c = 0.0
        for r in range(3):
            c += _frame_axis(oMi, frame_joint, frame_rot, axis, r) * direction[r]
        out[m] = math.acos(min(1.0, max(-1.0, c)))
    return out


@njit(cache=True)
def axis_project(x, parents, jplace, jtype, jaxis, jq, frame_joint, frame_rot, axis, basis, gj, anc,
                 oMi, a, f, J, tol, max_iter):
    """Newton projection of ``x`` (in place) onto ``basis @ axis_world(x) = 0`` as OMPL's
    ``Constraint::project`` does it (x -= J⁺ f until |f| <= tol, at most ``max_iter`` steps), with the
    minimum-norm step J^T (J J^T)^-1 f of a 2-row Jacobian. True iff it converged."""
    m = basis.shape[0]
    axis_eval(x, parents, jplace, jtype, jaxis, jq, frame_joint, frame_rot, axis, basis, gj, anc,
              oMi, a, f, J, False)
    it = 0
    tol2 = tol * tol
    while True:
        nrm = 0.0
        for r in range(m):
            nrm += f[r] * f[r]
        if nrm <= tol2:
            return True
        if it >= max_iter:
            return False
        it += 1
        axis_eval(x, parents, jplace, jtype, jaxis, jq, frame_joint, frame_rot, axis, basis, gj, anc,
                  oMi, a, f, J, True)
        # A = J J^T (2x2), y = A^-1 f
        a00 = 0.0
        a01 = 0.0
        a11 = 0.0
        for i in range(J.shape[1]):
            a00 += J[0, i] * J[0, i]
            a01 += J[0, i] * J[1, i]
            a11 += J[1, i] * J[1, i]
        det = a00 * a11 - a01 * a01
        if not det > 1e-18 * max(1.0, a00 * a11):
            return False
        y0 = (a11 * f[0] - a01 * f[1]) / det
        y1 = (a00 * f[1] - a01 * f[0]) / det
        for i in range(J.shape[1]):
            x[i] -= J[0, i] * y0 + J[1, i] * y1
        axis_eval(x, parents, jplace, jtype, jaxis, jq, frame_joint, frame_rot, axis, basis, gj, anc,
                  oMi, a, f, J, False)


@njit(cache=True)
def flag_one(q, parents, jplace, jtype, jaxis, jq,
             g_joint, g_local, g_r, b_joint, b_local, b_r, g_b0, g_b1,
             otype, oinv, oparam, wp_g, wp_k, wp_pad, sp_a, sp_b,
             g_grp, r_joint, r_local, r_r, gpad, out_pairs):
    """:func:`flag_states` for one configuration, flagged pair ids written to ``out_pairs``:
    returns their count (no arrays allocated or returned: the single-state query's fast path)."""
    oMi, Ms, Ls, gc, bc, rc, rclear = _scratch(parents, g_joint, b_joint, r_joint, otype)
    return _state_flags(q, parents, jplace, jtype, jaxis, jq,
                        g_joint, g_local, g_r, b_joint, b_local, b_r, g_b0, g_b1,
                        otype, oinv, oparam, wp_g, wp_k, wp_pad, sp_a, sp_b,
                        g_grp, r_joint, r_local, r_r, gpad,
                        oMi, Ms, Ls, gc, bc, rc, rclear, out_pairs)



# --------------------------------------------------------------------------- batch entry points
# (the control points of CHOMP and the potential field: planning/control_points.py)
@njit(cache=True)
def fk_batch(Q, parents, jplace, jtype, jaxis, jq):
    """World placements (N, njoints, 4, 4) of every joint at each row of Q: the kernel FK above."""
    n = Q.shape[0]
    oMi = np.empty((n, parents.shape[0], 4, 4))
    M = np.empty((4, 4))
    L = np.empty((4, 4))
    for m in range(n):
        _fk(Q[m], parents, jplace, jtype, jaxis, jq, oMi[m], M, L)
    return oMi


@njit(cache=True)
def primitive_sdf_batch(t, prm, X, out_d, out_g):
    """:func:`_primitive_sd_grad` of each row of X (N, 3), in the primitive's frame, with the
    parameters ``prm[i]`` (N, 3)."""
    for i in range(X.shape[0]):
        sd, gx, gy, gz = _primitive_sd_grad(t, X[i, 0], X[i, 1], X[i, 2], prm[i, 0], prm[i, 1], prm[i, 2])
        out_d[i] = sd
        out_g[i, 0] = gx
        out_g[i, 1] = gy
        out_g[i, 2] = gz


@njit(cache=True, nogil=True)
def sphere_clearance(C, pb, pk, otype, oinv, oparam, radius, pad, d, g, near):
    """For sphere centres C (N, B, 3) and (sphere ``pb[p]``, obstacle ``pk[p]``) pairs: the smallest
    clearance of each sphere (surface to obstacle, minus ``pad``) into d (N, B) (pre-filled with
    inf), its world gradient w.r.t. the centre into g (N, B, 3), the obstacle into near (N, B)."""
    for n in range(C.shape[0]):
        for p in range(pb.shape[0]):
            b = pb[p]
            k = pk[p]
            sd, gx, gy, gz = _obstacle_sd_grad(C[n, b, 0], C[n, b, 1], C[n, b, 2], k, otype, oinv, oparam)
            sd = sd - radius[b] - pad
            if sd < d[n, b]:
                d[n, b] = sd
                near[n, b] = k
                g[n, b, 0] = gx
                g[n, b, 1] = gy
                g[n, b, 2] = gz

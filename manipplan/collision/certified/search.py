"""The certification search: breadth-first bisection of the curve parameter, one search for a
whole batch of curves (a straight segment is a batch of one; a timed trajectory, every cubic
piece of its spline; a path, every segment).

Each open interval [u, v] of a curve is evaluated at its midpoint m: a pair whose clearance
``e`` exceeds the motion bound over the half-width is certified on the whole interval; the
others keep what they certified, ``[m − σ, m + σ]`` (:func:`safe_radius`), and the rest is split.
Where the sphere bounds cannot decide, coal's distance of that one pair is asked. A clearance
≤ the touch tolerance refuses the curve with that configuration; so does running out of the
configuration budget (per curve).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..._pending import Pending

if TYPE_CHECKING:
    from .validator import CertifiedValidator


def _max_abs_quadratic(a: np.ndarray, b: np.ndarray, c: np.ndarray, h: float | np.ndarray) -> np.ndarray:
    """max over u ∈ [0, h] of |a u² + b u + c|, per component (exact: ends and the vertex)."""
    f0 = np.abs(c)
    fh = np.abs((a * h + b) * h + c)
    best = np.maximum(f0, fh)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.where(a != 0.0, -b / (2.0 * a), -1.0)
    inside = (uv > 0.0) & (uv < h)
    fv = np.abs((a * uv + b) * uv + c)
    return np.where(inside, np.maximum(best, fv), best)


def safe_radius(e: np.ndarray, L: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Largest |Δs| over which clearance e certainly stays positive: the better of the constant
    bound L|Δs| and the local bound A|Δs| + B Δs²/2 (-inf where e <= 0)."""
    ep = np.maximum(e, 0.0)
    s1 = np.divide(ep, L, out=np.full_like(e, np.inf), where=L > 0)
    den = A + np.sqrt(A * A + 2.0 * B * ep)
    s2 = np.divide(2.0 * ep, den, out=np.full_like(e, np.inf), where=den > 0)
    s = np.maximum(s1, s2)
    s[e <= 0] = -np.inf
    return s


def _keep_nodes(keep: np.ndarray, U: np.ndarray, V: np.ndarray, G: np.ndarray, ent_node: np.ndarray,
                ent_pair: np.ndarray) -> tuple[np.ndarray, ...]:
    """The search's intervals and entries restricted to the intervals ``keep`` (renumbered)."""
    new_id = np.cumsum(keep) - 1
    ke = keep[ent_node]
    return U[keep], V[keep], G[keep], new_id[ent_node[ke]], ent_pair[ke]


class _Search:
    """State of one breadth-first search over the curves of a cubic spline (see :func:`certify`).

    Intervals (nodes) ``U, V`` of curve ``G``; entries ``(ent_node, ent_pair)``, sorted by node,
    are the pairs still to certify on each node. Nodes stay sorted by curve."""

    def __init__(self, v: CertifiedValidator, curve: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 live: np.ndarray, absd: np.ndarray) -> None:
        t = v.tables
        self.v, self.curve = v, curve
        K = len(absd)
        P = len(t.pa)
        self.K, self.P, self.tol, self.budget = K, P, v.touch_tolerance, v.max_configs
        self.L = absd @ t.Wmax.T  # (K, P): the constant bound's coefficient of each curve and pair
        self.Bq = np.einsum("pij,ki,kj->kp", t.Qm, absd, absd)  # (K, P): the quadratic term
        self.w_a = np.ascontiguousarray(t.mask_a[None] * absd[:, None, :])
        self.w_b = np.ascontiguousarray(t.mask_b[None] * absd[:, None, :])
        v.n_segments += len(live)
        self.failed: dict[int, tuple] = {}
        self.dead = np.zeros(K, dtype=bool)
        self.n_dead, self.n_live = 0, len(live)
        self.worst_min = math.inf  # smallest clearance bound met (curves still alive)
        self.n_eval = 0
        # per curve (K > 1; one curve: n_eval, worst_min): configurations evaluated, smallest bound met
        self.n_piece = np.zeros(K, dtype=np.int64) if K > 1 else None
        self.piece_min = np.full(K, math.inf) if K > 1 else None
        # least clear configuration found by an exact query, per curve: (clearance, q, pair)
        self.worst: dict[int, tuple[float, np.ndarray, int]] = {}
        self._entry_terms: tuple[np.ndarray, ...] = ()  # (L, A, B, half-width) per entry of the level
        n = len(live)
        self.U, self.V, self.G = np.zeros(n), np.ones(n), np.asarray(live, dtype=np.int64)
        if n == 1:
            self.ent_node, self.ent_pair = np.zeros(P, dtype=np.int64), np.arange(P, dtype=np.int64)
        else:
            self.ent_node = np.repeat(np.arange(n, dtype=np.int64), P)
            self.ent_pair = np.tile(np.arange(P, dtype=np.int64), n)

    def _refuse(self, g: int, q: np.ndarray, info: dict) -> None:
        self.failed[g] = (self.v.robot.wrap(q), info)
        self.dead[g] = True
        self.n_dead += 1

    def _over_budget(self) -> None:
        """Refuse the curves whose next level would exceed the configuration budget; drop them."""
        if self.n_piece is None or self.piece_min is None:  # one curve
            if self.n_eval + len(self.G) <= self.budget:
                return
            over = np.zeros(1, dtype=np.int64)
            piece_min = np.array([self.worst_min])
        else:
            cnt = np.bincount(self.G, minlength=self.K)
            over = np.flatnonzero((cnt > 0) & (self.n_piece + cnt > self.budget))
            self.n_piece += cnt
            piece_min = self.piece_min
        for g in over:
            e_w, q, pair = self.worst.get(int(g), (math.inf, None, -1))
            if q is None:
                first = int(np.flatnonzero(self.G == g)[0])
                q = self.curve(np.array([0.5 * (self.U[first] + self.V[first])]), np.array([g]))[0]
            self._refuse(int(g), q, {"reason": f"not certified within {self.budget} configurations",
                                     "pair": int(pair), "min_clearance": float(min(piece_min[g], e_w))})
        if len(over):
            self._drop_dead()

    def _drop_dead(self) -> None:
        self.U, self.V, self.G, self.ent_node, self.ent_pair = _keep_nodes(
            ~self.dead[self.G], self.U, self.V, self.G, self.ent_node, self.ent_pair)

    def _touching(self, ub: np.ndarray, e: np.ndarray, eg: np.ndarray, mids: np.ndarray, Q: np.ndarray) -> None:
        """Refuse the curves where the spheres alone prove contact (a point of each body is within
        the touch tolerance): the first such entry of each curve."""
        for k in np.flatnonzero(ub <= self.tol):
            g = int(eg[k])
            if self.dead[g]:
                continue
            node, pair = int(self.ent_node[k]), int(self.ent_pair[k])
            self._refuse(g, Q[node], {"reason": "collision or contact", "pair": pair, "clearance": float(ub[k]),
                                      "s": float(mids[node]), "min_clearance": float(e[k])})

    def _exact(self, fi: np.ndarray, e: np.ndarray, Q: np.ndarray, mids: np.ndarray) -> None:
        """Raise the clearances ``e[fi]`` to coal's distances (node by node: hulls, the meshes
        where the hull's bound does not already pass the entry); refuse the curves where one is
        within the touch tolerance."""
        v, G, ent_pair, tol = self.v, self.G, self.ent_pair, self.tol
        fn = self.ent_node[fi]
        starts = np.flatnonzero(np.r_[True, fn[1:] != fn[:-1]])
        ends = np.r_[starts[1:], len(fi)]
        for s0, s1 in zip(starts, ends, strict=True):
            node = int(fn[s0])
            g = int(G[node])
            if self.dead[g]:
                continue
            idx = fi[s0:s1]
            pairs = ent_pair[idx]
            pad = v.tables.pad[pairs]

            def enough(bound: np.ndarray, idx: np.ndarray = idx, pad: np.ndarray = pad) -> np.ndarray:
                # the hull's bound passes the entry already: a mesh distance would change nothing
                Le, Ae, Be, hx = self._entry_terms
                eh = np.maximum(e[idx], bound - pad)
                sg = safe_radius(eh, Le[idx], Ae[idx], Be[idx])
                return ~((sg < hx[idx]) | (eh <= tol))

            Le, Ae, Be, hx = self._entry_terms
            h = hx[idx]  # (a bound below half what an entry needs plus its padding cannot pass it)
            stop = 0.5 * (np.minimum(Le[idx] * h, Ae[idx] * h + 0.5 * Be[idx] * h * h) + pad)
            ex = v.distances.lower_bound(Q[node], pairs, enough, stop) - pad
            e[idx] = np.maximum(e[idx], ex)
            k = int(np.argmin(e[idx]))
            ek = float(e[idx][k])
            if ek < self.worst.get(g, (math.inf,))[0]:
                self.worst[g] = (ek, Q[node].copy(), int(pairs[k]))
            if ek <= tol:
                self._refuse(g, Q[node], {"reason": "collision or contact", "pair": int(pairs[k]), "clearance": ek,
                                          "s": float(mids[node]), "min_clearance": ek})

    def _split(self, fail: np.ndarray, sig: np.ndarray, e: np.ndarray, mids: np.ndarray) -> bool:
        """Each failing node keeps [u, m - σ_min] and [m + σ_min, v] for its failing pairs (a pair
        not shown clear of contact at m certifies nothing there). False: nothing left to split."""
        U, V, G = self.U, self.V, self.G
        sig = np.where(e > self.tol, sig, 0.0)
        fi = np.flatnonzero(fail)
        fn = self.ent_node[fi]
        nodes, first = np.unique(fn, return_index=True)
        smin = np.minimum.reduceat(sig[fi], first)
        left_v = mids[nodes] - smin
        right_u = mids[nodes] + smin
        has_l = left_v > U[nodes]
        has_r = right_u < V[nodes]
        nl, nr = has_l.astype(np.int64), has_r.astype(np.int64)
        off = np.cumsum(nl + nr) - (nl + nr)
        n_new = int((nl + nr).sum())
        if not n_new:
            return False
        newU = np.empty(n_new)
        newV = np.empty_like(newU)
        newG = np.empty(n_new, dtype=np.int64)
        li, ri = off[has_l], (off + nl)[has_r]
        newU[li], newV[li], newG[li] = U[nodes[has_l]], left_v[has_l], G[nodes[has_l]]
        newU[ri], newV[ri], newG[ri] = right_u[has_r], V[nodes[has_r]], G[nodes[has_r]]
        t_of = np.repeat(np.arange(len(nodes)), np.diff(np.r_[first, len(fi)]))
        pairs = self.ent_pair[fi]
        el, er = has_l[t_of], has_r[t_of]
        nn = np.concatenate([off[t_of][el], (off + nl)[t_of][er]])
        pp = np.concatenate([pairs[el], pairs[er]])
        order = np.argsort(nn, kind="stable")
        self.U, self.V, self.G = newU, newV, newG
        self.ent_node, self.ent_pair = nn[order], pp[order]
        return True

    def _level(self) -> bool:
        """Evaluate every open interval at its midpoint; certify, refuse or split. False: done."""
        v, tol, ent_node, ent_pair = self.v, self.tol, self.ent_node, self.ent_pair
        mids = 0.5 * (self.U + self.V)
        half = 0.5 * (self.V - self.U)
        Q = self.curve(mids, self.G)
        lb, ub_all, Acoef = v._evaluate(Q, self.w_a, self.w_b, self.G)
        self.n_eval += len(Q)
        v.n_queries += len(Q)
        eg = self.G[ent_node]
        pad = v.tables.pad[ent_pair]
        e = lb[ent_node, ent_pair] - pad
        Ae = Acoef[ent_node, ent_pair]
        if self.K == 1:
            Le, Be = self.L[0][ent_pair], self.Bq[0][ent_pair]
        else:
            Le, Be = self.L[eg, ent_pair], self.Bq[eg, ent_pair]
        sig = safe_radius(e, Le, Ae, Be)
        fail = (sig < half[ent_node]) | (e <= tol)
        ub = ub_all[ent_node, ent_pair] - pad
        n_dead0 = self.n_dead
        if (ub <= tol).any():
            self._touching(ub, e, eg, mids, Q)
            if self.n_dead == self.n_live:
                return False
        # exact distances where they can help: where they may certify the whole interval (coal's
        # distance is at most the sphere upper bound), or where the spheres cannot even show the
        # midpoint clear (else the split would gain nothing there)
        hx = half[ent_node]
        need = np.minimum(Le * hx, Ae * hx + 0.5 * Be * hx * hx)
        exact = fail & ((need <= ub) | (e <= tol))
        if exact.any():
            fi = np.flatnonzero(exact)
            self._entry_terms = (Le, Ae, Be, hx)  # what _exact's mesh distances must serve
            self._exact(fi, e, Q, mids)
            sig[fi] = safe_radius(e[fi], Le[fi], Ae[fi], Be[fi])
            fail[fi] = (sig[fi] < hx[fi]) | (e[fi] <= tol)
        if self.n_dead > n_dead0:
            alive = ~self.dead[eg]
            if not alive.any():
                return False
            fail &= alive
            e_alive, g_alive = e[alive], eg[alive]
        else:
            e_alive, g_alive = e, eg
        if len(e_alive):
            self.worst_min = min(self.worst_min, float(e_alive.min()))
            if self.piece_min is not None:
                np.minimum.at(self.piece_min, g_alive, e_alive)
        if not fail.any():
            return False
        return self._split(fail, sig, e, mids)

    def run(self) -> tuple[dict[int, tuple], float, int]:
        while len(self.U):
            self._over_budget()
            if not len(self.U) or not self._level():
                break
        return self.failed, self.worst_min, self.n_eval


Result = tuple[dict[int, tuple], float, int]


def certify_spline(v: CertifiedValidator, c: np.ndarray, x: np.ndarray, absd: np.ndarray) -> Result:
    """Certify every cubic piece k of a spline (``c`` (4, K, dof) PPoly coefficients on the
    breakpoints ``x``; joint i moves at most ``absd[k, i] * |Δs|`` on piece k, s ∈ [0, 1]), all
    pieces in one breadth-first search (one kernel call per level for every piece); pieces of
    zero length are skipped.

    Returns ({piece: (q_bad, info)} of the pieces refused, the smallest clearance bound met,
    configurations evaluated). ``info``: ``reason``, ``pair`` (-1: none), ``min_clearance`` and,
    for contact, ``clearance`` and ``s``."""
    h = np.diff(x)
    v._sync()  # the tables of the robot's held joints now
    if v.native_search is not None:
        return _native(v, 1, c, x, absd, int((h > 0).sum()))

    def cubic(s: np.ndarray, G: np.ndarray) -> np.ndarray:
        u = (s * h[G])[:, None]
        return np.ascontiguousarray(((c[0, G] * u + c[1, G]) * u + c[2, G]) * u + c[3, G])

    return _Search(v, cubic, np.flatnonzero(h > 0), absd).run()


def certify_segments(v: CertifiedValidator, A: np.ndarray, D: np.ndarray) -> Result:
    """Certify the straight segments ``A[k] + s D[k]``, s ∈ [0, 1] (rows of ``A``, ``D``), in one
    search; returns what :func:`certify_spline` returns (keys: segment indices). One segment is
    the planner's hot path (the OMPL motion validator), so it is evaluated without indexing."""
    v._sync()  # the tables of the robot's held joints now
    if v.native_search is not None:
        return _native(v, 0, A, D, np.abs(D), len(A))
    if len(A) == 1:
        a, d = A[0], D[0]

        def line(s: np.ndarray, G: np.ndarray) -> np.ndarray:  # noqa: ARG001 - one curve: G is all 0
            return np.ascontiguousarray(a[None, :] + s[:, None] * d[None, :])
    else:

        def line(s: np.ndarray, G: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(A[G] + s[:, None] * D[G])

    return _Search(v, line, np.arange(len(A)), np.abs(D)).run()




def certify_spline_begin(v: CertifiedValidator, c: np.ndarray, x: np.ndarray, absd: np.ndarray) -> Pending[Result]:
    """:func:`certify_spline` begun now, its answer read by calling what this returns: with the
    compiled search it runs on the library's own thread meanwhile (``certify_start``: the
    caller's Python goes on, e.g. TOPP-RA timing the same path; ``ready()`` says when it is
    done); otherwise it is computed when read."""
    v._sync()
    search = v.native_search
    if search is None:
        return Pending(lambda: certify_spline(v, c, x, absd))
    n_live = int((np.diff(x) > 0).sum())
    finish = search.certify_start(1, c, x, absd, v.touch_tolerance, v.max_configs)

    def done() -> Result:
        out, n_hull, n_mesh = finish()
        return _native_rows(v, out, n_hull, n_mesh, n_live)

    return Pending(done, finish.ready)


def _native(v: CertifiedValidator, kind: int, A: np.ndarray, D: np.ndarray, absd: np.ndarray, n_live: int) -> Result:
    """The same search, compiled (``mpnative.cpp``: ``mpn_certify``, one call for every curve):
    its rows turned into :class:`_Search`'s answer, the validator's counters updated."""
    search = v.native_search
    assert search is not None
    out, n_hull, n_mesh = search.certify(kind, A, D, absd, v.touch_tolerance, v.max_configs)
    return _native_rows(v, out, n_hull, n_mesh, n_live)


def _native_rows(v: CertifiedValidator, out: np.ndarray, n_hull: int, n_mesh: int, n_live: int) -> Result:
    """The compiled search's rows (``NativeCertifier.certify``) as :class:`_Search`'s answer;
    the validator's counters updated."""
    d = v.distances
    d.n_hull += n_hull
    d.n_exact += n_mesh
    v.n_segments += n_live
    n_eval = int(out[:, 6].sum())
    v.n_queries += n_eval
    failed: dict[int, tuple] = {}
    for k in np.flatnonzero(out[:, 0] > 0):
        row = out[k]
        pair = int(row[1])
        if row[0] == 1:
            info = {"reason": "collision or contact", "pair": pair, "clearance": float(row[2]), "s": float(row[3]),
                    "min_clearance": float(row[4])}
        else:
            info = {"reason": f"not certified within {v.max_configs} configurations", "pair": pair,
                    "min_clearance": float(row[4])}
        failed[int(k)] = (v.robot.wrap(row[7:].copy()), info)
    live = out[:, 0] >= 0
    worst = float(out[live, 5].min()) if live.any() else math.inf
    return failed, worst, n_eval

// The certified search (part of mpnative.cpp's one translation unit, after mpn_check.hpp): its
// tables (mpn_cert_set_tables) and the bisection over lines or cubic pieces (mpn_certify).

// ------------------------------------------------------------------ the certified search
// The breadth-first bisection of manipplan/collision/certified/search.py, one curve at a time
// (the Python search batches the curves only to vectorize: each curve's intervals, budget and
// verdict are its own), on the sphere bounds of certified/kernel.py and the convex-hull / mesh
// distances of certified/distances.py (distance pair p: the meshes of checked pair p; P + p:
// their convex hulls). Same bounds, same order of evaluation, same tolerances.

namespace {

constexpr double HULL_NEAR = 0.005;  // as certified.distances._HULL_NEAR
constexpr double EXACT_TOL = 1e-5;   // as certified.distances._EXACT_TOL
constexpr double INF = std::numeric_limits<double>::infinity();

struct SearchScratch;

struct Cert {
  int64_t dof = 0, ns = 0, nb = 0, no = 0, np = 0;
  std::unique_ptr<SearchScratch> scratch;  // the search's working arrays (mpn_certify)
  ~Cert();
  std::vector<int64_t> s_b0, s_b1, b_joint, otype, pa, pb, pw, no_ub, hull_exact, gj, anc;
  std::vector<double> b_local, b_r, oinv, oparam, pad, mask_a, mask_b, wmax, qm;
  // scratch
  std::vector<double> bc, R, q, e, ub, A, L, B, sig;
  std::vector<uint64_t> balls_at, r_at;  // epoch at which each body's balls / axis bounds were computed
  std::vector<int64_t> q_nz;  // per pair: its nonzero quadratic terms, CSR into q_ij / q_v
  std::vector<int64_t> q_i, q_j;
  std::vector<double> q_v;
  std::vector<int64_t> dpairs;
  std::vector<double> dout;
  std::vector<std::pair<double, int64_t>> mesh_todo;  // clearance_at's (hull distance, pair) to ask
};

// The balls of side body sb at the current configuration (placed once per configuration).
inline void body_balls(const Model& m, Cert& c, int64_t sb) {
  if (c.balls_at[sb] == m.epoch) return;
  place_ball_range(m.oMi.data(), c.b_joint.data(), c.b_local.data(), c.bc.data(), c.s_b0[sb], c.s_b1[sb]);
  c.balls_at[sb] = m.epoch;
}

// R[s, i]: the distance bound of side body s's points from group joint i's axis, now (once per
// configuration and body; its balls placed first).
inline const double* body_axes(const Model& m, Cert& c, int64_t s) {
  const int64_t dof = c.dof;
  double* R = c.R.data() + s * dof;
  if (c.r_at[s] == m.epoch) return R;
  body_balls(m, c, s);
  const double* o = m.oMi.data();
  for (int64_t i = 0; i < dof; ++i) {
    const int64_t j = c.gj[i];
    if (m.jtype[j] != JT_REVOLUTE) {
      R[i] = c.anc[s * dof + i] ? 1.0 : 0.0;
      continue;
    }
    if (!c.anc[s * dof + i]) {
      R[i] = 0.0;
      continue;
    }
    const double* T = o + 16 * j;
    const double* ja = m.jaxis.data() + 3 * j;
    const double ax = T[0] * ja[0] + T[1] * ja[1] + T[2] * ja[2];
    const double ay = T[4] * ja[0] + T[5] * ja[1] + T[6] * ja[2];
    const double az = T[8] * ja[0] + T[9] * ja[1] + T[10] * ja[2];
    const double ox = T[3], oy = T[7], oz = T[11];
    double best = 0.0;
    for (int64_t b = c.s_b0[s]; b < c.s_b1[s]; ++b) {
      const double vx = c.bc[3 * b] - ox, vy = c.bc[3 * b + 1] - oy, vz = c.bc[3 * b + 2] - oz;
      const double t = vx * ax + vy * ay + vz * az;
      const double px = vx - t * ax, py = vy - t * ay, pz = vz - t * az;
      const double dd = std::sqrt(px * px + py * py + pz * pz) + c.b_r[b];
      if (dd > best) best = dd;
    }
    R[i] = best * (1.0 + 1e-9) + 1e-9;
  }
  c.r_at[s] = m.epoch;
  return R;
}

// Sphere bounds of the listed pairs at the configuration whose FK is in m.oMi (kernel.py's
// _clearance_batch, for these pairs only): lb, ub (no padding subtracted) and the motion bound's
// linear coefficient A with the weights mask * absd (absd null: A = 0, not computed). The caller
// bumps m.epoch per configuration.
void sphere_bounds(const Model& m, Cert& c, const int64_t* pairs, int64_t n, const double* absd) {
  const int64_t dof = c.dof;
  for (int64_t n_ = 0; n_ < n; ++n_) {
    const int64_t p = pairs[n_];
    const int64_t sa = c.pa[p];
    double lb = INF, ub = INF, acc = 0.0;
    const double* wa = c.mask_a.data() + p * dof;
    const double* Ra = absd != nullptr ? body_axes(m, c, sa) : nullptr;
    if (Ra == nullptr) body_balls(m, c, sa);
    if (c.pw[p]) {
      const int64_t k = c.pb[p];
      const double* I = c.oinv.data() + 16 * k;
      const double* prm = c.oparam.data() + 3 * k;
      for (int64_t b = c.s_b0[sa]; b < c.s_b1[sa]; ++b) {
        const double v = prim_sd(c.otype[k], I, prm, c.bc[3 * b], c.bc[3 * b + 1], c.bc[3 * b + 2]);
        if (v - c.b_r[b] < lb) lb = v - c.b_r[b];
        if (std::max(v, 0.0) + c.b_r[b] < ub) ub = std::max(v, 0.0) + c.b_r[b];
      }
      if (Ra != nullptr)
        for (int64_t i = 0; i < dof; ++i) acc += wa[i] * absd[i] * Ra[i];
    } else {
      const int64_t sb = c.pb[p];
      const double* wb = c.mask_b.data() + p * dof;
      const double* Rb = absd != nullptr ? body_axes(m, c, sb) : nullptr;
      if (Rb == nullptr) body_balls(m, c, sb);
      for (int64_t b = c.s_b0[sa]; b < c.s_b1[sa]; ++b)
        for (int64_t d = c.s_b0[sb]; d < c.s_b1[sb]; ++d) {
          const double dx = c.bc[3 * b] - c.bc[3 * d], dy = c.bc[3 * b + 1] - c.bc[3 * d + 1],
                       dz = c.bc[3 * b + 2] - c.bc[3 * d + 2];
          const double v = std::sqrt(dx * dx + dy * dy + dz * dz);
          if (v - c.b_r[b] - c.b_r[d] < lb) lb = v - c.b_r[b] - c.b_r[d];
          if (v + c.b_r[b] + c.b_r[d] < ub) ub = v + c.b_r[b] + c.b_r[d];
        }
      if (Ra != nullptr)
        for (int64_t i = 0; i < dof; ++i) acc += wa[i] * absd[i] * Ra[i] + wb[i] * absd[i] * Rb[i];
    }
    c.e[n_] = lb - 1e-7;
    c.ub[n_] = c.no_ub[p] ? INF : ub + 1e-7;
    c.A[n_] = acc;
  }
}

// search.safe_radius
inline double safe_radius(double e, double L, double A, double B) {
  if (e <= 0.0) return -INF;
  const double s1 = L > 0.0 ? e / L : INF;
  const double den = A + std::sqrt(A * A + 2.0 * B * e);
  const double s2 = den > 0.0 ? 2.0 * e / den : INF;
  return std::max(s1, s2);
}

struct Curve {
  int kind;  // 0: line a + s d; 1: cubic ((c0 u + c1) u + c2) u + c3 with u = s h
  const double* a;  // line: a; cubic: the (4, dof) coefficients, rows c0..c3 (stride cstride)
  const double* d;
  double h;
  int64_t cstride;
};

inline void eval_curve(const Curve& cv, int64_t dof, double s, double* q) {
  if (cv.kind == 0) {
    for (int64_t i = 0; i < dof; ++i) q[i] = cv.a[i] + s * cv.d[i];
    return;
  }
  const double u = s * cv.h;
  const double *c0 = cv.a, *c1 = cv.a + cv.cstride, *c2 = cv.a + 2 * cv.cstride, *c3 = cv.a + 3 * cv.cstride;
  for (int64_t i = 0; i < dof; ++i) q[i] = ((c0[i] * u + c1[i]) * u + c2[i]) * u + c3[i];
}

struct Node {
  double u, v;
  int64_t start, count;  // its pairs: pool[start, start + count)
};

// Output of one curve (out row, OUT_HEAD + dof values): status (0 certified, 1 contact, 2 budget,
// -1 skipped), pair (-1: none), clearance, s, the refusal's min_clearance, the smallest clearance
// bound met while the curve was alive (the search's worst_min), configurations evaluated, then q
// (the configuration refused; unused when certified).
constexpr int OUT_HEAD = 7;

// A lower bound on the mesh distance of distance pair p (< np, the mesh pairs; np + p its hulls)
// at the current placements from the
// meshes' convex pieces (mpn_model_set_pieces; a side without pieces: its hull): the smallest
// distance over couples of pieces (couples whose bounding spheres are farther apart than the
// smallest so far skipped), at least the hulls' distance since each piece lies in its mesh's hull;
// a couple's distance at or below `stop` is returned at once (the caller can use no bound that low).
// -inf where neither mesh has pieces.
double piece_bound(Model& m, int64_t np, int64_t p, double stop) {
  const DPair& M = m.dpairs[p];
  const DPair& H = m.dpairs[np + p];
  const int64_t n1 = n_pieces(m, M.g1), n2 = n_pieces(m, M.g2);
  if (n1 == 0 && n2 == 0) return -INF;
  const coal::Transform3s& t1 = placement(m, M.g1);
  const coal::Transform3s& t2 = placement(m, M.g2);
  const int64_t na = n1 ? n1 : 1, nb = n2 ? n2 : 1;
  const int64_t a0 = n1 ? m.pc0[M.g1] : 0, b0 = n2 ? m.pc0[M.g2] : 0;
  double best = INF;
  for (int64_t ia = 0; ia < na; ++ia) {
    const int64_t ga = n1 ? m.pieces[a0 + ia].geom : H.g1;
    for (int64_t ib = 0; ib < nb; ++ib) {
      const int64_t gb = n2 ? m.pieces[b0 + ib].geom : H.g2;
      if (n1 && n2) {
        const Piece& A = m.pieces[a0 + ia];
        const Piece& B = m.pieces[b0 + ib];
        if ((piece_centre(A, t1) - piece_centre(B, t2)).norm() - A.r - B.r >= best) continue;
      }
      m.dres.clear();
      const double d = coal::distance(m.geoms[ga].g, t1, m.geoms[gb].g, t2, H.req, m.dres);
      if (d < best) best = d;
      if (!(best > stop)) return best;  // below what the caller can use: no need for the smallest
    }
  }
  return best;
}

// The lower bounds of search._exact on the pairs of one node (entries idx of the pool `pairs`):
// hull distances, then the meshes where the hull distance is below HULL_NEAR and the hull's bound
// does not already pass the entry (its safe radius covers the half-width hx and it is above the
// touch tolerance: the mesh distance could change nothing there), unless the meshes' convex
// pieces' bound passes it (piece_bound, one more hull query); minus the tolerance and the padding.
// Raises e in place.
void exact_bounds(Model& m, Cert& c, const int64_t* pairs, const int64_t* idx, int64_t n, double* e,
                  const double* hx, const double* Av, double tol, int64_t* cnt) {
  c.dpairs.resize(static_cast<size_t>(n));
  c.dout.resize(static_cast<size_t>(n));
  for (int64_t k = 0; k < n; ++k) c.dpairs[k] = c.np + pairs[idx[k]];
  // one FK already in m.oMi (epoch set by the caller); placements cached per geometry
  for (int64_t k = 0; k < n; ++k) c.dout[k] = pair_distance(m, c.dpairs[k]);
  cnt[0] += n;
  for (int64_t k = 0; k < n; ++k) {
    const int64_t x = idx[k], p = pairs[x];
    double d = c.dout[k];
    if (!c.hull_exact[p] && d < HULL_NEAR) {
      auto passes = [&](double dist) {
        const double eh = std::max(e[x], (dist - EXACT_TOL - 1e-6 * std::abs(dist)) - c.pad[p]);
        const double sg = safe_radius(eh, c.L[p], Av[x], c.B[p]);
        return !((sg < hx[x]) || (eh <= tol));
      };
      if (!passes(d)) {
        double dp = -INF;
        if (n_pieces(m, m.dpairs[p].g1) || n_pieces(m, m.dpairs[p].g2)) {
          // (a bound below half what the entry needs plus its padding cannot pass it)
          const double need = std::min(c.L[p] * hx[x], Av[x] * hx[x] + 0.5 * c.B[p] * hx[x] * hx[x]);
          dp = piece_bound(m, c.np, p, 0.5 * (need + c.pad[p]));
          ++cnt[0];
        }
        if (dp > d && passes(dp)) {
          d = dp;
        } else {
          d = pair_distance(m, p);
          ++cnt[1];
        }
      }
    }
    const double ex = (d - EXACT_TOL - 1e-6 * std::abs(d)) - c.pad[p];
    if (ex > e[x]) e[x] = ex;
  }
}

void refuse(double* out, int64_t dof, int status, int64_t pair, double clearance, double s, double min_c,
            double curve_min, int64_t n_eval, const double* q) {
  out[0] = status;
  out[1] = static_cast<double>(pair);
  out[2] = clearance;
  out[3] = s;
  out[4] = min_c;
  out[5] = curve_min;
  out[6] = static_cast<double>(n_eval);
  for (int64_t i = 0; i < dof; ++i) out[OUT_HEAD + i] = q[i];
}

// The search's working arrays, reused by every curve: the open intervals (nodes) and the pairs
// still to certify on each (pool), and per entry (node, pair) of this level its clearance bound
// ev, sphere upper bound ubv, linear motion coefficient Av, safe radius sg, half-width hx, fail.
struct SearchScratch {
  std::vector<Node> nodes, next;
  std::vector<int64_t> pool, pool2, fidx;
  std::vector<double> Qn, mids, ev, ubv, Av, sg, hx, worst_q, qm;
  std::vector<uint8_t> fail;
};

// One curve's search (search._Search restricted to one curve); `cnt` accumulates (hull, mesh)
// distance queries; the curve's row of the output is written by run().
struct CurveSearch {
  Model& m;
  Cert& c;
  const Curve& cv;
  const double* absd;
  double tol;
  int64_t budget;
  double* out;
  int64_t* cnt;
  SearchScratch& s;
  double curve_min = INF, worst_e = INF;
  int64_t worst_pair = -1, n_eval = 0;
  bool have_worst = false;

  // the constant bound L and the quadratic term B of each pair on this curve
  void coefficients() {
    const int64_t dof = c.dof;
    for (int64_t p = 0; p < c.np; ++p) {
      double l = 0.0, b = 0.0;
      const double* W = c.wmax.data() + p * dof;
      for (int64_t i = 0; i < dof; ++i) l += absd[i] * W[i];
      // the nonzero terms of sum_ij Q[i, j] |d_i| |d_j| (in the same order: the zeros add nothing)
      for (int64_t t = c.q_nz[p]; t < c.q_nz[p + 1]; ++t) b += c.q_v[t] * absd[c.q_i[t]] * absd[c.q_j[t]];
      c.L[p] = l;
      c.B[p] = b;
    }
  }

  // search._over_budget: true (and refused) if this level would exceed the budget
  bool over_budget() {
    if (n_eval + static_cast<int64_t>(s.nodes.size()) <= budget) return false;
    const double* q = s.worst_q.data();
    if (!have_worst) {
      s.qm.resize(static_cast<size_t>(c.dof));
      eval_curve(cv, c.dof, 0.5 * (s.nodes[0].u + s.nodes[0].v), s.qm.data());
      q = s.qm.data();
    }
    refuse(out, c.dof, 2, worst_pair, NAN, NAN, std::min(curve_min, worst_e), curve_min, n_eval, q);
    return true;
  }

  // every node at its midpoint: sphere bounds of its pairs (search._level); true (and refused)
  // where the spheres alone prove contact (search._touching)
  bool evaluate() {
    const int64_t dof = c.dof, nn = static_cast<int64_t>(s.nodes.size());
    int64_t ne = 0;
    for (const Node& nd : s.nodes) ne += nd.count;
    n_eval += nn;
    s.Qn.resize(static_cast<size_t>(nn * dof));
    s.mids.resize(nn);
    s.ev.resize(ne), s.ubv.resize(ne), s.Av.resize(ne), s.sg.resize(ne), s.hx.resize(ne), s.fail.resize(ne);
    c.e.resize(ne), c.ub.resize(ne), c.A.resize(ne);
    int64_t touch = -1, touch_node = -1;
    for (int64_t k = 0; k < nn; ++k) {
      const Node& nd = s.nodes[k];
      s.mids[k] = 0.5 * (nd.u + nd.v);
      double* q = s.Qn.data() + k * dof;
      eval_curve(cv, dof, s.mids[k], q);
      ++m.epoch;
      fk(m, q);
      sphere_bounds(m, c, s.pool.data() + nd.start, nd.count, absd);
      const double half = 0.5 * (nd.v - nd.u);
      for (int64_t t = 0; t < nd.count; ++t) {
        const int64_t x = nd.start + t, p = s.pool[x];
        s.ev[x] = c.e[t] - c.pad[p];
        s.ubv[x] = c.ub[t] - c.pad[p];
        s.Av[x] = c.A[t];
        s.hx[x] = half;
        s.sg[x] = safe_radius(s.ev[x], c.L[p], s.Av[x], c.B[p]);
        s.fail[x] = (s.sg[x] < half) || (s.ev[x] <= tol);
        if (touch < 0 && s.ubv[x] <= tol) touch = x, touch_node = k;
      }
    }
    if (touch < 0) return false;
    refuse(out, dof, 1, s.pool[touch], s.ubv[touch], s.mids[touch_node], s.ev[touch], curve_min, n_eval,
           s.Qn.data() + touch_node * dof);
    return true;
  }

  // exact distances where they can help (search._level), node by node (search._exact); true (and
  // refused) at the first node where one is within the touch tolerance
  bool exact_phase() {
    const int64_t dof = c.dof, nn = static_cast<int64_t>(s.nodes.size());
    for (int64_t k = 0; k < nn; ++k) {
      const Node& nd = s.nodes[k];
      s.fidx.clear();
      for (int64_t t = 0; t < nd.count; ++t) {
        const int64_t x = nd.start + t, p = s.pool[x];
        const double h = s.hx[x];
        const double need = std::min(c.L[p] * h, s.Av[x] * h + 0.5 * c.B[p] * h * h);
        if (s.fail[x] && (need <= s.ubv[x] || s.ev[x] <= tol)) s.fidx.push_back(x);
      }
      if (s.fidx.empty()) continue;
      const double* q = s.Qn.data() + k * dof;
      ++m.epoch;
      fk(m, q);
      exact_bounds(m, c, s.pool.data(), s.fidx.data(), static_cast<int64_t>(s.fidx.size()), s.ev.data(),
                   s.hx.data(), s.Av.data(), tol, cnt);
      int64_t kb = s.fidx[0];
      for (int64_t x : s.fidx)
        if (s.ev[x] < s.ev[kb]) kb = x;
      if (s.ev[kb] < worst_e) {
        worst_e = s.ev[kb];
        worst_pair = s.pool[kb];
        s.worst_q.assign(q, q + dof);
        have_worst = true;
      }
      if (s.ev[kb] <= tol) {
        refuse(out, dof, 1, s.pool[kb], s.ev[kb], s.mids[k], s.ev[kb], curve_min, n_eval, q);
        return true;
      }
      for (int64_t x : s.fidx) {
        const int64_t p = s.pool[x];
        s.sg[x] = safe_radius(s.ev[x], c.L[p], s.Av[x], c.B[p]);
        s.fail[x] = (s.sg[x] < s.hx[x]) || (s.ev[x] <= tol);
      }
    }
    return false;
  }

  // search._split: each failing node keeps [u, m - σ] and [m + σ, v] for its failing pairs
  void split() {
    const int64_t nn = static_cast<int64_t>(s.nodes.size());
    s.next.clear();
    s.pool2.clear();
    for (int64_t k = 0; k < nn; ++k) {
      const Node& nd = s.nodes[k];
      double smin = INF;
      int64_t nf = 0;
      for (int64_t t = 0; t < nd.count; ++t) {
        const int64_t x = nd.start + t;
        if (!s.fail[x]) continue;
        ++nf;
        const double sx = s.ev[x] > tol ? s.sg[x] : 0.0;
        if (sx < smin) smin = sx;
      }
      if (!nf) continue;
      const double lv = s.mids[k] - smin, ru = s.mids[k] + smin;
      for (int side = 0; side < 2; ++side) {
        if (side == 0 ? !(lv > nd.u) : !(ru < nd.v)) continue;
        const int64_t st = static_cast<int64_t>(s.pool2.size());
        for (int64_t t = 0; t < nd.count; ++t)
          if (s.fail[nd.start + t]) s.pool2.push_back(s.pool[nd.start + t]);
        s.next.push_back(side == 0 ? Node{nd.u, lv, st, nf} : Node{ru, nd.v, st, nf});
      }
    }
    s.nodes.swap(s.next);
    s.pool.swap(s.pool2);
  }

  void run() {
    coefficients();
    s.nodes.assign(1, Node{0.0, 1.0, 0, c.np});
    s.pool.resize(static_cast<size_t>(c.np));
    for (int64_t p = 0; p < c.np; ++p) s.pool[p] = p;
    out[0] = 0;
    out[1] = -1;
    while (!s.nodes.empty()) {
      if (over_budget() || evaluate() || exact_phase()) return;  // refused
      bool any_fail = false;
      for (size_t x = 0; x < s.ev.size(); ++x) {
        if (s.ev[x] < curve_min) curve_min = s.ev[x];
        any_fail = any_fail || s.fail[x];
      }
      if (!any_fail) break;
      split();
    }
    out[4] = curve_min;
    out[5] = curve_min;
    out[6] = static_cast<double>(n_eval);
  }
};


// f(m, c) on the model at h and its certified tables (under guarded()); -1 when they are not set.
template <class F>
int64_t with_cert(void* h, F&& f) {
  Model& m = *static_cast<Model*>(h);
  if (!m.cert) {
    g_error = "certified tables not set";
    return -1;
  }
  return guarded([&] { return f(m, *m.cert); });
}

}  // namespace

// The tables of the certified search (certified/tables.py): side bodies' balls (s_b0, s_b1 into
// b_joint, b_local, b_r), obstacles (otype, oinv, oparam), pairs (pa, pb, pw, pad, no_ub,
// hull_exact, mask_a, mask_b (np, dof), wmax (np, dof), qm (np, dof, dof)), group joints gj (dof)
// and anc (ns, dof). The model's distance pairs must be the np mesh pairs, then their np hulls.
MPN_API int64_t mpn_cert_set_tables(void* h, int64_t dof, int64_t ns, const int64_t* s_b0, const int64_t* s_b1,
                                    int64_t nb, const int64_t* b_joint, const double* b_local, const double* b_r,
                                    int64_t no, const int64_t* otype, const double* oinv, const double* oparam,
                                    int64_t np, const int64_t* pa, const int64_t* pb, const int64_t* pw,
                                    const double* pad, const int64_t* no_ub, const int64_t* hull_exact,
                                    const double* mask_a, const double* mask_b, const double* wmax,
                                    const double* qm, const int64_t* gj, const int64_t* anc) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    if (static_cast<int64_t>(m.dpairs.size()) != 2 * np) {
      g_error = "certified tables: the model needs 2 * np distance pairs (meshes, then hulls)";
      return int64_t(-1);
    }
    auto c = std::make_unique<Cert>();
    c->dof = dof, c->ns = ns, c->nb = nb, c->no = no, c->np = np;
    c->s_b0 = copy(s_b0, ns), c->s_b1 = copy(s_b1, ns);
    c->b_joint = copy(b_joint, nb), c->b_local = copy(b_local, 3 * nb), c->b_r = copy(b_r, nb);
    c->otype = copy(otype, no), c->oinv = copy(oinv, 16 * no), c->oparam = copy(oparam, 3 * no);
    c->pa = copy(pa, np), c->pb = copy(pb, np), c->pw = copy(pw, np), c->pad = copy(pad, np);
    c->no_ub = copy(no_ub, np), c->hull_exact = copy(hull_exact, np);
    c->mask_a = copy(mask_a, np * dof), c->mask_b = copy(mask_b, np * dof), c->wmax = copy(wmax, np * dof);
    c->qm = copy(qm, np * dof * dof), c->gj = copy(gj, dof), c->anc = copy(anc, ns * dof);
    for (int64_t i = 0; i < nb; ++i)
      if (b_joint[i] < 0 || b_joint[i] >= m.nj) {
        g_error = "certified tables: ball joint out of range";
        return int64_t(-1);
      }
    for (int64_t p = 0; p < np; ++p)
      if (pa[p] < 0 || pa[p] >= ns || pb[p] < 0 || pb[p] >= (pw[p] ? no : ns)) {
        g_error = "certified tables: pair " + std::to_string(p) + " out of range";
        return int64_t(-1);
      }
    for (int64_t i = 0; i < dof; ++i)
      if (gj[i] <= 0 || gj[i] >= m.nj) {
        g_error = "certified tables: group joint out of range";
        return int64_t(-1);
      }
    c->bc.assign(3 * nb, 0.0);
    c->R.assign(ns * dof, 0.0);
    c->balls_at.assign(ns, 0);
    c->r_at.assign(ns, 0);
    c->q_nz.assign(np + 1, 0);
    for (int64_t p = 0; p < np; ++p) {
      for (int64_t ij = 0; ij < dof * dof; ++ij)
        if (c->qm[p * dof * dof + ij] != 0.0) {
          c->q_i.push_back(ij / dof);
          c->q_j.push_back(ij % dof);
          c->q_v.push_back(c->qm[p * dof * dof + ij]);
        }
      c->q_nz[p + 1] = static_cast<int64_t>(c->q_v.size());
    }
    c->L.assign(np, 0.0);
    c->B.assign(np, 0.0);
    m.cert = std::move(c);
    return int64_t(0);
  });
}

// Certify K curves: kind 0 (lines: A (K, dof) starts, D (K, dof) directions, s in [0, 1]) or
// kind 1 (cubic pieces: A = the PPoly coefficients (4, K, dof), D = the breakpoints (K + 1); pieces
// of zero length are skipped: status -1). absd (K, dof): each joint's motion bound per unit s.
// out (K, 6 + dof): see OUT_HEAD. cnt[0..1] += hull and mesh distance queries. Returns 0, -1.
MPN_API int64_t mpn_certify(void* h, int64_t kind, int64_t K, const double* A, const double* D, const double* absd,
                            double tol, int64_t budget, double* out, int64_t* cnt) {
  return with_cert(h, [&](Model& m, Cert& c) {
    const int64_t dof = c.dof, row = OUT_HEAD + dof;
    for (int64_t k = 0; k < K; ++k) {
      double* o = out + k * row;
      Curve cv{};
      if (kind == 0) {
        cv = Curve{0, A + k * dof, D + k * dof, 1.0, 0};
      } else {
        const double hk = D[k + 1] - D[k];
        if (!(hk > 0.0)) {
          o[0] = -1, o[1] = -1, o[4] = INF, o[5] = INF, o[6] = 0;
          continue;
        }
        cv = Curve{1, A + k * dof, nullptr, hk, K * dof};
      }
      if (!c.scratch) c.scratch = std::make_unique<SearchScratch>();
      CurveSearch{m, c, cv, absd + k * dof, tol, budget, o, cnt, *c.scratch}.run();
    }
    return int64_t(0);
  });
}

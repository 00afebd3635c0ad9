// Self pairs' cell tables (part of mpnative.cpp's one translation unit, after mpn_check.hpp).
//
// Some self pairs stay near contact over much of the configuration space: the UR5's base and
// upper arm (set by the shoulder's two joints), its forearm and second wrist link (set by wrists 1
// and 2) are within 2 cm of each other at every configuration. Their spheres overlap at nearly
// every state, so each state pays a hull query for them (convex pieces, or the meshes, where the
// hulls touch): leaving both pairs out makes the MBM UR5's planner states 0.6x as costly. But such
// a pair's relative pose is a function of one or two joints only. So a grid over their values
// holds, per cell, a lower bound of the pair's distance (beyond its margin) at the cell's centre,
// from its hulls' distance there (the meshes lie inside them); and the distance is Lipschitz in
// the joints: a revolute joint turns one body relative to the other by at most the angle times
// either body's reach from its axis (the pruned walk's pair terms, SegBounds). A state q is then
// free of the pair when the bound at its cell's centre c exceeds sum_j L_j |q_j - c_j|: one
// lookup instead of a hull query. States where it does not are tested as before, so the verdicts
// are the same.
//
// The tables are filled once (mpn_pair_table_fill: one FK and one hull distance per cell, ~10^4
// cells per pair) into the caller's memory; Python keeps them per robot and on disk
// (manipplan/collision/native/tables.py). They are read-only while states are checked.

namespace {

constexpr double CELL_TOL = 1e-5;  // [m] below the hulls' distance (less hpad): GJK's tolerance and rounding
constexpr double CELL_TWO_PI = 6.283185307179586;
constexpr double CELL_LEVELS = 250.0;  // values 1..255: the unit is half a cell's bound / 250

// The cell of q in table T (row-major index; its centre's offsets from q in dq), or -1 when q
// lies outside the grid.
inline int64_t cell_of(const PairTable& T, const double* q, double* dq) {
  int64_t idx = 0;
  for (int j = 0; j < T.nq; ++j) {
    double x = q[T.q[j]] - T.lo[j];
    if (T.periodic[j]) x -= CELL_TWO_PI * std::floor(x / CELL_TWO_PI);
    const double c = std::floor(x / T.w[j]);
    if (!(c >= 0.0)) return -1;  // below the grid, or NaN
    int64_t ci = c < double(T.n[j]) ? int64_t(c) : T.n[j];
    if (ci >= T.n[j]) {
      // the top edge belongs to the last cell (a periodic joint's 2 pi after rounding, a bounded
      // joint's upper limit); beyond it, no cell
      if (!T.periodic[j] && !(x <= double(T.n[j]) * T.w[j] * (1.0 + 1e-12))) return -1;
      ci = T.n[j] - 1;
    }
    dq[j] = x - (double(ci) + 0.5) * T.w[j];
    idx = idx * T.n[j] + ci;
  }
  return idx;
}

// The configuration index of cell idx's centre in joint j's coordinate (the inverse of cell_of)
inline double cell_centre(const PairTable& T, int64_t idx, int j) {
  int64_t rest = idx;
  for (int k = T.nq - 1; k > j; --k) rest /= T.n[k];
  return T.lo[j] + (double(rest % T.n[j]) + 0.5) * T.w[j];
}

// True when table T proves its pair apart at q
inline bool table_proves(const PairTable& T, const double* q) {
  double dq[2] = {0.0, 0.0};
  const int64_t idx = cell_of(T, q, dq);
  if (idx < 0) return false;
  const uint8_t v = T.cell[idx];
  const double moved = T.L[0] * std::abs(dq[0]) + T.L[1] * std::abs(dq[1]);
  return v != 0 && double(v) * T.unit > moved;
}

// (declared in mpn_model.hpp, called by check_state for a self pair its bounding spheres do not clear)
bool table_free(Model& m, int64_t i, const double* q) {
  if (m.sp_tab.empty() || m.sp_tab[i] < 0 || !table_proves(m.tabs[m.sp_tab[i]], q)) return false;
  ++m.n_table;
  return true;
}

// Self pair i's motion bound per joint (SegBounds' pair terms: [m per rad], or [m per m] for a
// prismatic joint, the terms of one joint added): up to two (joint, bound) entries; false when
// more than two joints move the pair or a bound is infinite.
// The motion-bound terms [first, last) summed per joint: up to two (joint, bound) entries; false
// when they name more than two joints or a bound is infinite.
bool joint_sums(const Lin* first, const Lin* last, int64_t* qs, double* L, int& nq) {
  nq = 0;
  for (const Lin* l = first; l != last; ++l) {
    const double b = l->c + l->w;
    if (!(b < std::numeric_limits<double>::infinity())) return false;
    int k = 0;
    while (k < nq && qs[k] != l->q) ++k;
    if (k == nq) {
      if (nq == 2) return false;
      qs[nq] = l->q;
      L[nq++] = 0.0;
    }
    L[k] += b;
  }
  return true;
}

bool pair_joint_bounds(Model& m, int64_t i, int64_t* qs, double* L, int& nq) {
  if (!m.seg) build_seg_bounds(m);
  const SegBounds& S = *m.seg;
  return joint_sums(S.p.data() + S.p0[i], S.p.data() + S.p0[i + 1], qs, L, nq);
}

}  // namespace

// A pair's joints and bounds (qs, b from pair_joint_bounds / swept_joint_bounds) as the C API
// answers them in q[2], L[2]: both q -2 when `ok` is false (more than two joints, or unbounded).
inline void put_joints(bool ok, const int64_t* qs, const double* b, int64_t* q, double* L) {
  for (int k = 0; k < 2; ++k) {
    q[k] = ok ? qs[k] : int64_t(-2);
    L[k] = b[k];
  }
}

// A convex geometry's frame (its joint), the distance of its vertices' centre from the joint's
// origin and how far its vertices reach from that centre; false if g is not a convex with points.
bool hull_frame(const Model& m, int64_t g, int64_t& frame, double& len, double& reach) {
  if (g < 0 || g >= int64_t(m.geoms.size())) return false;
  const Placed& G = m.geoms[g];
  const auto* cv = dynamic_cast<const coal::ConvexBase*>(G.g);
  if (cv == nullptr || cv->num_points == 0 || !cv->points) return false;
  std::vector<coal::Vec3s> P;
  coal::Vec3s c = coal::Vec3s::Zero();
  for (unsigned k = 0; k < cv->num_points; ++k) {
    const coal::Vec3s& v = (*cv->points)[k];
    coal::Vec3s x;
    for (int r = 0; r < 3; ++r) x[r] = G.M[4 * r] * v[0] + G.M[4 * r + 1] * v[1] + G.M[4 * r + 2] * v[2] + G.M[4 * r + 3];
    P.push_back(x);
    c += x;
  }
  c /= double(P.size());
  reach = 0.0;
  for (const coal::Vec3s& x : P) reach = std::max(reach, (x - c).norm());
  reach = reach * (1.0 + 1e-9) + 1e-9;
  len = c.norm();
  frame = G.joint;
  return true;
}

// The same as pair_joint_bounds for self pair i with its side `side` (1: the pair's first
// geometry, 2: its second) standing as geometry sg (a hull swept about the joint that turns that
// side, placed on the joint's parent: tables.py), the other side as its hull: the pair terms of
// the two convex shapes, their frames, centres and reaches from their vertices.
bool swept_joint_bounds(Model& m, int64_t i, int side, int64_t sg, int64_t* qs, double* L, int& nq) {
  const Pair& P = m.pairs[m.nw + i];
  int64_t fa, fo;
  double la, wa, lo, wo;
  if (P.h1 < 0 || !hull_frame(m, side == 1 ? P.h2 : P.h1, fa, la, wa) || !hull_frame(m, sg, fo, lo, wo)) return false;
  std::vector<char> above_a(m.nj, 0), above_o(m.nj, 0);
  for (int64_t k = fa; k > 0; k = m.parents[k]) above_a[k] = 1;
  for (int64_t k = fo; k > 0; k = m.parents[k]) above_o[k] = 1;
  std::vector<Lin> terms;
  pair_terms(m, fa, la, wa, fo, lo, wo, above_o, terms);
  pair_terms(m, fo, lo, wo, fa, la, wa, above_a, terms);
  return joint_sums(terms.data(), terms.data() + terms.size(), qs, L, nq);
}

// The joints that move self pair i when side `side` (1 or 2) stands as swept geometry sg (see
// swept_joint_bounds): q[2], L[2] as mpn_pair_joints gives them (-2, -2: more than two joints).
MPN_API int64_t mpn_swept_joints(void* h, int64_t i, int64_t side, int64_t sg, int64_t* q, double* L) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    if (!m.ready || i < 0 || i >= m.ns || (side != 1 && side != 2)) {
      g_error = "mpn_swept_joints: no such self pair or side";
      return int64_t(-1);
    }
    int64_t qs[2] = {-1, -1};
    double b[2] = {0.0, 0.0};
    int nq = 0;
    put_joints(swept_joint_bounds(m, i, int(side), sg, qs, b, nq), qs, b, q, L);
    return int64_t(0);
  });
}

// The joints that move each self pair (one body relative to the other) and the pair's motion
// bound per joint (see pair_joint_bounds): q (ns, 2) configuration indices, -1 past the pair's
// joints, both -2 when more than two joints move it or a bound is infinite; L (ns, 2). Needs
// mpn_model_set_pairs. Returns 0, or -1 on error.
MPN_API int64_t mpn_pair_joints(void* h, int64_t* q, double* L) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    if (!m.ready) {
      g_error = "mpn_pair_joints: pairs not set";
      return int64_t(-1);
    }
    for (int64_t i = 0; i < m.ns; ++i) {
      int64_t qs[2] = {-1, -1};
      double b[2] = {0.0, 0.0};
      int nq = 0;
      put_joints(pair_joint_bounds(m, i, qs, b, nq), qs, b, q + 2 * i, L + 2 * i);
    }
    return int64_t(0);
  });
}

// Cell tables for n self pairs with the hull pre-test (after mpn_model_set_pairs and
// mpn_model_set_pair_hulls): pair
// sp[t] (self pair index) gets a grid over its joints qi (n, 2; -1 for a one-joint pair's second):
// cells[2 t + j] cells of width w from lo (periodic[2 t + j]: modulo 2 pi, cells w = 2 pi), with
// values at address buf[t] (prod(cells) bytes, kept by the caller for the model's life, filled by
// mpn_pair_table_fill unless they were before). The joints must be all that move the pair
// (mpn_pair_joints, or mpn_swept_joints for a swept side); the bounds are the pair's terms.
// sw (n, 2): the side swept about its own joint (0: none, 1 or 2) and its swept hull's geometry
// index (a library hull, mpn_hulls_new, added by mpn_model_add_geom); sag (n): that hull's
// sagitta, taken off every cell's bound. dof: the configuration's size. Replaces any tables set
// before. Returns 0, or -1 on error (no tables then).
MPN_API int64_t mpn_model_set_pair_tables(void* h, int64_t n, int64_t dof, const int64_t* sp, const int64_t* qi,
                                          const double* lo, const double* w, const int64_t* cells,
                                          const uint8_t* periodic, const int64_t* buf, const int64_t* sw,
                                          const double* sag) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    m.tabs.clear();
    m.sp_tab.clear();
    if (!m.ready || dof < 1) {
      g_error = "mpn_model_set_pair_tables: pairs not set";
      return int64_t(-1);
    }
    std::vector<int32_t> sp_tab(static_cast<size_t>(m.ns), -1);
    std::vector<PairTable> tabs(static_cast<size_t>(n));
    for (int64_t t = 0; t < n; ++t) {
      const auto fail = [&](const std::string& why) {
        g_error = "pair table " + std::to_string(t) + ": " + why;
        return int64_t(-1);
      };
      if (sp[t] < 0 || sp[t] >= m.ns || sp_tab[sp[t]] >= 0) return fail("self pair index out of range or repeated");
      int64_t qs[2];
      double b[2];
      int nq = 0;
      const int side = int(sw[2 * t]);
      if (side != 0 && (side < 1 || side > 2 || !(sag[t] >= 0.0))) return fail("bad swept side");
      if (!(side ? swept_joint_bounds(m, sp[t], side, sw[2 * t + 1], qs, b, nq) : pair_joint_bounds(m, sp[t], qs, b, nq)) ||
          nq == 0)
        return fail("not moved by one or two joints");
      if (m.pairs[m.nw + sp[t]].h1 < 0) return fail("no hull pre-test (mpn_model_set_pair_hulls)");
      PairTable& T = tabs[t];
      T.sw_side = side;
      T.sw_geom = side ? sw[2 * t + 1] : -1;
      T.sw_sag = side ? sag[t] : 0.0;
      T.nq = qi[2 * t + 1] >= 0 ? 2 : 1;
      int64_t total = 1;
      for (int j = 0; j < T.nq; ++j) {
        T.q[j] = qi[2 * t + j];
        T.lo[j] = lo[2 * t + j];
        T.w[j] = w[2 * t + j];
        T.n[j] = cells[2 * t + j];
        T.periodic[j] = periodic[2 * t + j] != 0;
        if (T.q[j] < 0 || T.q[j] >= dof || !(T.w[j] > 0.0) || !std::isfinite(T.lo[j]) || T.n[j] < 1 ||
            T.n[j] > (int64_t(1) << 20) || (T.periodic[j] && std::abs(double(T.n[j]) * T.w[j] - CELL_TWO_PI) > 1e-9))
          return fail("bad grid");
        total *= T.n[j];
      }
      if (T.nq == 2 && T.q[0] == T.q[1]) return fail("the same joint twice");
      for (int k = 0; k < nq; ++k) {  // every joint that moves the pair must be on the grid
        int j = 0;
        while (j < T.nq && T.q[j] != qs[k]) ++j;
        if (j == T.nq) return fail("joint " + std::to_string(qs[k]) + " moves the pair but is not on the grid");
        T.L[j] = b[k] * (1.0 + 1e-9);  // (rounding in the bound's own arithmetic)
      }
      if (total > (int64_t(1) << 24) || buf[t] == 0) return fail("too many cells or no memory");
      T.unit = 0.5 * (T.L[0] * T.w[0] + T.L[1] * T.w[1]) / CELL_LEVELS;
      if (!(T.unit > 0.0)) return fail("the pair does not move");
      T.cell = reinterpret_cast<const uint8_t*>(static_cast<uintptr_t>(buf[t]));
      sp_tab[sp[t]] = static_cast<int32_t>(t);
      T.sp = sp[t];
    }
    m.tab_q.assign(static_cast<size_t>(dof), 0.0);
    m.tab_o.assign(m.oMi.size(), 0.0);
    m.oMg.resize(m.geoms.size());  // swept hulls added after mpn_model_set_pair_hulls
    m.placed_at.resize(m.geoms.size(), 0);
    m.tabs = std::move(tabs);
    m.sp_tab = std::move(sp_tab);
    return int64_t(0);
  });
}

// A lower bound of the distance of pair P's meshes at placements t1, t2 from their convex pieces
// (each triangle lies in one of its mesh's pieces, and in its hull): the least distance of a piece
// of one side to the other side's hull, the larger of the two sides' such bounds (a side without
// pieces gives none: -inf). The pieces against each other would bound it better, at up to 8x the
// cost. One distance query per (side, piece), each warm-started from its own last answer (the
// cells are filled in order: the next is a neighbour).
struct PieceBounds {
  std::vector<std::unique_ptr<coal::ComputeDistance>> cd;  // per (side, piece)
  std::vector<coal::DistanceRequest> req;
  std::vector<int64_t> piece, other, side;
  PieceBounds(Model& m, const Pair& P, const coal::DistanceRequest& base) {
    for (int s = 0; s < 2; ++s) {
      const int64_t g = s ? P.g2 : P.g1, o = s ? P.h1 : P.h2;
      for (int64_t k = 0; k < n_pieces(m, g); ++k) {
        const int64_t pg = m.pieces[m.pc0[g] + k].geom;
        cd.emplace_back(new coal::ComputeDistance(m.geoms[pg].g, m.geoms[o].g));
        req.push_back(base);
        req.back().gjk_initial_guess = coal::GJKInitialGuess::CachedGuess;
        piece.push_back(pg);
        other.push_back(o);
        side.push_back(s);
      }
    }
  }
  double lower(Model& m, const coal::Transform3s& t1, const coal::Transform3s& t2) {
    double out = -std::numeric_limits<double>::infinity();
    size_t i = 0;
    for (int s = 0; s < 2; ++s) {
      double least = std::numeric_limits<double>::infinity();
      bool any = false;
      for (; i < cd.size() && side[i] == s; ++i) {
        any = true;
        if (!(least > out)) continue;  // this side cannot raise the bound any more
        m.dres.clear();
        (*cd[i])(s ? t2 : t1, s ? t1 : t2, req[i], m.dres);
        req[i].updateGuess(m.dres);
        least = std::min(least, m.dres.min_distance);
      }
      if (any) out = std::max(out, least);
    }
    return out;
  }
};

// Fills table t's cells (at the address given to mpn_model_set_pair_tables; out: that many bytes,
// the same memory): per cell, floor(the pair's hull distance at the centre, less hpad, its margin
// and CELL_TOL, over the unit), at most 255; 0 where that is not positive; where the hulls come
// within a unit, the meshes' convex pieces' bound (PieceBounds) instead. The other joints stay
// at 0: they do not move one body relative to the other. Returns the cells filled, or -1 on error.
MPN_API int64_t mpn_pair_table_fill(void* h, int64_t t, uint8_t* out) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    if (t < 0 || t >= int64_t(m.tabs.size()) || out != m.tabs[t].cell) {
      g_error = "mpn_pair_table_fill: no such table, or not its memory";
      return int64_t(-1);
    }
    const PairTable& T = m.tabs[t];
    Pair& P = m.pairs[m.nw + T.sp];
    // the shapes measured: the two hulls, or one hull and the other side's swept hull
    const int64_t s1 = T.sw_side == 1 ? T.sw_geom : P.h1, s2 = T.sw_side == 2 ? T.sw_geom : P.h2;
    const int64_t p1 = T.sw_side == 1 ? T.sw_geom : P.g1, p2 = T.sw_side == 2 ? T.sw_geom : P.g2;  // placed as
    coal::ComputeDistance cd(m.geoms[s1].g, m.geoms[s2].g);
    coal::DistanceRequest req = P.hdreq;
    const double below = P.hpad + T.sw_sag + P.req.security_margin + CELL_TOL;
    std::unique_ptr<PieceBounds> pieces;  // built where the hulls first touch
    std::fill(m.tab_q.begin(), m.tab_q.end(), 0.0);
    const int64_t total = T.n[0] * T.n[1];
    for (int64_t idx = 0; idx < total; ++idx) {
      for (int j = 0; j < T.nq; ++j) m.tab_q[T.q[j]] = cell_centre(T, idx, j);
      fk_into(m, m.tab_q.data(), m.tab_o.data());
      const coal::Transform3s t1 = transform_of(m.geoms[p1], m.tab_o.data());
      const coal::Transform3s t2 = transform_of(m.geoms[p2], m.tab_o.data());
      m.dres.clear();
      cd(t1, t2, req, m.dres);
      req.updateGuess(m.dres);  // the next cell is a neighbour: GJK starts from this one's answer
      double d = m.dres.min_distance;
      if (T.sw_side == 0 && d < below + T.unit && (n_pieces(m, P.g1) || n_pieces(m, P.g2))) {  // the hulls touch
        if (!pieces) pieces.reset(new PieceBounds(m, P, req));
        d = std::max(d, pieces->lower(m, t1, t2));
      }
      const double v = std::floor((d - below) / T.unit);
      out[idx] = v >= 255.0 ? uint8_t(255) : (v >= 1.0 ? uint8_t(v) : uint8_t(0));
    }
    m.n_cell += total;
    return total;
  });
}

// out[t] = 1 if table t proves its pair apart at q, else 0 (tests: each proof checked against coal).
// Returns the number of tables, or -1 on error.
MPN_API int64_t mpn_pair_table_proves(void* h, const double* q, uint8_t* out) {
  return guarded([&] {
    const Model& m = *static_cast<Model*>(h);
    for (size_t t = 0; t < m.tabs.size(); ++t) out[t] = table_proves(m.tabs[t], q) ? 1 : 0;
    return int64_t(m.tabs.size());
  });
}

// How often the spheres flag each self pair over the n states Q (n, dof): out[i] = the fraction of
// the states at which self pair i's balls touch (self_balls_touch, tables aside; no narrowphase).
// Python gives tables only to pairs the spheres often leave to coal. Returns 0, or -1 on error.
MPN_API int64_t mpn_pair_flag_rates(void* h, const double* Q, int64_t n, int64_t dof, double* out) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    if (!m.ready || n < 1 || dof < 1) {
      g_error = "mpn_pair_flag_rates: pairs not set, or no states";
      return int64_t(-1);
    }
    std::fill(out, out + m.ns, 0.0);
    for (int64_t s = 0; s < n; ++s) {
      ++m.epoch;
      fk(m, Q + dof * s);
      place(m, m.g_joint, m.g_local, m.gc);
      for (int64_t i = 0; i < m.ns; ++i) out[i] += self_balls_touch(m, i, Q + dof * s, false) ? 1.0 : 0.0;
    }
    for (int64_t i = 0; i < m.ns; ++i) out[i] /= double(n);
    return int64_t(0);
  });
}

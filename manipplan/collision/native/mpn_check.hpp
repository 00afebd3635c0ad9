// The collision checks (part of mpnative.cpp's one translation unit, after mpn_setup.hpp): one
// state (the sphere tests, then coal on each flagged pair), a batch, a segment walk in a given
// order, the pruned segment walk (the same states and verdict, fewer states checked), counters.

namespace {

constexpr int SLACK_MISSES = 2;  // pruned_walk: state_slack calls skipping nothing before it stops asking

// The pruned segment walk's motion-bound terms (see mpn_segment_pruned)
struct Lin {
  int64_t q;  // configuration index of the joint
  double c;   // chain length (revolute) or 1 (prismatic) [m per rad or m per m]
  double w;   // how far the geometry and its balls reach from the centre (revolute), else 0
};

struct SegBounds {
  std::vector<int64_t> r0, g0, p0;  // CSR starts into r, g, p
  std::vector<Lin> r, g, p;         // rigid-group centres, geometry centres, self pairs (both branches)
  std::vector<double> Br, Bg, Bgb, Bp, Bpb;  // per segment: centre and ball bounds at s = 1
  std::vector<std::pair<int64_t, double>> near;  // state_slack's scratch
  std::vector<std::pair<int64_t, int64_t>> todo;  // mpn_segment_pruned's open intervals (reused)
};

// Self pair i's sphere test at the placed state (its geometries' bounding spheres, then their
// balls): true when they touch. With `tables`, a pair its cell table proves apart at q
// (table_free) does not touch, the balls not looked at.
inline bool self_balls_touch(Model& m, int64_t i, const double* q, bool tables) {
  const double* gc = m.gc.data();
  const double* bc = m.bc.data();
  const int64_t a = m.sp_a[i], c = m.sp_b[i];
  double dx = gc[3 * a] - gc[3 * c], dy = gc[3 * a + 1] - gc[3 * c + 1], dz = gc[3 * a + 2] - gc[3 * c + 2];
  double rr = m.g_r[a] + m.g_r[c] + EPS;
  if (dx * dx + dy * dy + dz * dz > rr * rr || (tables && table_free(m, i, q))) return false;
  place_balls(m, a);
  place_balls(m, c);
  for (int64_t ba = m.g_b0[a]; ba < m.g_b1[a]; ++ba) {
    dx = bc[3 * ba] - gc[3 * c];
    dy = bc[3 * ba + 1] - gc[3 * c + 1];
    dz = bc[3 * ba + 2] - gc[3 * c + 2];
    rr = m.b_r[ba] + m.g_r[c] + EPS;
    if (dx * dx + dy * dy + dz * dz > rr * rr) continue;
    for (int64_t bb = m.g_b0[c]; bb < m.g_b1[c]; ++bb) {
      dx = bc[3 * ba] - bc[3 * bb];
      dy = bc[3 * ba + 1] - bc[3 * bb + 1];
      dz = bc[3 * ba + 2] - bc[3 * bb + 2];
      rr = m.b_r[ba] + m.b_r[bb] + EPS;
      if (dx * dx + dy * dy + dz * dz <= rr * rr) return true;
    }
  }
  return false;
}

// The sphere tests of _kernels._state_flags, each flagged pair decided by coal at once (so the
// first colliding pair ends the state): returns true iff q is collision-free.
bool check_state(Model& m, const double* q) {
  ++m.n_states;
  ++m.epoch;
  fk_fast(m, q);
  place(m, m.g_joint, m.g_local, m.gc);
  place(m, m.r_joint, m.r_local, m.rc);
  const double* gc = m.gc.data();
  const double* bc = m.bc.data();
  // rigid group r vs obstacle k (the AABB test first: it clears most without a transform), then
  // the world pairs of that group and obstacle: the geometry's bounding sphere, its balls, coal
  bool flagged = false;
  for (int64_t r = 0; r < m.nr; ++r) {
    const double x = m.rc[3 * r], y = m.rc[3 * r + 1], z = m.rc[3 * r + 2];
    const double reach = m.r_r[r] + m.gpad + EPS;
    for (int64_t k = 0; k < m.no; ++k) {
      const int64_t s0 = m.rk_start[r * m.no + k], s1 = m.rk_start[r * m.no + k + 1];
      if (s0 == s1 || (m.cull && m.rk_off[r * m.no + k]) || aabb_clear(m, x, y, z, reach, k) ||
          obstacle_sd(m, x, y, z, k) - m.r_r[r] > m.gpad + EPS)
        continue;
      for (int64_t s = s0; s < s1; ++s) {
        const int64_t i = m.rk_pairs[s];
        if (m.cull && m.wp_off[i]) continue;
        const int64_t g = m.wp_g[i];
        const double mg = m.wp_pad[i] + EPS;
        if (aabb_clear(m, gc[3 * g], gc[3 * g + 1], gc[3 * g + 2], m.g_r[g] + mg, k) ||
            obstacle_sd(m, gc[3 * g], gc[3 * g + 1], gc[3 * g + 2], k) - m.g_r[g] > mg)
          continue;
        place_balls(m, g);
        for (int64_t b = m.g_b0[g]; b < m.g_b1[g]; ++b) {
          if (obstacle_sd(m, bc[3 * b], bc[3 * b + 1], bc[3 * b + 2], k) - m.b_r[b] <= mg) {
            flagged = true;
            if (exact(m, i)) return false;
            break;
          }
        }
      }
    }
  }
  for (int64_t i = 0; i < m.ns; ++i) {
    if (m.cull && m.sp_off[i]) continue;
    if (self_balls_touch(m, i, q, true)) {
      flagged = true;
      if (exact(m, m.nw + i)) return false;
    }
  }
  if (!flagged) ++m.n_free;
  return true;
}

}  // namespace

// 1 if q (the planning group's joint values) is collision-free, 0 if not, -1 on error.
MPN_API int64_t mpn_check(void* h, const double* q) {
  Model& m = *static_cast<Model*>(h);
  if (!m.ready) {
    g_error = "model not finished (mpn_model_set_pairs not called)";
    return -1;
  }
  // one state on its own (a planner's sample): the pairs' planes are from unrelated states and
  // would cost a support query each for little (UR5 states/s 0.8x with them); not asked, not moved
  struct Planes {
    Model& m;
    explicit Planes(Model& mm) : m(mm) { m.planes = false; }
    ~Planes() { m.planes = true; }
  } off{m};
  return guarded([&] { return int64_t(check_state(m, q)); });
}

// out[i] = 1/0 for each row of Q (n, dof); returns the number of free rows, -1 on error.
MPN_API int64_t mpn_check_batch(void* h, const double* Q, int64_t n, int64_t dof, uint8_t* out) {
  Model& m = *static_cast<Model*>(h);
  if (!m.ready) return -1;
  return guarded([&] {
    int64_t free = 0;
    for (int64_t i = 0; i < n; ++i) {
      out[i] = check_state(m, Q + dof * i) ? 1 : 0;
      free += out[i];
    }
    return free;
  });
}

// Walk the states a + d * order[i] / n for i in [start, norder): returns the first i whose state is
// in collision, norder if all are free, -1 on error. q is a (dof,) scratch buffer.
MPN_API int64_t mpn_segment(void* h, const double* a, const double* d, int64_t dof, double n,
                            const double* order, int64_t start, int64_t norder, double* q) {
  Model& m = *static_cast<Model*>(h);
  if (!m.ready) return -1;
  return guarded([&] {
    for (int64_t i = start; i < norder; ++i) {
      const double s = order[i] / n;
      for (int64_t k = 0; k < dof; ++k) q[k] = a[k] + d[k] * s;
      if (!check_state(m, q)) return i;
    }
    return norder;
  });
}

namespace {

// ---- the pruned segment walk ----------------------------------------------------------------
// The same states as mpn_segment (a + d * t / n, t = 0..n) and the same verdict, with fewer states
// checked: at each state checked free, the sphere tests' clearances and motion bounds give a
// radius in t within which every state passes the same sphere tests, so those states are free
// without being checked. Motion bound: along q(s) = a + s d, a point fixed in the frame of joint i
// moves by at most s * sum_j |d_j| D_j over the moving joints j above it (i included), with D_j
// the length of the kinematic chain from joint j's origin to the point for a revolute j (the
// point's distance to j's axis is at most that), 1 for a prismatic j, and unbounded (no pruning)
// when a prismatic joint lies between j and the point. A self pair counts only the joints of its
// two branches below their common ancestor (the joints above move both rigidly together).

constexpr double SEG_SLACK = 1e-9;  // [m] on every clearance: FK rounding between two evaluations
constexpr int64_t CULL_MIN_STATES = 4;  // shorter walks do not pay for cull_pairs
// coal on the pairs near contact (their hulls' distance, the meshes with a widened margin) only
// when it could skip at least this many states: below, it costs more than the states it saves
// (replays of the checks of 24 Panda / 18 UR5 MBM answers: 1 step 8.2 / 74.5 ms per answer,
// 4 steps 7.9 / 60.1 ms, never 8.0 / 60.6 ms; the same verdicts)
constexpr double NEAR_MIN_STEPS = 4.0;

// |translation| of joint k's placement in its parent's frame: how far k's origin lies from its
// parent's, whatever the parent's joint angle
inline double place_len(const Model& m, int64_t k) {
  const double* P = m.jplace.data() + 16 * k;
  return std::sqrt(P[3] * P[3] + P[7] * P[7] + P[11] * P[11]);
}

// The moving joints above `frame` (itself included) as bound terms for a point at distance `llen`
// from the frame's origin whose balls reach `w` beyond it; joints with skip[k] set are left out.
void chain_terms(const Model& m, int64_t frame, double llen, double w, const std::vector<char>* skip,
                 std::vector<Lin>& out) {
  constexpr double INF_ = std::numeric_limits<double>::infinity();
  double acc = 0.0;
  bool prismatic_below = false;
  for (int64_t k = frame; k > 0; k = m.parents[k]) {
    const int64_t t = m.jtype[k];
    if (t != JT_FIXED && !(skip && (*skip)[k])) {
      if (t == JT_REVOLUTE) out.push_back({m.jq[k], prismatic_below ? INF_ : acc + llen, w});
      else out.push_back({m.jq[k], 1.0, 0.0});
    }
    if (t == JT_PRISMATIC) prismatic_below = true;
    acc += place_len(m, k);
  }
}

// Length of the chain from joint `from`'s origin down to that of its ancestor `to` (placement
// translations); infinite when a prismatic joint on the way moves them apart (`from` itself
// counts only with `with_from`: a joint turning about its own origin does not move it).
double path_len(const Model& m, int64_t from, int64_t to, bool with_from) {
  double acc = 0.0;
  for (int64_t k = from; k != to && k > 0; k = m.parents[k]) {
    if ((with_from || k != from) && m.jtype[k] == JT_PRISMATIC) return std::numeric_limits<double>::infinity();
    acc += place_len(m, k);
  }
  return acc;
}

// A self pair's terms for the joints of one branch (frame fa; the joints above the other body's
// frame fo, marked in `above_o`, move both together and are left out). A revolute joint k of the
// branch turns the one body relative to the other: the distance of the two point sets changes by
// at most the angle times how far either body reaches from k's axis, as d(A, R B) = d(R^-1 A, B).
// So each term takes the smaller of chain_terms' bound (this branch's body, reaching from k up)
// and the other body's: the chain from k's origin down to the branches' common joint, up the
// other branch to its frame, its centre and its reach (`lo`, `wo`). Sums of such terms bound the
// motion coordinate by coordinate, as chain_terms' do. (On the UR5: the base and the upper arm,
// turned by the shoulder's joints, reach 0.1-0.2 m from those axes where the arm reaches ~0.6 m.)
void pair_terms(const Model& m, int64_t fa, double la, double wa, int64_t fo, double lo, double wo,
                const std::vector<char>& above_o, std::vector<Lin>& out) {
  const size_t first = out.size();
  chain_terms(m, fa, la, wa, &above_o, out);
  int64_t common = fa;  // the deepest joint above both frames (0: the world)
  while (common > 0 && !above_o[common]) common = m.parents[common];
  const double other = path_len(m, fo, common, true) + lo;
  size_t t = first;
  for (int64_t k = fa; k > 0 && t < out.size(); k = m.parents[k]) {
    if (m.jtype[k] == JT_FIXED || above_o[k]) continue;
    Lin& L = out[t++];  // chain_terms' term of joint k (the same walk)
    if (m.jtype[k] != JT_REVOLUTE) continue;
    const double c = path_len(m, k, common, false) + other;  // k's origin to the other body's centre
    if (!(c < L.c)) {
      if (c + wo < L.c + L.w) L.w = c + wo - L.c;
      continue;
    }
    const double cw = std::min(L.c + L.w, c + wo);
    L.c = c;
    L.w = cw - c;
  }
}

void build_seg_bounds(Model& m) {
  constexpr double INF_ = std::numeric_limits<double>::infinity();
  auto S = std::make_unique<SegBounds>();
  auto norm3 = [](const double* v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); };
  // how far a geometry's balls reach beyond its centre (in its joint's frame); unbounded if a
  // ball hangs on another joint
  std::vector<double> reach(m.ng, 0.0);
  for (int64_t g = 0; g < m.ng; ++g)
    for (int64_t b = m.g_b0[g]; b < m.g_b1[g]; ++b) {
      if (m.b_joint[b] != m.g_joint[g]) {
        reach[g] = INF_;
        break;
      }
      const double dv[3] = {m.b_local[3 * b] - m.g_local[3 * g], m.b_local[3 * b + 1] - m.g_local[3 * g + 1],
                            m.b_local[3 * b + 2] - m.g_local[3 * g + 2]};
      reach[g] = std::max(reach[g], norm3(dv));
    }
  for (int64_t g = 0; g < m.ng; ++g)  // the geometry itself lies within its bounding sphere
    if (reach[g] < INF_) reach[g] = std::max(reach[g], m.g_r[g]);
  for (int64_t r = 0; r < m.nr; ++r) {
    S->r0.push_back(int64_t(S->r.size()));
    chain_terms(m, m.r_joint[r], norm3(m.r_local.data() + 3 * r), 0.0, nullptr, S->r);
  }
  S->r0.push_back(int64_t(S->r.size()));
  for (int64_t g = 0; g < m.ng; ++g) {
    S->g0.push_back(int64_t(S->g.size()));
    chain_terms(m, m.g_joint[g], norm3(m.g_local.data() + 3 * g), reach[g], nullptr, S->g);
  }
  S->g0.push_back(int64_t(S->g.size()));
  std::vector<char> above_a(m.nj, 0), above_c(m.nj, 0);
  for (int64_t i = 0; i < m.ns; ++i) {
    const int64_t a = m.sp_a[i], c = m.sp_b[i];
    std::fill(above_a.begin(), above_a.end(), 0);
    std::fill(above_c.begin(), above_c.end(), 0);
    for (int64_t k = m.g_joint[a]; k > 0; k = m.parents[k]) above_a[k] = 1;
    for (int64_t k = m.g_joint[c]; k > 0; k = m.parents[k]) above_c[k] = 1;
    S->p0.push_back(int64_t(S->p.size()));
    const double la = norm3(m.g_local.data() + 3 * a), lc = norm3(m.g_local.data() + 3 * c);
    pair_terms(m, m.g_joint[a], la, reach[a], m.g_joint[c], lc, reach[c], above_c, S->p);
    pair_terms(m, m.g_joint[c], lc, reach[c], m.g_joint[a], la, reach[a], above_a, S->p);
  }
  S->p0.push_back(int64_t(S->p.size()));
  S->Br.assign(m.nr, 0.0);
  S->Bg.assign(m.ng, 0.0);
  S->Bgb.assign(m.ng, 0.0);
  S->Bp.assign(m.ns, 0.0);
  S->Bpb.assign(m.ns, 0.0);
  m.seg = std::move(S);
}

// sum |d_q| c (and |d_q| (c + w)) over terms [i0, i1); a joint that does not move adds nothing
inline void bound_of(const std::vector<Lin>& L, int64_t i0, int64_t i1, const double* d, double& B, double& Bb) {
  B = Bb = 0.0;
  for (int64_t i = i0; i < i1; ++i) {
    const double ad = std::abs(d[L[i].q]);
    if (ad > 0.0) {
      B += ad * L[i].c;
      Bb += ad * (L[i].c + L[i].w);
    }
  }
}

void seg_bounds_for(Model& m, const double* d) {
  SegBounds& S = *m.seg;
  double unused;
  for (int64_t r = 0; r < m.nr; ++r) bound_of(S.r, S.r0[r], S.r0[r + 1], d, S.Br[r], unused);
  for (int64_t g = 0; g < m.ng; ++g) bound_of(S.g, S.g0[g], S.g0[g + 1], d, S.Bg[g], S.Bgb[g]);
  for (int64_t i = 0; i < m.ns; ++i) bound_of(S.p, S.p0[i], S.p0[i + 1], d, S.Bp[i], S.Bpb[i]);
}

// True iff pair pid stays clear of contact within `delta` [m] more than its own margin at the
// current placements (coal's collision query with the margin widened by delta).
inline bool clear_by(Model& m, int64_t pid, double delta) {
  Pair& P = m.pairs[pid];
  coal::CollisionRequest req = P.req;
  req.security_margin += delta;
  req.distance_upper_bound = req.security_margin + 1e-6;
  const coal::Transform3s& t1 = placement(m, P.g1);
  const coal::Transform3s& t2 = placement(m, P.g2);
  if (P.h1 >= 0) {  // the hulls first, then the pieces (see exact)
    ++m.n_exact;
    if (hulls_apart(m, P, t1, t2, delta) || pieces_apart(m, P, t1, t2, delta)) return true;
  }
  if (has_witness(m, P) && witness_inside(m, P)) return false;  // in collision here
  m.res.clear();
  if (!P.cc) P.cc.reset(new coal::ComputeCollision(m.geoms[P.g1].g, m.geoms[P.g2].g));
  ++m.n_exact;
  (*P.cc)(t1, t2, req, m.res);
  return !m.res.isCollision();
}

// After check_state(m, q) returned true (so q's spheres are placed): an s-distance from q within
// which every state on the segment is free, at most `want` (the rest of the interval). Each pair:
// by its spheres' clearance and motion bound; a pair the spheres cannot clear (within its margin
// at q, e.g. two links whose balls always overlap) by coal with its margin widened by the motion
// that distance allows. 0 when some pair is too close for any.
double state_slack(Model& m, double want, double step) {
  const SegBounds& S = *m.seg;
  const double* gc = m.gc.data();
  const double* bc = m.bc.data();
  double s = want;
  std::vector<std::pair<int64_t, double>>& near = m.seg->near;  // (pair id, motion bound) for coal
  near.clear();
  // clearance c > 0 holds for s-distance c / B; a pair that does not move on this segment (B = 0:
  // a link that stays put and the world, or two links moved only together) is what it is at q,
  // free since check_state passed, even within its margin (a base link on its table)
  auto clear = [&s](double c, double B) {
    if (B <= 0.0) return true;
    if (!(c > 0.0)) return false;
    s = std::min(s, c / B);
    return true;
  };
  for (int64_t r = 0; r < m.nr; ++r) {
    const double x = m.rc[3 * r], y = m.rc[3 * r + 1], z = m.rc[3 * r + 2];
    for (int64_t k = 0; k < m.no; ++k) {
      const int64_t s0 = m.rk_start[r * m.no + k], s1 = m.rk_start[r * m.no + k + 1];
      if (s0 == s1 || (m.cull && m.rk_off[r * m.no + k])) continue;
      if (clear(obstacle_sd(m, x, y, z, k) - m.r_r[r] - m.gpad - EPS - SEG_SLACK, S.Br[r])) continue;
      for (int64_t j = s0; j < s1; ++j) {
        const int64_t i = m.rk_pairs[j];
        if (m.cull && m.wp_off[i]) continue;
        const int64_t g = m.wp_g[i];
        const double mg = m.wp_pad[i] + EPS + SEG_SLACK;
        if (clear(obstacle_sd(m, gc[3 * g], gc[3 * g + 1], gc[3 * g + 2], k) - m.g_r[g] - mg, S.Bg[g])) continue;
        place_balls(m, g);
        double cb = std::numeric_limits<double>::infinity();
        for (int64_t b = m.g_b0[g]; b < m.g_b1[g]; ++b)
          cb = std::min(cb, obstacle_sd(m, bc[3 * b], bc[3 * b + 1], bc[3 * b + 2], k) - m.b_r[b]);
        if (!clear(cb - mg, S.Bgb[g])) near.emplace_back(i, S.Bgb[g]);
      }
    }
  }
  for (int64_t i = 0; i < m.ns; ++i) {
    if (m.cull && m.sp_off[i]) continue;
    const int64_t a = m.sp_a[i], c = m.sp_b[i];
    double dx = gc[3 * a] - gc[3 * c], dy = gc[3 * a + 1] - gc[3 * c + 1], dz = gc[3 * a + 2] - gc[3 * c + 2];
    if (clear(std::sqrt(dx * dx + dy * dy + dz * dz) - m.g_r[a] - m.g_r[c] - EPS - SEG_SLACK, S.Bp[i])) continue;
    place_balls(m, a);
    place_balls(m, c);
    double cb = std::numeric_limits<double>::infinity();
    for (int64_t ba = m.g_b0[a]; ba < m.g_b1[a]; ++ba) {
      dx = bc[3 * ba] - gc[3 * c];
      dy = bc[3 * ba + 1] - gc[3 * c + 1];
      dz = bc[3 * ba + 2] - gc[3 * c + 2];
      const double t = std::sqrt(dx * dx + dy * dy + dz * dz) - m.b_r[ba] - m.g_r[c];
      if (t > 0.0) {  // ball ba clears c's bounding sphere (which holds c's balls)
        cb = std::min(cb, t);
        continue;
      }
      for (int64_t bb = m.g_b0[c]; bb < m.g_b1[c]; ++bb) {
        dx = bc[3 * ba] - bc[3 * bb];
        dy = bc[3 * ba + 1] - bc[3 * bb + 1];
        dz = bc[3 * ba + 2] - bc[3 * bb + 2];
        cb = std::min(cb, std::sqrt(dx * dx + dy * dy + dz * dz) - m.b_r[ba] - m.b_r[bb]);
      }
    }
    if (!clear(cb - EPS - SEG_SLACK, S.Bpb[i])) near.emplace_back(m.nw + i, S.Bpb[i]);
  }
  // the pairs near contact: first their hulls' distances (a clearance, as the spheres give),
  // then coal on the meshes for those the hulls cannot clear, for the distance the others allow
  // (not below NEAR_MIN_STEPS steps)
  if (!near.empty() && s < NEAR_MIN_STEPS * step) return 0.0;
  size_t keep = 0;
  for (size_t j = 0; j < near.size(); ++j) {
    const double c = hull_clearance(m, near[j].first);
    if (c > SEG_SLACK) {
      s = std::min(s, (c - SEG_SLACK) / near[j].second);  // B > 0: clear() let B = 0 pairs through
      continue;
    }
    near[keep++] = near[j];
  }
  near.resize(keep);
  if (!near.empty() && s < NEAR_MIN_STEPS * step) return 0.0;
  for (const auto& [pid, B] : near)
    if (!clear_by(m, pid, B * s + SEG_SLACK)) return 0.0;
  return s;
}

// After check_state(m, q) returned true for the segment's state at s-distance at most `span`
// from every other state of it: mark the sphere-level cells and pairs whose clearance at q exceeds
// their motion bound over `span` (clear on the whole segment, so their tests would pass at every
// state of it: skipping them changes no verdict) and turn the culling on. The same clearances as
// state_slack (SEG_SLACK included); a cell or pair that does not move (B = 0) stays as it is at q.
void cull_pairs(Model& m, double span) {
  const SegBounds& S = *m.seg;
  const double* gc = m.gc.data();
  const double* bc = m.bc.data();
  auto far = [span](double c, double B) { return c > 0.0 && c > B * span; };
  m.rk_off.assign(static_cast<size_t>(m.nr * m.no), 0);
  m.wp_off.assign(static_cast<size_t>(m.nw), 0);
  m.sp_off.assign(static_cast<size_t>(m.ns), 0);
  for (int64_t r = 0; r < m.nr; ++r) {
    const double x = m.rc[3 * r], y = m.rc[3 * r + 1], z = m.rc[3 * r + 2];
    for (int64_t k = 0; k < m.no; ++k) {
      const int64_t s0 = m.rk_start[r * m.no + k], s1 = m.rk_start[r * m.no + k + 1];
      if (s0 == s1) continue;
      if (far(obstacle_sd(m, x, y, z, k) - m.r_r[r] - m.gpad - EPS - SEG_SLACK, S.Br[r])) {
        m.rk_off[r * m.no + k] = 1;
        continue;
      }
      for (int64_t j = s0; j < s1; ++j) {
        const int64_t i = m.rk_pairs[j];
        const int64_t g = m.wp_g[i];
        const double mg = m.wp_pad[i] + EPS + SEG_SLACK;
        if (far(obstacle_sd(m, gc[3 * g], gc[3 * g + 1], gc[3 * g + 2], k) - m.g_r[g] - mg, S.Bg[g])) {
          m.wp_off[i] = 1;
          continue;
        }
        place_balls(m, g);
        double cb = std::numeric_limits<double>::infinity();
        for (int64_t b = m.g_b0[g]; b < m.g_b1[g]; ++b)
          cb = std::min(cb, obstacle_sd(m, bc[3 * b], bc[3 * b + 1], bc[3 * b + 2], k) - m.b_r[b]);
        if (far(cb - mg, S.Bgb[g])) m.wp_off[i] = 1;
      }
    }
  }
  for (int64_t i = 0; i < m.ns; ++i) {
    const int64_t a = m.sp_a[i], c = m.sp_b[i];
    double dx = gc[3 * a] - gc[3 * c], dy = gc[3 * a + 1] - gc[3 * c + 1], dz = gc[3 * a + 2] - gc[3 * c + 2];
    if (far(std::sqrt(dx * dx + dy * dy + dz * dz) - m.g_r[a] - m.g_r[c] - EPS - SEG_SLACK, S.Bp[i])) {
      m.sp_off[i] = 1;
      continue;
    }
    place_balls(m, a);
    place_balls(m, c);
    double cb = std::numeric_limits<double>::infinity();
    for (int64_t ba = m.g_b0[a]; ba < m.g_b1[a]; ++ba)
      for (int64_t bb = m.g_b0[c]; bb < m.g_b1[c]; ++bb) {
        dx = bc[3 * ba] - bc[3 * bb];
        dy = bc[3 * ba + 1] - bc[3 * bb + 1];
        dz = bc[3 * ba + 2] - bc[3 * bb + 2];
        cb = std::min(cb, std::sqrt(dx * dx + dy * dy + dz * dz) - m.b_r[ba] - m.b_r[bb]);
      }
    if (far(cb - EPS - SEG_SLACK, S.Bpb[i])) m.sp_off[i] = 1;
  }
  m.cull = true;
}

}  // namespace

// The states a + d * t / n, t = first..n (n >= 1; first 0, or 1 when the caller knows a is free:
// OMPL's motion validators assume the motion's start valid), coarse to fine (the middle of each
// open interval first), skipping those within the free radius of a state checked free
// (state_slack). Returns 1 if every state is free, 0 at the first state found in collision, -1 on
// error; *checked = the states checked.
namespace {

int64_t pruned_walk(Model& m, const double* a, const double* d, int64_t dof, int64_t n, int64_t first, double* q,
                    int64_t* checked);

}  // namespace

MPN_API int64_t mpn_segment_pruned(void* h, const double* a, const double* d, int64_t dof, int64_t n,
                                   int64_t first, double* q, int64_t* checked) {
  Model& m = *static_cast<Model*>(h);
  if (!m.ready) return -1;
  return guarded([&] { return pruned_walk(m, a, d, dof, n, first, q, checked); });
}

namespace {

// Python's float ((x + pi) % 2 pi) - pi (the sign of the divisor), as Robot.distance and
// Robot.wrap compute it for a continuous joint.
inline double wrap_pi(double x) {
  constexpr double PI = 3.141592653589793, TWO_PI = 6.283185307179586;
  double mod = std::fmod(x + PI, TWO_PI);
  if (mod != 0.0) {
    if (mod < 0.0) mod += TWO_PI;
  } else {
    mod = 0.0;
  }
  return mod - PI;
}

inline bool is_continuous(const Model& m, int64_t i) {
  return i < static_cast<int64_t>(m.continuous.size()) && m.continuous[i];
}

// The direction d = b - a of a segment (the short way round continuous joints) and its number of
// steps at `resolution`, max(1, ceil(|d| / resolution)) (see mpn_segment_between).
inline int64_t segment_steps(const Model& m, const double* a, const double* b, int64_t dof, double resolution,
                             double* d) {
  double s2 = 0.0;
  for (int64_t i = 0; i < dof; ++i) {
    double x = b[i] - a[i];
    if (is_continuous(m, i)) x = wrap_pi(x);
    d[i] = x;
    s2 += x * x;
  }
  return std::max<int64_t>(1, static_cast<int64_t>(std::ceil(std::sqrt(s2) / resolution)));
}

}  // namespace

// mpn_segment_pruned of the segment from a to b at `resolution` [rad]: d = b - a (the short way
// round for the joints marked continuous by mpn_model_set_continuous, as Robot.distance computes
// it: ((d + pi) mod 2 pi) - pi with Python's floor modulo) and n = max(1, ceil(|d| / resolution)),
// as SphereBroadphaseChecker.segment_valid computes them; *n_out = n.
MPN_API int64_t mpn_segment_between(void* h, const double* a, const double* b, int64_t dof, double resolution,
                                    int64_t first, double* q, int64_t* checked, int64_t* n_out) {
  Model& m = *static_cast<Model*>(h);
  if (!m.ready) return -1;
  return guarded([&] {
    if (!(resolution > 0.0)) {
      g_error = "mpn_segment_between: resolution must be > 0";
      return int64_t(-1);
    }
    m.seg_d.resize(static_cast<size_t>(dof));
    double* d = m.seg_d.data();
    const int64_t n = segment_steps(m, a, b, dof, resolution, d);
    *n_out = n;
    return pruned_walk(m, a, d, dof, n, first, q, checked);
  });
}

// The joints (configuration indices) whose segments go the short way round (mask[i] != 0).
MPN_API int64_t mpn_model_set_continuous(void* h, int64_t dof, const uint8_t* mask) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    m.continuous.assign(mask, mask + dof);
    return int64_t(0);
  });
}

namespace {

int64_t pruned_walk(Model& m, const double* a, const double* d, int64_t dof, int64_t n, int64_t first, double* q,
                    int64_t* checked) {
  {
    if (!m.seg) build_seg_bounds(m);
    seg_bounds_for(m, d);
    std::vector<std::pair<int64_t, int64_t>>& todo = m.seg->todo;  // open intervals [lo, hi] of t, a FIFO
    todo.clear();
    todo.emplace_back(first > 0 && n >= 1 ? int64_t(1) : int64_t(0), n);
    int64_t cnt = 0;
    bool slack_on = true;
    int misses = 0;
    struct Uncull {  // the culling lasts this walk only (also when it throws)
      Model& m;
      ~Uncull() { m.cull = false; }
    } uncull{m};
    for (size_t head = 0; head < todo.size(); ++head) {
      const int64_t lo = todo[head].first, hi = todo[head].second;
      const int64_t mid = lo + (hi - lo) / 2;
      const double s = double(mid) / double(n);
      for (int64_t k = 0; k < dof; ++k) q[k] = a[k] + d[k] * s;
      ++cnt;
      if (!check_state(m, q)) {
        *checked = cnt;
        return int64_t(0);
      }
      if (head == 0 && n >= CULL_MIN_STATES)  // the first state (the middle): cull for the rest
        cull_pairs(m, double(std::max(mid - lo, n - mid)) / double(n));
      int64_t k = 0;
      if (hi > lo && slack_on) {  // the states within k steps of mid are free
        const int64_t need = std::max(mid - lo, hi - mid);
        const double r = state_slack(m, double(need) / double(n), 1.0 / double(n)) * double(n);
        k = std::min<int64_t>(need, int64_t(std::floor(r)));
        // a walk whose slack skipped nothing SLACK_MISSES times in a row (pairs near contact all
        // along, as two UR5 links always are) checks the rest of its states without it
        misses = k > 0 ? 0 : misses + 1;
        if (misses >= SLACK_MISSES) slack_on = false;
      }
      if (mid - k - 1 >= lo) todo.emplace_back(lo, mid - k - 1);
      if (mid + k + 1 <= hi) todo.emplace_back(mid + k + 1, hi);
    }
    *checked = cnt;
    return int64_t(1);
  }
}

}  // namespace

// counters: out[0] states checked, out[1] exact pair calls, out[2] states the spheres cleared,
// out[3] exact pair calls the hull pre-test decided, out[4] of those, decided by the convex pieces,
// out[5] exact pair calls a witness vertex decided (collision), out[6] hull tests a separating
// plane decided (of out[3], and of the walk's clear_by), out[7] self-pair tests a cell table
// decided (mpn_tables.hpp), out[8] cells evaluated
MPN_API void mpn_counters(void* h, int64_t* out) {
  const Model& m = *static_cast<Model*>(h);
  out[0] = m.n_states;
  out[1] = m.n_exact;
  out[2] = m.n_free;
  out[3] = m.n_hull;
  out[4] = m.n_piece;
  out[5] = m.n_witness;
  out[6] = m.n_plane;
  out[7] = m.n_table;
  out[8] = m.n_cell;
}

// The checker's model (part of mpnative.cpp's one translation unit, included by it after the coal
// and standard headers; not compiled alone): its tables (kinematics, spheres, obstacles, coal
// geometries, pairs), forward kinematics, geometry placements, the obstacles' signed distances
// and AABBs, the exact pair query (coal, as pin.computeCollision) and the C ABI's error guard.

namespace {

constexpr int JT_FIXED = 0, JT_REVOLUTE = 1, JT_PRISMATIC = 2;
constexpr int OB_BOX = 0, OB_SPHERE = 1, OB_CYLINDER = 2;  // else capsule
constexpr double EPS = 1e-7;  // [m] as _kernels.EPS

thread_local std::string g_error;

// The GJK/EPA settings collision and distance requests share (coal::QueryRequest), from a row of
// the request tables Python builds: d[2..3] tolerances, i[2..8] iterations, variants, guesses.
void set_query_fields(coal::QueryRequest& r, const double* d, const int64_t* i) {
  r.gjk_tolerance = d[2];
  r.epa_tolerance = d[3];
  r.gjk_max_iterations = static_cast<size_t>(i[2]);
  r.epa_max_iterations = static_cast<size_t>(i[3]);
  r.gjk_variant = static_cast<coal::GJKVariant>(i[4]);
  r.gjk_convergence_criterion = static_cast<coal::GJKConvergenceCriterion>(i[5]);
  r.gjk_convergence_criterion_type = static_cast<coal::GJKConvergenceCriterionType>(i[6]);
  r.gjk_initial_guess = static_cast<coal::GJKInitialGuess>(i[7]);
  COAL_COMPILER_DIAGNOSTIC_PUSH
  COAL_COMPILER_DIAGNOSTIC_IGNORED_DEPRECECATED_DECLARATIONS
  r.enable_cached_gjk_guess = i[8] != 0;
  COAL_COMPILER_DIAGNOSTIC_POP
}

struct Placed {
  int64_t joint;
  double M[16];  // joint -> geometry, row-major 4x4
  const coal::CollisionGeometry* g;  // owned by the caller's pin.GeometryModel
};

struct Pair {
  int64_t g1, g2;  // geometry indices (pin order: first, second)
  coal::CollisionRequest req;
  std::unique_ptr<coal::ComputeCollision> cc;
  // the convex-hull pre-test (mpn_model_set_pair_hulls): the geometries standing for g1 and g2 (a
  // mesh's hull, placed as the mesh; else the geometry itself), -1 where the pair has none; its
  // request is req with a slightly larger security margin, so "hulls free" implies "meshes free"
  int64_t h1 = -1, h2 = -1;
  double hpad = 0.0;  // [m] the widening: hull distances are trusted down to hpad
  coal::CollisionRequest hreq;
  std::unique_ptr<coal::ComputeCollision> hcc;
  coal::DistanceRequest hdreq;  // the hulls' distance (the pruned segment walk's clearance)
  std::unique_ptr<coal::ComputeDistance> hcd;
  // pieces_apart's GJK warm starts, one per (piece, piece or hull) it tests (allocated at its first use)
  std::vector<coal::Vec3s> pdir;
  std::vector<coal::support_func_guess_t> psup;
  std::vector<std::unique_ptr<coal::ComputeCollision>> pcc;  // and their collision functors
  // the collision witness (mpn_model_set_witnesses): a world pair of a robot mesh (geometry wg)
  // and a primitive obstacle (kernel obstacle wk, the same solid as the pair's geometry), -1: none
  int64_t wg = -1, wk = -1;
  // hulls_apart's separating plane (plane_apart): a unit normal sep_n in the frame of shape
  // `sep_big` (1: h1, 2: h2; 0: no plane now), that shape lying where n . x >= sep_ext; the other
  // is tested against it. sep_ok: -1 not looked at, 0 the pair's shapes do not qualify, 1 they
  // do; sep_large: the side whose support costs more (the one the plane is kept in)
  int sep_big = 0, sep_ok = -1, sep_large = 1;
  coal::Vec3s sep_n = coal::Vec3s(1.0, 0.0, 0.0);
  double sep_ext = 0.0;
  int sep_hint = 0;  // the other side's last support vertex (a hull's hill climbing starts there)
};

// A convex piece of a mesh (mpn_model_set_pieces): the hull of some of its triangles, placed as
// the mesh (geometry `geom`, added by mpn_model_add_geoms), with a bounding sphere (c, r) in the
// mesh's frame. A mesh's pieces hold all its triangles between them.
struct Piece {
  int64_t geom;
  double c[3];
  double r;
};

// A self pair's cell table (mpn_model_set_pair_tables): the one or two joints that set the pair's
// relative pose, a grid over their values and, per cell, a lower bound of the pair's distance at
// the cell's centre (see mpn_tables.hpp). The cells are the caller's memory, shared by the models
// of one robot.
struct PairTable {
  int64_t sp = -1;                // the self pair
  int nq = 0;                     // joints: 1 or 2
  int64_t q[2] = {0, 0};          // their configuration indices
  double lo[2] = {0.0, 0.0};      // cell c of joint j covers [lo + c w, lo + (c + 1) w)
  double w[2] = {1.0, 1.0};
  int64_t n[2] = {1, 1};          // cells per joint
  bool periodic[2] = {false, false};  // a revolute joint taken modulo 2 pi (n w = 2 pi)
  double L[2] = {0.0, 0.0};       // [m per rad or m] the pair's motion bound per joint
  double unit = 0.0;              // [m] a cell's value v stands for a distance beyond the margin >= v unit
  // a swept side (1: the pair's first geometry, 2: its second; 0: none) stands as geometry sw_geom:
  // its hull swept about the joint that turns it, within sw_sag of the swept volume (tables.py)
  int sw_side = 0;
  int64_t sw_geom = -1;
  double sw_sag = 0.0;
  const uint8_t* cell = nullptr;  // n[0] n[1] values, row-major
};

struct DPair {
  int64_t g1, g2;
  coal::DistanceRequest req;
  std::unique_ptr<coal::ComputeDistance> cd;
};

template <class T>
std::vector<T> copy(const T* p, int64_t n) {
  return n > 0 ? std::vector<T>(p, p + n) : std::vector<T>();
}

struct Cert;
struct SegBounds;
struct Background;

struct Model {
  // kinematics (see broadphase.kinematic_arrays)
  int64_t nj = 0;
  std::vector<int64_t> parents, jtype, jq;
  std::vector<double> jplace, jaxis;  // (nj,4,4), (nj,3)
  std::vector<double> jfast;          // (nj, FK_ROW): fk_fast's per-joint terms (set_fast_fk)
  // spheres (see broadphase.SphereModel)
  int64_t ng = 0, nb = 0, nr = 0, no = 0, nw = 0, ns = 0;
  std::vector<int64_t> g_joint, b_joint, g_b0, g_b1, g_grp, r_joint, otype, wp_g, wp_k, sp_a, sp_b;
  std::vector<double> g_local, g_r, b_local, b_r, r_local, r_r, oinv, oparam, wp_pad;
  std::vector<double> oaabb;  // (no, 6): world AABB of each obstacle (lo, hi), for a cheap pre-test
  double gpad = 0.0;
  // exact geometry (pin geometry order) and pairs (pair id order: world pairs, then self pairs)
  std::vector<Placed> geoms;
  std::vector<Pair> pairs;
  // convex pieces of meshes (mpn_model_set_pieces): geometry g's are pieces[pc0[g] .. pc0[g + 1])
  // (pc0 empty: none)
  std::vector<int64_t> pc0;
  std::vector<Piece> pieces;
  // witness vertices of meshes (mpn_model_set_witnesses): geometry g's are wv[3 wv0[g] .. 3 wv0[g + 1])
  // in its frame (wv0 empty: none)
  std::vector<int64_t> wv0;
  std::vector<double> wv;
  // scratch
  std::vector<double> oMi, gc, bc, rc;
  std::vector<int64_t> rk_start, rk_pairs;  // world pairs by (group, obstacle): CSR
  std::vector<coal::Transform3s> oMg;
  std::vector<uint64_t> placed_at, balls_at;
  uint64_t epoch = 0;
  coal::CollisionResult res;
  std::vector<DPair> dpairs;  // distance queries (pin.computeDistance), by the caller's pair index
  coal::DistanceResult dres;
  // counters: states checked, pair narrowphase calls, states decided by the spheres alone, pair
  // calls decided by the hull pre-test alone
  int64_t n_states = 0, n_exact = 0, n_free = 0, n_hull = 0, n_piece = 0, n_witness = 0, n_plane = 0;
  // self-pair cell tables (mpn_tables.hpp): sp_tab[i] = self pair i's index into tabs, or -1;
  // tab_q, tab_o: scratch (a cell centre's configuration and FK); n_table: pair tests a table
  // decided, n_cell: cells evaluated
  std::vector<int32_t> sp_tab;
  std::vector<PairTable> tabs;
  std::vector<double> tab_q, tab_o;
  int64_t n_table = 0, n_cell = 0;
  coal::details::ShapeSupportData sup_data;  // plane_apart's scratch for coal's support function
  std::vector<coal::Vec3s> piece_w;  // pieces_apart's scratch: the world centres of side 2's pieces
  bool planes = true;  // hulls_apart's separating planes in use (off for a single state: mpn_check)
  // the pruned segment walk's culled pairs (cull_pairs): while `cull` is set, the sphere tests
  // skip the (rigid group, obstacle) cells, world pairs and self pairs marked here, which the
  // first checked state's clearances and the segment's motion bounds prove clear on all of it
  bool cull = false;
  std::vector<uint8_t> rk_off, wp_off, sp_off;
  std::vector<uint8_t> continuous;  // per configuration index: a continuous joint (mpn_segment_between)
  std::vector<double> seg_d;        // mpn_segment_between's direction
  bool ready = false;
  std::unique_ptr<SegBounds> seg;  // the pruned segment walk's motion-bound tables (built at its first use)
  std::unique_ptr<Cert> cert;  // the certified search's tables (mpn_cert_set_tables)
  std::unique_ptr<Background> bg;  // a call running on its own thread (mpn_clearance_start)
  ~Model();
};

// True when self pair i's cell table proves it apart at q (mpn_tables.hpp)
bool table_free(Model& m, int64_t i, const double* q);

// out = A * B for rigid transforms stored as row-major 4x4 (the last row is [0 0 0 1]).
inline void compose(const double* A, const double* B, double* out) {
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 4; ++b) {
      double acc = 0.0;
      for (int k = 0; k < 4; ++k) acc += A[4 * a + k] * B[4 * k + b];
      out[4 * a + b] = acc;
    }
  out[12] = out[13] = out[14] = 0.0;
  out[15] = 1.0;
}

// FK of configuration q into o (nj row-major 4x4 world placements of the joints)
inline void fk_into(const Model& m, const double* q, double* o) {
  const double* P = m.jplace.data();
  for (int a = 0; a < 16; ++a) o[a] = (a % 5 == 0) ? 1.0 : 0.0;
  double Mm[16], L[16];
  for (int64_t j = 1; j < m.nj; ++j) {
    const double* op = o + 16 * m.parents[j];
    const double* jp = P + 16 * j;
    double* oj = o + 16 * j;
    const int64_t t = m.jtype[j];
    if (t == JT_FIXED) {
      compose(op, jp, oj);
      continue;
    }
    for (int a = 0; a < 16; ++a) Mm[a] = (a % 5 == 0) ? 1.0 : 0.0;
    const double* ax = m.jaxis.data() + 3 * j;
    if (t == JT_REVOLUTE) {
      const double th = q[m.jq[j]];
      const double x = ax[0], y = ax[1], z = ax[2];
      const double c = std::cos(th), s = std::sin(th), C = 1.0 - c;
      Mm[0] = c + x * x * C;
      Mm[1] = x * y * C - z * s;
      Mm[2] = x * z * C + y * s;
      Mm[4] = y * x * C + z * s;
      Mm[5] = c + y * y * C;
      Mm[6] = y * z * C - x * s;
      Mm[8] = z * x * C - y * s;
      Mm[9] = z * y * C + x * s;
      Mm[10] = c + z * z * C;
    } else if (t == JT_PRISMATIC) {
      const double d = q[m.jq[j]];
      Mm[3] = ax[0] * d;
      Mm[7] = ax[1] * d;
      Mm[11] = ax[2] * d;
    }
    compose(jp, Mm, L);
    compose(op, L, oj);
  }
}

inline void fk(Model& m, const double* q) { fk_into(m, q, m.oMi.data()); }

// fk_fast's terms per joint j (placement P = [Rp tp], unit axis a): revolute, P * Rot(a, th) =
// [A0 + cos(th) A1 + sin(th) A2, tp] with A0 = Rp a a^T, A1 = Rp - A0, A2 = Rp [a]x (Rodrigues);
// prismatic, P * Trans(a d) = [Rp, tp + d Rp a]; fixed, P. Row layout: A0, A1, A2 (3x3 row-major
// each; fixed and prismatic: Rp in A1), tp, Rp a.
constexpr int FK_ROW = 33;

inline void set_fast_fk(Model& m) {
  m.jfast.assign(static_cast<size_t>(FK_ROW * std::max<int64_t>(m.nj, 1)), 0.0);
  for (int64_t j = 0; j < m.nj; ++j) {
    const double* P = m.jplace.data() + 16 * j;
    const double* ax = m.jaxis.data() + 3 * j;
    double* f = m.jfast.data() + FK_ROW * j;
    const double K[9] = {0.0, -ax[2], ax[1], ax[2], 0.0, -ax[0], -ax[1], ax[0], 0.0};  // [a]x
    for (int r = 0; r < 3; ++r) {
      const double* R = P + 4 * r;  // row r of Rp
      const double ra = R[0] * ax[0] + R[1] * ax[1] + R[2] * ax[2];
      for (int c = 0; c < 3; ++c) {
        const bool rev = m.jtype[j] == JT_REVOLUTE;
        const double a0 = rev ? ra * ax[c] : 0.0;
        f[3 * r + c] = a0;
        f[9 + 3 * r + c] = R[c] - a0;
        f[18 + 3 * r + c] = rev ? R[0] * K[c] + R[1] * K[3 + c] + R[2] * K[6 + c] : 0.0;
      }
      f[27 + r] = R[3];
      f[30 + r] = ra;
    }
  }
}

// The FK of fk_into with fewer operations (the terms of set_fast_fk; the same placements up to
// round-off): for the collision checks (check_state), where coal decides at the placements. The
// certified search, the clearance and the tables keep fk_into, whose operations the Python
// search repeats to the bit.
// Joint j's placement in its parent's frame at q from its set_fast_fk terms f: rotation L
// (row-major) and translation tl.
inline void joint_local(const Model& m, int64_t j, const double* f, const double* q, double* L, double* tl) {
  const int64_t t = m.jtype[j];
  if (t == JT_REVOLUTE) {
    const double th = q[m.jq[j]];
    const double c = std::cos(th), s = std::sin(th);
    for (int k = 0; k < 9; ++k) L[k] = f[k] + c * f[9 + k] + s * f[18 + k];
    tl[0] = f[27], tl[1] = f[28], tl[2] = f[29];
  } else {
    for (int k = 0; k < 9; ++k) L[k] = f[9 + k];
    const double d = t == JT_PRISMATIC ? q[m.jq[j]] : 0.0;
    for (int k = 0; k < 3; ++k) tl[k] = f[27 + k] + d * f[30 + k];
  }
}

inline void fk_fast(Model& m, const double* q) {
  double* o = m.oMi.data();
  for (int a = 0; a < 16; ++a) o[a] = (a % 5 == 0) ? 1.0 : 0.0;
  const double* F = m.jfast.data();
  for (int64_t j = 1; j < m.nj; ++j) {
    const double* op = o + 16 * m.parents[j];
    const double* f = F + FK_ROW * j;
    double* oj = o + 16 * j;
    double L[9], tl[3];
    joint_local(m, j, f, q, L, tl);
    for (int a = 0; a < 3; ++a) {
      const double p0 = op[4 * a], p1 = op[4 * a + 1], p2 = op[4 * a + 2];
      oj[4 * a] = p0 * L[0] + p1 * L[3] + p2 * L[6];
      oj[4 * a + 1] = p0 * L[1] + p1 * L[4] + p2 * L[7];
      oj[4 * a + 2] = p0 * L[2] + p1 * L[5] + p2 * L[8];
      oj[4 * a + 3] = p0 * tl[0] + p1 * tl[1] + p2 * tl[2] + op[4 * a + 3];
    }
    oj[12] = oj[13] = oj[14] = 0.0;
    oj[15] = 1.0;
  }
}

inline void place(const Model& m, const std::vector<int64_t>& joint, const std::vector<double>& local,
                  std::vector<double>& out) {
  const double* o = m.oMi.data();
  for (size_t i = 0; i < joint.size(); ++i) {
    const double* T = o + 16 * joint[i];
    const double x = local[3 * i], y = local[3 * i + 1], z = local[3 * i + 2];
    for (int a = 0; a < 3; ++a) out[3 * i + a] = T[4 * a] * x + T[4 * a + 1] * y + T[4 * a + 2] * z + T[4 * a + 3];
  }
}

// Signed distance (<= 0 inside) of the world point (px, py, pz) to a solid primitive of type t
// (box, sphere, cylinder, else capsule; parameters p) whose inverse pose is I (as _kernels._obstacle_sd).
inline double prim_sd(int64_t t, const double* I, const double* p, double px, double py, double pz) {
  const double x = I[0] * px + I[1] * py + I[2] * pz + I[3];
  const double y = I[4] * px + I[5] * py + I[6] * pz + I[7];
  const double z = I[8] * px + I[9] * py + I[10] * pz + I[11];
  if (t == OB_BOX) {
    const double qx = std::abs(x) - p[0], qy = std::abs(y) - p[1], qz = std::abs(z) - p[2];
    const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0), oz = std::max(qz, 0.0);
    return std::sqrt(ox * ox + oy * oy + oz * oz) + std::min(std::max(qx, std::max(qy, qz)), 0.0);
  }
  if (t == OB_SPHERE) return std::sqrt(x * x + y * y + z * z) - p[0];
  if (t == OB_CYLINDER) {
    const double dr = std::sqrt(x * x + y * y) - p[0], dz = std::abs(z) - p[1];
    const double a = std::max(dr, 0.0), b = std::max(dz, 0.0);
    return std::sqrt(a * a + b * b) + std::min(std::max(dr, dz), 0.0);
  }
  const double hz = p[1];
  const double zc = std::min(std::max(z, -hz), hz);
  const double dz = z - zc;
  return std::sqrt(x * x + y * y + dz * dz) - p[0];
}

inline double obstacle_sd(const Model& m, double px, double py, double pz, int64_t k) {
  return prim_sd(m.otype[k], m.oinv.data() + 16 * k, m.oparam.data() + 3 * k, px, py, pz);
}

// World AABB of obstacle k (a superset of the solid): its local box, cylinder or capsule extents
// through the obstacle's pose (the inverse of oinv[k]).
void obstacle_aabb(const Model& m, int64_t k, double* out) {
  const double* I = m.oinv.data() + 16 * k;
  const double* p = m.oparam.data() + 3 * k;
  double h[3];
  const int64_t t = m.otype[k];
  if (t == OB_BOX) {
    h[0] = p[0], h[1] = p[1], h[2] = p[2];
  } else if (t == OB_SPHERE) {
    h[0] = h[1] = h[2] = p[0];
  } else if (t == OB_CYLINDER) {
    h[0] = h[1] = p[0], h[2] = p[1];
  } else {  // capsule
    h[0] = h[1] = p[0], h[2] = p[1] + p[0];
  }
  // pose = inverse of I: R = I_R^T, c = -I_R^T I_t
  for (int a = 0; a < 3; ++a) {
    double c = 0.0, e = 0.0;
    for (int b = 0; b < 3; ++b) {
      c -= I[4 * b + a] * I[4 * b + 3];
      e += std::abs(I[4 * b + a]) * h[b];
    }
    e = e * (1.0 + 1e-12) + 1e-12;
    out[a] = c - e;
    out[3 + a] = c + e;
  }
}

// True iff the ball (x, r) is farther than `margin` from obstacle k's world AABB (so from k).
inline bool aabb_clear(const Model& m, double x, double y, double z, double r, int64_t k) {
  const double* A = m.oaabb.data() + 6 * k;
  const double dx = std::max(std::max(A[0] - x, x - A[3]), 0.0);
  const double dy = std::max(std::max(A[1] - y, y - A[4]), 0.0);
  const double dz = std::max(std::max(A[2] - z, z - A[5]), 0.0);
  return dx * dx + dy * dy + dz * dz > r * r;
}

// The world centres of balls [i0, i1): centre i is local[3 i ..] in the frame of joint joint[i],
// through that joint's placement in oMi, into out[3 i ..] (the checker's and the certified tables').
inline void place_ball_range(const double* oMi, const int64_t* joint, const double* local, double* out, int64_t i0,
                             int64_t i1) {
  for (int64_t i = i0; i < i1; ++i) {
    const double* T = oMi + 16 * joint[i];
    const double x = local[3 * i], y = local[3 * i + 1], z = local[3 * i + 2];
    for (int a = 0; a < 3; ++a) out[3 * i + a] = T[4 * a] * x + T[4 * a + 1] * y + T[4 * a + 2] * z + T[4 * a + 3];
  }
}

inline void place_balls(Model& m, int64_t g) {
  if (m.balls_at[g] == m.epoch) return;
  place_ball_range(m.oMi.data(), m.b_joint.data(), m.b_local.data(), m.bc.data(), m.g_b0[g], m.g_b1[g]);
  m.balls_at[g] = m.epoch;
}

// geometry G's world placement from the joints' placements oMi (see fk_into)
inline coal::Transform3s transform_of(const Placed& G, const double* oMi) {
  const double* T = oMi + 16 * G.joint;
  coal::Matrix3s R;
  coal::Vec3s t;
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      double acc = 0.0;
      for (int k = 0; k < 3; ++k) acc += T[4 * a + k] * G.M[4 * k + b];
      R(a, b) = acc;
    }
    t[a] = T[4 * a] * G.M[3] + T[4 * a + 1] * G.M[7] + T[4 * a + 2] * G.M[11] + T[4 * a + 3];
  }
  return coal::Transform3s(R, t);
}

inline const coal::Transform3s& placement(Model& m, int64_t g) {
  if (m.placed_at[g] != m.epoch) {
    m.oMg[g] = transform_of(m.geoms[g], m.oMi.data());
    m.placed_at[g] = m.epoch;
  }
  return m.oMg[g];
}

// ---- the separating plane: a cheap first try of hulls_apart ------------------------------------
// Two convex shapes the previous query of the pair found apart are, at a nearby state, usually
// still apart along (nearly) the same direction. A plane proves it with one support query on one
// side: if max over shape S of n . x is below min over shape L of n . x (kept with the plane, in
// L's frame) less the margin, the shapes are farther apart than the margin. L is the side whose
// support costs more (the hull with more vertices; a hull rather than a primitive), so a state
// pays for the cheaper one. A hull's support is coal's own (hill climbing on its vertex graph, as
// in GJK), so the plane trusts nothing the hull pre-test did not; a primitive's is in closed form
// (support_value). The plane is the GJK
// direction of the pair's last coal query that found the shapes apart; a state it does not prove
// goes to coal as before (whose answer gives the next plane). So the plane changes the cost, never
// a verdict: it proves only what is true (rounding: ~1e-15 m against the 10 um hpad).

inline const coal::ShapeBase* plane_shape(const Model& m, int64_t g) {
  const coal::CollisionGeometry* c = m.geoms[g].g;
  if (c == nullptr || c->getObjectType() != coal::OT_GEOM) return nullptr;
  switch (c->getNodeType()) {  // the shapes support_value knows
    case coal::GEOM_CONVEX:
      return dynamic_cast<const coal::ConvexBase*>(c) != nullptr ? static_cast<const coal::ShapeBase*>(c) : nullptr;
    case coal::GEOM_BOX:
    case coal::GEOM_SPHERE:
    case coal::GEOM_CAPSULE:
    case coal::GEOM_CYLINDER:
    case coal::GEOM_CONE:
    case coal::GEOM_ELLIPSOID:
      return static_cast<const coal::ShapeBase*>(c);
    default:
      return nullptr;
  }
}

// How much a support query on the shape costs, roughly: a hull's vertex count, else 0.
inline unsigned support_cost(const coal::ShapeBase& s) {
  return s.getNodeType() == coal::GEOM_CONVEX ? static_cast<const coal::ConvexBase&>(s).num_points : 0u;
}

// max over the shape of d . x in its own frame: a hull's by coal's support function (its vertices;
// hint: where the hill climbing starts), a primitive's in closed form (coal's own support functions
// leave a sphere's or a capsule's radius to GJK's inflation, so they are not asked)
inline double support_value(Model& m, const coal::ShapeBase& s, const coal::Vec3s& d, int& hint) {
  using std::abs;
  using std::sqrt;
  switch (s.getNodeType()) {
    case coal::GEOM_CONVEX: {
      coal::Vec3s sup;
      coal::details::getShapeSupport<coal::details::SupportOptions::NoSweptSphere>(
          &static_cast<const coal::ConvexBase&>(s), d, sup, hint, m.sup_data);
      return d.dot(sup);
    }
    case coal::GEOM_BOX: {
      const coal::Vec3s& h = static_cast<const coal::Box&>(s).halfSide;
      return h[0] * abs(d[0]) + h[1] * abs(d[1]) + h[2] * abs(d[2]);
    }
    case coal::GEOM_SPHERE:
      return static_cast<const coal::Sphere&>(s).radius * d.norm();
    case coal::GEOM_CAPSULE: {
      const auto& c = static_cast<const coal::Capsule&>(s);
      return c.halfLength * abs(d[2]) + c.radius * d.norm();
    }
    case coal::GEOM_CYLINDER: {
      const auto& c = static_cast<const coal::Cylinder&>(s);
      return c.radius * sqrt(d[0] * d[0] + d[1] * d[1]) + c.halfLength * abs(d[2]);
    }
    case coal::GEOM_CONE: {  // apex at +halfLength, base disc of `radius` at -halfLength
      const auto& c = static_cast<const coal::Cone&>(s);
      return std::max(c.halfLength * d[2], -c.halfLength * d[2] + c.radius * sqrt(d[0] * d[0] + d[1] * d[1]));
    }
    case coal::GEOM_ELLIPSOID: {
      const coal::Vec3s& r = static_cast<const coal::Ellipsoid&>(s).radii;
      return sqrt(r[0] * r[0] * d[0] * d[0] + r[1] * r[1] * d[1] * d[1] + r[2] * r[2] * d[2] * d[2]);
    }
    default:
      return std::numeric_limits<double>::infinity();  // (plane_shape lets no other shape through)
  }
}

inline bool plane_qualifies(const Model& m, Pair& P) {
  if (P.sep_ok < 0) {
    const coal::ShapeBase* a = plane_shape(m, P.h1);
    const coal::ShapeBase* b = plane_shape(m, P.h2);
    bool ok = a != nullptr && b != nullptr;
    for (const coal::ShapeBase* x : {a, b})  // hulls with vertices, shapes without a swept sphere
      if (ok) {
        const bool hull = x->getNodeType() == coal::GEOM_CONVEX;
        const auto* c = hull ? static_cast<const coal::ConvexBase*>(x) : nullptr;
        ok = (!hull || (c->points && c->num_points > 0)) && x->getSweptSphereRadius() == 0.0;
      }
    P.sep_ok = ok;
    P.sep_big = 0;
    if (ok) P.sep_large = support_cost(*a) >= support_cost(*b) ? 1 : 2;
  }
  return P.sep_ok == 1;
}

// The plane's test: true iff shape S lies below L's plane by more than `margin`.
inline bool plane_apart(Model& m, Pair& P, const coal::Transform3s& t1, const coal::Transform3s& t2, double margin) {
  if (P.sep_big == 0) return false;
  const bool big1 = P.sep_big == 1;
  const coal::Transform3s& tb = big1 ? t1 : t2;
  const coal::Transform3s& ts = big1 ? t2 : t1;
  const coal::Vec3s nw = tb.getRotation() * P.sep_n;  // the normal in the world
  const coal::Vec3s ns = ts.getRotation().transpose() * nw;  // and in S's frame
  const double hi = support_value(m, *plane_shape(m, big1 ? P.h2 : P.h1), ns, P.sep_hint) + nw.dot(ts.getTranslation());
  return hi < P.sep_ext + nw.dot(tb.getTranslation()) - margin;
}

// After coal found P's shapes apart (m.res holds its answer): the plane of its GJK direction
// (frame of h1, between the shapes), kept if it proves the separation here (either sign).
inline void update_plane(Model& m, Pair& P, const coal::Transform3s& t1, const coal::Transform3s& t2,
                         double margin) {
  const coal::Vec3s& v = m.res.cached_gjk_guess;
  const double len = v.norm();
  P.sep_big = 0;
  if (!(len > 1e-12) || !std::isfinite(len)) return;
  const int big = P.sep_large;
  coal::Vec3s n = v / len;  // frame of h1
  if (big == 2) n = t2.getRotation().transpose() * (t1.getRotation() * n);
  const coal::ShapeBase& L = *plane_shape(m, big == 1 ? P.h1 : P.h2);
  for (const double sign : {1.0, -1.0}) {
    P.sep_big = big;
    P.sep_n = sign * n;
    int hint = 0;
    P.sep_ext = -support_value(m, L, -P.sep_n, hint);  // min over L of n . x
    if (plane_apart(m, P, t1, t2, margin)) return;
  }
  P.sep_big = 0;
}

// True iff pair P's hulls (it has them: P.h1 >= 0) are apart by more than its padded margin
// widened by delta [m] at placements t1, t2: then its meshes are too. The pair's separating plane
// first (plane_apart; in walks and batches, whose states follow each other), then coal.
inline bool hulls_apart(Model& m, Pair& P, const coal::Transform3s& t1, const coal::Transform3s& t2,
                        double delta) {
  const bool planes = m.planes && plane_qualifies(m, P);
  if (planes && plane_apart(m, P, t1, t2, P.hreq.security_margin + delta)) {
    ++m.n_plane;
    return true;
  }
  if (!P.hcc) P.hcc.reset(new coal::ComputeCollision(m.geoms[P.h1].g, m.geoms[P.h2].g));
  m.res.clear();
  if (delta == 0.0) {
    (*P.hcc)(t1, t2, P.hreq, m.res);
  } else {
    coal::CollisionRequest hreq = P.hreq;
    hreq.security_margin += delta;
    hreq.distance_upper_bound = hreq.security_margin + 1e-6;
    (*P.hcc)(t1, t2, hreq, m.res);
  }
  P.hreq.updateGuess(m.res);  // warm-starts the pair's next query (see mpn_model_set_pair_hulls)
  const bool apart = !m.res.isCollision();
  if (planes && apart) update_plane(m, P, t1, t2, P.hreq.security_margin + delta);
  return apart;
}

inline int64_t n_pieces(const Model& m, int64_t g) {
  // (a geometry added after mpn_model_set_pieces has none)
  return g >= 0 && g + 1 < static_cast<int64_t>(m.pc0.size()) ? m.pc0[g + 1] - m.pc0[g] : 0;
}

// The world centre of piece k of a mesh placed at t.
inline coal::Vec3s piece_centre(const Piece& k, const coal::Transform3s& t) {
  return t.transform(coal::Vec3s(k.c[0], k.c[1], k.c[2]));
}

// After hulls_apart(m, P, t1, t2, delta) found pair P's hulls within its padded margin (+ delta):
// true iff the convex pieces of its meshes (a side without pieces: its hull, or the geometry) are
// pairwise apart by more than that margin, which proves the meshes apart (each triangle lies in
// one of its mesh's pieces). A piece is first tested against the other side's whole hull, then
// against its pieces (those whose bounding spheres come within the margin). False when some two
// touch, or neither side has pieces.
inline bool pieces_apart(Model& m, Pair& P, const coal::Transform3s& t1, const coal::Transform3s& t2,
                         double delta) {
  const int64_t n1 = n_pieces(m, P.g1), n2 = n_pieces(m, P.g2);
  if (n1 == 0 && n2 == 0) return false;
  const int64_t na = n1 ? n1 : 1, nb = n2;  // side 1: its pieces, or its hull; side 2: pieces + hull
  const size_t slots = static_cast<size_t>(na * (nb + 1));
  if (P.pdir.size() != slots) {
    P.pdir.assign(slots, coal::Vec3s(1.0, 0.0, 0.0));
    P.psup.assign(slots, coal::support_func_guess_t::Zero());
    P.pcc.clear();
    P.pcc.resize(slots);
  }
  // GJK from each tested couple's own last separating direction and support vertices (a couple
  // holds the same two shapes every time: its support hints are its own); the verdict is still
  // GJK's proof of separation by more than the padded margin
  coal::CollisionRequest req = P.hreq;
  req.gjk_initial_guess = coal::GJKInitialGuess::CachedGuess;
  req.security_margin += delta;
  req.distance_upper_bound = req.security_margin + 1e-6;
  const double margin = req.security_margin;
  auto touch = [&](int64_t ga, int64_t gb, size_t slot) {
    req.cached_gjk_guess = P.pdir[slot];
    req.cached_support_func_guess = P.psup[slot];
    m.res.clear();
    std::unique_ptr<coal::ComputeCollision>& cc = P.pcc[slot];
    if (!cc) cc.reset(new coal::ComputeCollision(m.geoms[ga].g, m.geoms[gb].g));
    (*cc)(t1, t2, req, m.res);
    P.pdir[slot] = m.res.cached_gjk_guess;
    P.psup[slot] = m.res.cached_support_func_guess;
    return m.res.isCollision();
  };
  const int64_t a0 = n1 ? m.pc0[P.g1] : 0, b0 = n2 ? m.pc0[P.g2] : 0;
  std::vector<coal::Vec3s>& cb = m.piece_w;  // side 2's piece centres in the world (side 1's pieces test them)
  cb.resize(static_cast<size_t>(n1 ? nb : 0));
  for (int64_t ib = 0; ib < static_cast<int64_t>(cb.size()); ++ib) cb[ib] = piece_centre(m.pieces[b0 + ib], t2);
  // piece ia's bounding sphere farther than the margin from piece ib's
  auto spheres_apart = [&](const coal::Vec3s& ca, double ra, int64_t ib) {
    return (ca - cb[ib]).norm() - ra - m.pieces[b0 + ib].r > margin;
  };
  for (int64_t ia = 0; ia < na; ++ia) {
    const int64_t ga = n1 ? m.pieces[a0 + ia].geom : P.h1;
    const size_t row = static_cast<size_t>(ia * (nb + 1));
    coal::Vec3s ca;
    double ra = 0.0;
    if (n1) {
      ca = piece_centre(m.pieces[a0 + ia], t1);
      ra = m.pieces[a0 + ia].r;
      // a piece whose sphere clears every piece sphere of side 2 clears side 2's triangles (each
      // lies in one of those pieces): no GJK against side 2's hull (48 % of the self pairs'
      // piece-against-hull tests in the MBM UR5's planning)
      bool clear = n2 > 0;
      for (int64_t ib = 0; ib < nb && clear; ++ib) clear = spheres_apart(ca, ra, ib);
      if (clear) continue;
    }
    // (side 1's hull against side 2's is what hulls_apart found touching)
    if (n1 && !touch(ga, P.h2, row + static_cast<size_t>(nb))) continue;  // clears side 2's whole hull
    if (!n2) return false;  // touches side 2 itself (its hull, or a primitive)
    for (int64_t ib = 0; ib < nb; ++ib) {
      if (n1 && spheres_apart(ca, ra, ib)) continue;
      if (touch(ga, m.pieces[b0 + ib].geom, row + static_cast<size_t>(ib))) return false;
    }
  }
  return true;
}

// witness_inside (below): true iff one of the witness vertices of pair P's robot mesh lies inside
// its primitive obstacle by more than 1 um, or outside it but within the pair's margin m (its
// padding) less WITNESS_SLACK: then the pair is in collision as coal decides it (the triangles
// holding that vertex reach into the solid, or come within the vertex's distance of it, below
// m - 10 um, and coal's GJK distance of such a triangle is within its tolerance (1e-6, relative)
// of the true one, far less than 10 um: below m; m >= 0, which mpn_model_set_witnesses
// requires), without the meshes' traversal (hundreds of microseconds to milliseconds for a
// 40k-triangle gripper part inside a shelf's wall; with the planner's 5 mm padding, most robot
// meshes the pieces leave touching a primitive lie within it, not inside).
constexpr double WITNESS_SLACK = 1e-5;  // [m] below the margin
inline bool has_witness(const Model& m, const Pair& P) {
  return P.wk >= 0 && P.wk < m.no && P.wg + 1 < static_cast<int64_t>(m.wv0.size());
}

inline bool witness_inside(Model& m, const Pair& P) {
  const coal::Transform3s& t = placement(m, P.wg);
  const coal::Matrix3s& R = t.getRotation();
  const coal::Vec3s& c = t.getTranslation();
  const double* v = m.wv.data();
  const double lim = std::max(P.req.security_margin - WITNESS_SLACK, -1e-6);
  for (int64_t i = m.wv0[P.wg]; i < m.wv0[P.wg + 1]; ++i) {
    const double x = v[3 * i], y = v[3 * i + 1], z = v[3 * i + 2];
    const double px = R(0, 0) * x + R(0, 1) * y + R(0, 2) * z + c[0];
    const double py = R(1, 0) * x + R(1, 1) * y + R(1, 2) * z + c[1];
    const double pz = R(2, 0) * x + R(2, 1) * y + R(2, 2) * z + c[2];
    if (obstacle_sd(m, px, py, pz, P.wk) < lim) return true;
  }
  return false;
}

// true iff pair pid is in collision under coal (pinocchio's computeCollision). Where the pair has
// a hull pre-test, the hulls are tested first: a mesh lies inside its convex hull, so hulls apart
// by more than the (padded) margin prove the meshes apart; where they touch, for a robot mesh
// against a primitive obstacle, its witness vertices (witness_inside: one inside, or within the
// margin, proves the collision), then the meshes' convex pieces (pieces_apart). Only what is left pays for the
// meshes' BVH traversal (tens of microseconds to milliseconds for a 40k-triangle gripper mesh).
inline bool exact(Model& m, int64_t pid) {
  Pair& P = m.pairs[pid];
  ++m.n_exact;
  const coal::Transform3s& t1 = placement(m, P.g1);
  const coal::Transform3s& t2 = placement(m, P.g2);
  if (P.h1 >= 0 && hulls_apart(m, P, t1, t2, 0.0)) {
    ++m.n_hull;
    return false;
  }
  // a witness vertex inside the obstacle proves the collision, pieces apart prove it free: never
  // both, so the order changes no verdict. The witness first: in the MBM UR5's planning the
  // pieces of a robot mesh whose hull reached a primitive obstacle were apart in 4 % of 5,301
  // tests, and a witness vertex was inside in 78 % of the rest (a signed distance per witness
  // vertex, against a GJK per piece)
  if (has_witness(m, P) && witness_inside(m, P)) {
    ++m.n_witness;
    return true;
  }
  if (P.h1 >= 0 && pieces_apart(m, P, t1, t2, 0.0)) {
    ++m.n_hull;
    ++m.n_piece;
    return false;
  }
  m.res.clear();
  if (!P.cc) P.cc.reset(new coal::ComputeCollision(m.geoms[P.g1].g, m.geoms[P.g2].g));  // on first use
  (*P.cc)(t1, t2, P.req, m.res);
  return m.res.isCollision();
}

// A lower bound on the distance minus margin of pair pid at the current placements from its
// hulls (which hold the meshes): their coal distance less the pair's margin and hpad; -inf for a
// pair without hulls or hulls within hpad of touching (the caller then asks coal on the meshes).
inline double hull_clearance(Model& m, int64_t pid) {
  Pair& P = m.pairs[pid];
  if (P.h1 < 0) return -std::numeric_limits<double>::infinity();
  if (!P.hcd) P.hcd.reset(new coal::ComputeDistance(m.geoms[P.h1].g, m.geoms[P.h2].g));
  ++m.n_exact;
  m.dres.clear();
  (*P.hcd)(placement(m, P.g1), placement(m, P.g2), P.hdreq, m.dres);
  P.hdreq.updateGuess(m.dres);
  const double c = m.dres.min_distance - P.req.security_margin - P.hpad;
  return c > 0.0 ? c : -std::numeric_limits<double>::infinity();
}

// The distance functor of a distance pair, built at its first query (coal's ComputeDistance holds
// no state between calls that changes its answers: the requests turn the cached GJK guess off).
inline coal::ComputeDistance& dist_of(Model& m, DPair& P) {
  if (!P.cd) P.cd.reset(new coal::ComputeDistance(m.geoms[P.g1].g, m.geoms[P.g2].g));
  return *P.cd;
}

// coal's distance of distance pair pid at the current placements (pin.computeDistance's min_distance)
inline double pair_distance(Model& m, int64_t pid) {
  DPair& P = m.dpairs[pid];
  m.dres.clear();
  dist_of(m, P)(placement(m, P.g1), placement(m, P.g2), P.req, m.dres);
  return m.dres.min_distance;
}

template <class F>
int64_t guarded(F&& f) {
  try {
    return f();
  } catch (const std::exception& e) {
    g_error = e.what();
  } catch (...) {
    g_error = "unknown C++ exception";
  }
  return -1;
}

}  // namespace

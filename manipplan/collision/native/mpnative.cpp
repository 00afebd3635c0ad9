// manipplan's compiled exact collision checker: the sphere broadphase of
// manipplan/collision/_kernels.py (same arrays and margins; its sphere tests, with obstacle AABB
// pre-tests in front and the world pairs grouped by rigid group and obstacle) in front of coal's
// exact narrowphase, called through coal's C++ API, one call per state, per batch or per segment
// walk; and single-pair distances (pin.computeDistance) in one call per configuration. A pair the
// spheres clear is free under coal (the balls contain every triangle, obstacles are solids,
// padding and EPS are added), so the answers are coal's.
//
// C ABI only (loaded with ctypes; no Python headers, no OMPL): see manipplan/collision/native/
// __init__.py for the build (at first use, into the user's cache folder) and the Python side.
//
// The narrowphase of a pair is what pinocchio's computeCollision(geom_model, geom_data, pair) does:
// coal::ComputeCollision(o1, o2)(oM1, oM2, request, result) with the pair's collision request (the
// caller passes the fields of pin's requests), distance_upper_bound = security_margin + 1e-6 as
// pinocchio sets it, placements oMg = oMi[parent joint] * geometry placement, on pin's own coal
// geometry objects (their addresses come from Python: ``geometry.id()``), not copies.

#include <coal/collision.h>
#include <coal/config.hh>
#include <coal/distance.h>
#include <coal/BVH/BVH_model.h>
#include <coal/shape/convex.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdint>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#define MPN_API extern "C" __attribute__((visibility("default")))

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
};


struct Model {
  // kinematics (see broadphase.kinematic_arrays)
  int64_t nj = 0;
  std::vector<int64_t> parents, jtype, jq;
  std::vector<double> jplace, jaxis;  // (nj,4,4), (nj,3)
  // spheres (see broadphase.SphereModel)
  int64_t ng = 0, nb = 0, nr = 0, no = 0, nw = 0, ns = 0;
  std::vector<int64_t> g_joint, b_joint, g_b0, g_b1, g_grp, r_joint, otype, wp_g, wp_k, sp_a, sp_b;
  std::vector<double> g_local, g_r, b_local, b_r, r_local, r_r, oinv, oparam, wp_pad;
  std::vector<double> oaabb;  // (no, 6): world AABB of each obstacle (lo, hi), for a cheap pre-test
  double gpad = 0.0;
  // exact geometry (pin geometry order) and pairs (pair id order: world pairs, then self pairs)
  std::vector<Placed> geoms;
  std::vector<Pair> pairs;
  // scratch
  std::vector<double> oMi, gc, bc, rc;
  std::vector<int64_t> rk_start, rk_pairs;  // world pairs by (group, obstacle): CSR
  std::vector<coal::Transform3s> oMg;
  std::vector<uint64_t> placed_at, balls_at;
  uint64_t epoch = 0;
  coal::CollisionResult res;
  std::vector<DPair> dpairs;  // distance queries (pin.computeDistance), by the caller's pair index
  coal::DistanceResult dres;
  // counters: states checked, pair narrowphase calls, states decided by the spheres alone
  int64_t n_states = 0, n_exact = 0, n_free = 0;
  bool ready = false;
  std::unique_ptr<SegBounds> seg;  // the pruned segment walk's motion-bound tables (built at its first use)
  std::unique_ptr<Cert> cert;  // the certified search's tables (mpn_cert_set_tables)
  ~Model();
};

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

inline void fk(Model& m, const double* q) {
  double* o = m.oMi.data();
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

inline void place_balls(Model& m, int64_t g) {
  if (m.balls_at[g] == m.epoch) return;
  const double* o = m.oMi.data();
  for (int64_t i = m.g_b0[g]; i < m.g_b1[g]; ++i) {
    const double* T = o + 16 * m.b_joint[i];
    const double x = m.b_local[3 * i], y = m.b_local[3 * i + 1], z = m.b_local[3 * i + 2];
    for (int a = 0; a < 3; ++a) m.bc[3 * i + a] = T[4 * a] * x + T[4 * a + 1] * y + T[4 * a + 2] * z + T[4 * a + 3];
  }
  m.balls_at[g] = m.epoch;
}

inline const coal::Transform3s& placement(Model& m, int64_t g) {
  if (m.placed_at[g] != m.epoch) {
    const Placed& G = m.geoms[g];
    const double* T = m.oMi.data() + 16 * G.joint;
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
    m.oMg[g] = coal::Transform3s(R, t);
    m.placed_at[g] = m.epoch;
  }
  return m.oMg[g];
}

// true iff pair pid is in collision under coal (pinocchio's computeCollision)
inline bool exact(Model& m, int64_t pid) {
  Pair& P = m.pairs[pid];
  ++m.n_exact;
  const coal::Transform3s& t1 = placement(m, P.g1);
  const coal::Transform3s& t2 = placement(m, P.g2);
  m.res.clear();
  if (!P.cc) P.cc.reset(new coal::ComputeCollision(m.geoms[P.g1].g, m.geoms[P.g2].g));  // on first use
  (*P.cc)(t1, t2, P.req, m.res);
  return m.res.isCollision();
}

// The distance functor of a distance pair, built at its first query (coal's ComputeDistance holds
// no state between calls that changes its answers: the requests turn the cached GJK guess off).
inline coal::ComputeDistance& dist_of(Model& m, DPair& P) {
  if (!P.cd) P.cd.reset(new coal::ComputeDistance(m.geoms[P.g1].g, m.geoms[P.g2].g));
  return *P.cd;
}

// The sphere tests of _kernels._state_flags, each flagged pair decided by coal at once (so the
// first colliding pair ends the state): returns true iff q is collision-free.
bool check_state(Model& m, const double* q) {
  ++m.n_states;
  ++m.epoch;
  fk(m, q);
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
      if (s0 == s1 || aabb_clear(m, x, y, z, reach, k) || obstacle_sd(m, x, y, z, k) - m.r_r[r] > m.gpad + EPS)
        continue;
      for (int64_t s = s0; s < s1; ++s) {
        const int64_t i = m.rk_pairs[s];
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
    const int64_t a = m.sp_a[i], c = m.sp_b[i];
    double dx = gc[3 * a] - gc[3 * c], dy = gc[3 * a + 1] - gc[3 * c + 1], dz = gc[3 * a + 2] - gc[3 * c + 2];
    double rr = m.g_r[a] + m.g_r[c] + EPS;
    if (dx * dx + dy * dy + dz * dz > rr * rr) continue;
    place_balls(m, a);
    place_balls(m, c);
    bool hit = false;
    for (int64_t ba = m.g_b0[a]; ba < m.g_b1[a] && !hit; ++ba) {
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
        if (dx * dx + dy * dy + dz * dz <= rr * rr) {
          hit = true;
          break;
        }
      }
    }
    if (hit) {
      flagged = true;
      if (exact(m, m.nw + i)) return false;
    }
  }
  if (!flagged) ++m.n_free;
  return true;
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

// ------------------------------------------------------------------------------------------ C ABI

MPN_API int64_t mpn_abi_version() { return 2; }

MPN_API const char* mpn_coal_version() { return COAL_VERSION; }

MPN_API const char* mpn_last_error() { return g_error.c_str(); }

// Reads a coal geometry through the address its Python object reports (``geometry.id()``): its
// node type and AABB radius, for the caller to compare with what Python reads (a guard against a
// binding whose id() is not the object's address). Returns 0, or -1 if it is not a geometry.
MPN_API int64_t mpn_probe(const void* g, double* out) {
  return guarded([&] {
    const auto* cg = static_cast<const coal::CollisionGeometry*>(g);
    if (cg == nullptr) return int64_t(-1);
    out[0] = static_cast<double>(cg->getNodeType());
    out[1] = cg->aabb_radius;
    return int64_t(0);
  });
}

// The convex hull a coal mesh holds (``BVHModelBase::convex``, which buildConvexHull set: the
// object manipplan.collision.meshes.convex_hull returns, whose Python wrapper has no id()).
// out = node type, number of points, first point; returns 0, or -1 if the mesh holds no hull.
MPN_API int64_t mpn_probe_hull(const void* bvh, double* out) {
  return guarded([&] {
    const auto* b = dynamic_cast<const coal::BVHModelBase*>(static_cast<const coal::CollisionGeometry*>(bvh));
    if (b == nullptr || !b->convex) return int64_t(-1);
    const coal::ConvexBase& c = *b->convex;
    out[0] = static_cast<double>(c.getNodeType());
    out[1] = static_cast<double>(c.num_points);
    for (int a = 0; a < 3; ++a) out[2 + a] = c.num_points ? (*c.points)[0][a] : 0.0;
    return int64_t(0);
  });
}

// Geometry g: the convex hull held by the coal mesh at address `bvh` (see mpn_probe_hull).
MPN_API int64_t mpn_model_add_hull(void* h, const void* bvh, int64_t joint, const double* M) {
  return guarded([&] {
    const auto* b = dynamic_cast<const coal::BVHModelBase*>(static_cast<const coal::CollisionGeometry*>(bvh));
    if (b == nullptr || !b->convex) {
      g_error = "mesh holds no convex hull";
      return int64_t(-1);
    }
    Model& m = *static_cast<Model*>(h);
    Placed p;
    p.joint = joint;
    std::memcpy(p.M, M, sizeof(p.M));
    p.g = b->convex.get();
    m.geoms.push_back(std::move(p));
    return static_cast<int64_t>(m.geoms.size() - 1);
  });
}

MPN_API void* mpn_model_new() { return new Model(); }

MPN_API void mpn_model_free(void* h) { delete static_cast<Model*>(h); }

MPN_API int64_t mpn_model_set_kinematics(void* h, int64_t nj, const int64_t* parents, const double* jplace,
                                         const int64_t* jtype, const double* jaxis, const int64_t* jq) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    m.seg.reset();
    m.nj = nj;
    m.parents = copy(parents, nj);
    m.jplace = copy(jplace, 16 * nj);
    m.jtype = copy(jtype, nj);
    m.jaxis = copy(jaxis, 3 * nj);
    m.jq = copy(jq, nj);
    m.oMi.assign(16 * std::max<int64_t>(nj, 1), 0.0);
    return int64_t(0);
  });
}

MPN_API int64_t mpn_model_set_spheres(void* h, int64_t ng, const int64_t* g_joint, const double* g_local,
                                      const double* g_r, const int64_t* g_b0, const int64_t* g_b1,
                                      const int64_t* g_grp, int64_t nb, const int64_t* b_joint,
                                      const double* b_local, const double* b_r, int64_t nr,
                                      const int64_t* r_joint, const double* r_local, const double* r_r,
                                      double gpad) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    m.seg.reset();
    m.ng = ng;
    m.g_joint = copy(g_joint, ng);
    m.g_local = copy(g_local, 3 * ng);
    m.g_r = copy(g_r, ng);
    m.g_b0 = copy(g_b0, ng);
    m.g_b1 = copy(g_b1, ng);
    m.g_grp = copy(g_grp, ng);
    m.nb = nb;
    m.b_joint = copy(b_joint, nb);
    m.b_local = copy(b_local, 3 * nb);
    m.b_r = copy(b_r, nb);
    m.nr = nr;
    m.r_joint = copy(r_joint, nr);
    m.r_local = copy(r_local, 3 * nr);
    m.r_r = copy(r_r, nr);
    m.gpad = gpad;
    m.gc.assign(3 * ng, 0.0);
    m.bc.assign(3 * nb, 0.0);
    m.rc.assign(3 * nr, 0.0);
    return int64_t(0);
  });
}

MPN_API int64_t mpn_model_set_obstacles(void* h, int64_t no, const int64_t* otype, const double* oinv,
                                        const double* oparam) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    m.no = no;
    m.otype = copy(otype, no);
    m.oinv = copy(oinv, 16 * no);
    m.oparam = copy(oparam, 3 * no);
    m.oaabb.assign(6 * no, 0.0);
    for (int64_t k = 0; k < no; ++k) obstacle_aabb(m, k, m.oaabb.data() + 6 * k);
    return int64_t(0);
  });
}

// Geometry g (pin order): the coal geometry at address `geom` (pin's own object, which the caller
// keeps alive) on joint `joint` at placement M (row-major 4x4, joint -> geometry).
MPN_API int64_t mpn_model_add_geom(void* h, const void* geom, int64_t joint, const double* M) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    Placed p;
    p.joint = joint;
    std::memcpy(p.M, M, sizeof(p.M));
    p.g = static_cast<const coal::CollisionGeometry*>(geom);
    m.geoms.push_back(std::move(p));
    return static_cast<int64_t>(m.geoms.size() - 1);
  });
}

// n geometries at once: geometry i is the coal object at addrs[i] (pin's own, kept alive by the
// caller) or, where from_mesh[i], the convex hull the mesh at addrs[i] holds; on joint joints[i]
// at placement M[16 i ...] (row-major 4x4). Returns the index of the first one added, -1 on error.
MPN_API int64_t mpn_model_add_geoms(void* h, int64_t n, const int64_t* addrs, const int64_t* from_mesh,
                                    const int64_t* joints, const double* M) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    const int64_t first = static_cast<int64_t>(m.geoms.size());
    for (int64_t i = 0; i < n; ++i) {
      const auto* g = reinterpret_cast<const coal::CollisionGeometry*>(static_cast<intptr_t>(addrs[i]));
      Placed p;
      p.joint = joints[i];
      std::memcpy(p.M, M + 16 * i, sizeof(p.M));
      if (from_mesh[i]) {
        const auto* b = dynamic_cast<const coal::BVHModelBase*>(g);
        if (b == nullptr || !b->convex) {
          g_error = "geometry " + std::to_string(i) + ": the mesh holds no convex hull";
          return int64_t(-1);
        }
        g = b->convex.get();
      }
      if (g == nullptr || p.joint < 0 || p.joint >= m.nj) {
        g_error = "geometry " + std::to_string(i) + ": no object or joint out of range";
        return int64_t(-1);
      }
      p.g = g;
      m.geoms.push_back(p);
    }
    return first;
  });
}

// The broadphase pairs: world pairs (robot-side sphere geometry wp_g, obstacle wp_k, padding
// wp_pad), self pairs (sp_a, sp_b); pair id = world index, or nw + self index. For each pair id:
// its geometries (g1, g2, pin order) and collision request: dreq (npid, 5) = security_margin,
// break_distance, gjk_tolerance, epa_tolerance, (unused); ireq (npid, 9) = num_max_contacts,
// enable_contact, gjk_max_iterations, epa_max_iterations, gjk_variant, gjk_convergence_criterion,
// gjk_convergence_criterion_type, gjk_initial_guess, enable_cached_gjk_guess.
MPN_API int64_t mpn_model_set_pairs(void* h, int64_t nw, const int64_t* wp_g, const int64_t* wp_k,
                                    const double* wp_pad, int64_t ns, const int64_t* sp_a,
                                    const int64_t* sp_b, const int64_t* g1, const int64_t* g2,
                                    const double* dreq, const int64_t* ireq) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    m.seg.reset();
    m.nw = nw;
    m.wp_g = copy(wp_g, nw);
    m.wp_k = copy(wp_k, nw);
    m.wp_pad = copy(wp_pad, nw);
    m.ns = ns;
    m.sp_a = copy(sp_a, ns);
    m.sp_b = copy(sp_b, ns);
    const int64_t np = nw + ns;
    m.pairs.clear();
    m.pairs.resize(static_cast<size_t>(np));
    const int64_t ngeom = static_cast<int64_t>(m.geoms.size());
    for (int64_t p = 0; p < np; ++p) {
      Pair& P = m.pairs[p];
      if (g1[p] < 0 || g1[p] >= ngeom || g2[p] < 0 || g2[p] >= ngeom) {
        g_error = "pair " + std::to_string(p) + ": geometry index out of range";
        return int64_t(-1);
      }
      P.g1 = g1[p];
      P.g2 = g2[p];
      const double* d = dreq + 5 * p;
      const int64_t* i = ireq + 9 * p;
      coal::CollisionRequest r(coal::NO_REQUEST, static_cast<size_t>(i[0]));
      r.enable_contact = i[1] != 0;
      r.security_margin = d[0];
      r.break_distance = d[1];
      set_query_fields(r, d, i);
      r.distance_upper_bound = r.security_margin + 1e-6;  // as pinocchio's computeCollision sets it
      P.req = r;
      P.cc.reset();  // built at the pair's first narrowphase call (most pairs never get one)
    }
    m.oMg.assign(m.geoms.size(), coal::Transform3s());
    m.placed_at.assign(m.geoms.size(), 0);
    m.balls_at.assign(static_cast<size_t>(m.ng), 0);
    // world pairs grouped by (rigid group of the robot-side geometry, obstacle)
    m.rk_start.assign(static_cast<size_t>(m.nr * m.no + 1), 0);
    for (int64_t i = 0; i < nw; ++i) {
      const int64_t g = m.wp_g[i], k = m.wp_k[i];
      if (g < 0 || g >= m.ng || k < 0 || k >= m.no || m.g_grp[g] < 0 || m.g_grp[g] >= m.nr) {
        g_error = "world pair " + std::to_string(i) + ": index out of range";
        return int64_t(-1);
      }
      ++m.rk_start[m.g_grp[g] * m.no + k + 1];
    }
    for (int64_t c = 0; c < m.nr * m.no; ++c) m.rk_start[c + 1] += m.rk_start[c];
    m.rk_pairs.assign(static_cast<size_t>(nw), 0);
    std::vector<int64_t> fill(m.rk_start.begin(), m.rk_start.end() - 1);
    for (int64_t i = 0; i < nw; ++i) m.rk_pairs[fill[m.g_grp[m.wp_g[i]] * m.no + m.wp_k[i]]++] = i;
    m.ready = true;
    return int64_t(0);
  });
}

// 1 if q (the planning group's joint values) is collision-free, 0 if not, -1 on error.
MPN_API int64_t mpn_check(void* h, const double* q) {
  Model& m = *static_cast<Model*>(h);
  if (!m.ready) {
    g_error = "model not finished (mpn_model_set_pairs not called)";
    return -1;
  }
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
    const double* P = m.jplace.data() + 16 * k;
    acc += std::sqrt(P[3] * P[3] + P[7] * P[7] + P[11] * P[11]);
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
    chain_terms(m, m.g_joint[a], norm3(m.g_local.data() + 3 * a), reach[a], &above_c, S->p);
    chain_terms(m, m.g_joint[c], norm3(m.g_local.data() + 3 * c), reach[c], &above_a, S->p);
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
      if (s0 == s1) continue;
      if (clear(obstacle_sd(m, x, y, z, k) - m.r_r[r] - m.gpad - EPS - SEG_SLACK, S.Br[r])) continue;
      for (int64_t j = s0; j < s1; ++j) {
        const int64_t i = m.rk_pairs[j];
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
  // the pairs near contact: coal, for the distance the others allow (not below one step)
  if (!near.empty() && s < step) return 0.0;
  for (const auto& [pid, B] : near)
    if (!clear_by(m, pid, B * s + SEG_SLACK)) return 0.0;
  return s;
}

}  // namespace

// The states a + d * t / n, t = 0..n (n >= 1), coarse to fine (the middle of each open interval
// first), skipping those within the free radius of a state checked free (state_slack). Returns 1
// if every state is free, 0 at the first state found in collision, -1 on error; *checked = the
// states checked.
MPN_API int64_t mpn_segment_pruned(void* h, const double* a, const double* d, int64_t dof, int64_t n, double* q,
                                   int64_t* checked) {
  Model& m = *static_cast<Model*>(h);
  if (!m.ready) return -1;
  return guarded([&] {
    if (!m.seg) build_seg_bounds(m);
    seg_bounds_for(m, d);
    std::vector<std::pair<int64_t, int64_t>> todo;  // open intervals [lo, hi] of t, as a FIFO
    todo.reserve(64);
    todo.emplace_back(0, n);
    int64_t cnt = 0;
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
      int64_t k = 0;
      if (hi > lo) {  // the states within k steps of mid are free
        const int64_t need = std::max(mid - lo, hi - mid);
        const double r = state_slack(m, double(need) / double(n), 1.0 / double(n)) * double(n);
        k = std::min<int64_t>(need, int64_t(std::floor(r)));
      }
      if (mid - k - 1 >= lo) todo.emplace_back(lo, mid - k - 1);
      if (mid + k + 1 <= hi) todo.emplace_back(mid + k + 1, hi);
    }
    *checked = cnt;
    return int64_t(1);
  });
}

// Distance pairs (for pin.computeDistance's answers): for each pair, its geometries (g1, g2) and
// distance request: dreq (n, 4) = rel_err, abs_err, gjk_tolerance, epa_tolerance; ireq (n, 9) =
// enable_nearest_points, enable_signed_distance, gjk_max_iterations, epa_max_iterations,
// gjk_variant, gjk_convergence_criterion, gjk_convergence_criterion_type, gjk_initial_guess,
// enable_cached_gjk_guess. Needs the kinematics and the geometries (not the spheres).
MPN_API int64_t mpn_model_set_distance_pairs(void* h, int64_t n, const int64_t* g1, const int64_t* g2,
                                             const double* dreq, const int64_t* ireq) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    const int64_t ngeom = static_cast<int64_t>(m.geoms.size());
    m.dpairs.clear();
    m.dpairs.resize(static_cast<size_t>(n));
    for (int64_t p = 0; p < n; ++p) {
      if (g1[p] < 0 || g1[p] >= ngeom || g2[p] < 0 || g2[p] >= ngeom) {
        g_error = "distance pair " + std::to_string(p) + ": geometry index out of range";
        return int64_t(-1);
      }
      DPair& P = m.dpairs[p];
      P.g1 = g1[p];
      P.g2 = g2[p];
      const double* d = dreq + 4 * p;
      const int64_t* i = ireq + 9 * p;
      coal::DistanceRequest r(i[0] != 0, i[1] != 0, d[0], d[1]);
      set_query_fields(r, d, i);
      P.req = r;
      P.cd.reset();  // built at the pair's first query (dist_of)
    }
    m.oMg.assign(m.geoms.size(), coal::Transform3s());
    m.placed_at.assign(m.geoms.size(), 0);
    return int64_t(0);
  });
}

// out[i] = coal's distance of distance pair pairs[i] at q (pin.computeDistance's min_distance);
// returns 0, -1 on error.
MPN_API int64_t mpn_distances(void* h, const double* q, const int64_t* pairs, int64_t n, double* out) {
  Model& m = *static_cast<Model*>(h);
  return guarded([&] {
    ++m.epoch;
    fk(m, q);
    const int64_t np = static_cast<int64_t>(m.dpairs.size());
    for (int64_t i = 0; i < n; ++i) {
      const int64_t p = pairs[i];
      if (p < 0 || p >= np) {
        g_error = "distance pair index out of range";
        return int64_t(-1);
      }
      DPair& P = m.dpairs[p];
      const coal::Transform3s& t1 = placement(m, P.g1);
      const coal::Transform3s& t2 = placement(m, P.g2);
      m.dres.clear();
      dist_of(m, P)(t1, t2, P.req, m.dres);
      out[i] = m.dres.min_distance;
    }
    return int64_t(0);
  });
}

// counters: out[0] states checked, out[1] exact pair calls, out[2] states the spheres cleared
MPN_API void mpn_counters(void* h, int64_t* out) {
  const Model& m = *static_cast<Model*>(h);
  out[0] = m.n_states;
  out[1] = m.n_exact;
  out[2] = m.n_free;
}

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
};

// The balls of side body sb at the current configuration (placed once per configuration).
inline void body_balls(const Model& m, Cert& c, int64_t sb) {
  if (c.balls_at[sb] == m.epoch) return;
  const double* o = m.oMi.data();
  for (int64_t i = c.s_b0[sb]; i < c.s_b1[sb]; ++i) {
    const double* T = o + 16 * c.b_joint[i];
    const double x = c.b_local[3 * i], y = c.b_local[3 * i + 1], z = c.b_local[3 * i + 2];
    for (int a = 0; a < 3; ++a) c.bc[3 * i + a] = T[4 * a] * x + T[4 * a + 1] * y + T[4 * a + 2] * z + T[4 * a + 3];
  }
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

// The lower bounds of search._exact on the pairs of one node: hull distances, the meshes where the
// hull distance is below HULL_NEAR; minus the tolerance and the padding. Raises e in place.
void exact_bounds(Model& m, Cert& c, const int64_t* pairs, const int64_t* idx, int64_t n, double* e,
                  int64_t* cnt) {
  c.dpairs.resize(static_cast<size_t>(n));
  c.dout.resize(static_cast<size_t>(n));
  for (int64_t k = 0; k < n; ++k) c.dpairs[k] = c.np + pairs[idx[k]];
  // one FK already in m.oMi (epoch set by the caller); placements cached per geometry
  for (int64_t k = 0; k < n; ++k) {
    DPair& P = m.dpairs[c.dpairs[k]];
    m.dres.clear();
    dist_of(m, P)(placement(m, P.g1), placement(m, P.g2), P.req, m.dres);
    c.dout[k] = m.dres.min_distance;
  }
  cnt[0] += n;
  for (int64_t k = 0; k < n; ++k) {
    const int64_t p = pairs[idx[k]];
    double d = c.dout[k];
    if (!c.hull_exact[p] && d < HULL_NEAR) {
      DPair& P = m.dpairs[p];
      m.dres.clear();
      dist_of(m, P)(placement(m, P.g1), placement(m, P.g2), P.req, m.dres);
      d = m.dres.min_distance;
      ++cnt[1];
    }
    const double ex = (d - EXACT_TOL - 1e-6 * std::abs(d)) - c.pad[p];
    if (ex > e[idx[k]]) e[idx[k]] = ex;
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
      exact_bounds(m, c, s.pool.data(), s.fidx.data(), static_cast<int64_t>(s.fidx.size()), s.ev.data(), cnt);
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

Model::~Model() = default;
Cert::~Cert() = default;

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
  Model& m = *static_cast<Model*>(h);
  if (!m.cert) {
    g_error = "certified tables not set";
    return -1;
  }
  return guarded([&] {
    Cert& c = *m.cert;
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

namespace {

constexpr double CLEARANCE_EXACT_WITHIN = 0.02;  // as certified.distances.CLEARANCE_EXACT_WITHIN

// validator.clearance_profile at one configuration: among the world pairs whose sphere lower bound
// is below the best sphere upper bound, coal's hull distance (the mesh distance where the hull
// distance is below CLEARANCE_EXACT_WITHIN, or every mesh distance when `all_exact`); the smallest
// (first) one and its pair.
void clearance_at(Model& m, Cert& c, const double* q, const std::vector<int64_t>& world, bool all_exact,
                  double* d_out, int64_t* arg_out, int64_t* cnt) {
  ++m.epoch;
  fk(m, q);
  const int64_t nw = static_cast<int64_t>(world.size());
  c.e.resize(nw), c.ub.resize(nw), c.A.resize(nw);
  sphere_bounds(m, c, world.data(), nw, nullptr);
  double best_ub = INF;
  for (int64_t k = 0; k < nw; ++k) best_ub = std::min(best_ub, c.ub[k]);
  double best = INF;
  int64_t arg = -1;
  for (int64_t k = 0; k < nw; ++k) {
    if (!(c.e[k] <= best_ub)) continue;
    const int64_t p = world[k];
    double d;
    if (all_exact) {
      DPair& P = m.dpairs[p];
      m.dres.clear();
      dist_of(m, P)(placement(m, P.g1), placement(m, P.g2), P.req, m.dres);
      d = m.dres.min_distance;
      ++cnt[1];
    } else {
      DPair& H = m.dpairs[c.np + p];
      m.dres.clear();
      dist_of(m, H)(placement(m, H.g1), placement(m, H.g2), H.req, m.dres);
      d = m.dres.min_distance;
      ++cnt[0];
      if (!c.hull_exact[p] && d < CLEARANCE_EXACT_WITHIN) {
        DPair& P = m.dpairs[p];
        m.dres.clear();
        dist_of(m, P)(placement(m, P.g1), placement(m, P.g2), P.req, m.dres);
        d = m.dres.min_distance;
        ++cnt[1];
      }
    }
    if (arg < 0 || d < best) best = d, arg = p;
  }
  *d_out = best;
  *arg_out = arg;
}

}  // namespace

// validator.clearance_profile: out[m], arg[m] for each row of Q (M, dof): the clearance of the
// robot vs the world (hull distances, mesh distances within 2 cm; the profile's minimum row
// recomputed on the meshes) and its pair (-1: no world pair). cnt[0..1] += hull and mesh queries.
MPN_API int64_t mpn_clearance(void* h, const double* Q, int64_t M, double* out, int64_t* arg, int64_t* cnt) {
  Model& m = *static_cast<Model*>(h);
  if (!m.cert) {
    g_error = "certified tables not set";
    return -1;
  }
  return guarded([&] {
    Cert& c = *m.cert;
    std::vector<int64_t> world;
    for (int64_t p = 0; p < c.np; ++p)
      if (c.pw[p]) world.push_back(p);
    for (int64_t r = 0; r < M; ++r) out[r] = INF, arg[r] = -1;
    if (world.empty() || M == 0) return int64_t(0);
    int64_t rmin = 0;
    for (int64_t r = 0; r < M; ++r) {
      clearance_at(m, c, Q + r * c.dof, world, false, out + r, arg + r, cnt);
      if (out[r] < out[rmin]) rmin = r;
    }
    clearance_at(m, c, Q + rmin * c.dof, world, true, out + rmin, arg + rmin, cnt);
    return int64_t(0);
  });
}

// The C ABI's set-up calls (part of mpnative.cpp's one translation unit, after mpn_model.hpp):
// version, the probes of pin's coal objects, and the model built from the tables Python passes.

// ------------------------------------------------------------------------------------------ C ABI

MPN_API int64_t mpn_abi_version() { return 17; }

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

// Convex hulls owned by the library (the convex pieces of meshes, mpn_model_set_pieces): hull i of
// the points P[3 p0[i] .. 3 p0[i + 1]) (x, y, z each) with, where given (t0[i] < t0[i + 1]), the
// triangles T[3 t0[i] .. 3 t0[i + 1]) as indices into those points (a hull this library built
// before: mpn_hull_arrays), else qhull's hull of the points (coal's convexHull, "Qt", triangles
// kept). addrs[i]: hull i's address, a coal CollisionGeometry for mpn_model_add_geoms (from_mesh
// 0). Returns the set's handle (mpn_hulls_free), or null on error (mpn_last_error; qhull refuses
// flat or degenerate points). Built here because through coal's Python API each hull costs a
// point-cloud BVH and a qhull run (~0.2 ms; the Panda's 72 pieces ~15 ms at every start-up).
namespace {
struct HullSet {
  std::vector<std::shared_ptr<coal::ConvexBase>> hulls;
};

// The hull of the n points P with the nt triangles T (indices into P), or qhull's hull of the
// points (nt == 0); null with g_error set (`what` names it) when they do not make one.
std::shared_ptr<coal::ConvexBase> make_hull(int64_t n, const double* P, int64_t nt, const int64_t* T,
                                            const std::string& what) {
  if (n < 4 || nt < 0) {
    g_error = what + ": fewer than 4 points";
    return nullptr;
  }
  auto pts = std::make_shared<std::vector<coal::Vec3s>>(static_cast<size_t>(n));
  for (int64_t v = 0; v < n; ++v) (*pts)[v] = coal::Vec3s(P[3 * v], P[3 * v + 1], P[3 * v + 2]);
  std::shared_ptr<coal::ConvexBase> hull;
  if (nt > 0) {
    auto tris = std::make_shared<std::vector<coal::Triangle>>(static_cast<size_t>(nt));
    for (int64_t f = 0; f < nt; ++f) {
      for (int a = 0; a < 3; ++a)
        if (T[3 * f + a] < 0 || T[3 * f + a] >= n) {
          g_error = what + ": a triangle's vertex index is out of range";
          return nullptr;
        }
      (*tris)[f] = coal::Triangle(static_cast<coal::Triangle::index_type>(T[3 * f]),
                                  static_cast<coal::Triangle::index_type>(T[3 * f + 1]),
                                  static_cast<coal::Triangle::index_type>(T[3 * f + 2]));
    }
    hull = std::make_shared<coal::Convex<coal::Triangle>>(pts, static_cast<unsigned int>(n), tris,
                                                          static_cast<unsigned int>(nt));
  } else {
    hull.reset(coal::ConvexBase::convexHull(pts, static_cast<unsigned int>(n), true, "Qt"));
    if (!hull || hull->num_points < 4) {
      g_error = what + ": qhull gave no convex hull";
      return nullptr;
    }
  }
  hull->computeLocalAABB();
  return hull;
}

// A hull's number of points and triangles into n[0], n[1]; with P and T non-null, its points
// (n[0], 3) into P and its triangles (n[1], 3) into T. -1 (g_error set) when it has no triangles.
int64_t hull_arrays(const coal::ConvexBase* hull, int64_t* n, double* P, int64_t* T) {
  const auto* c = dynamic_cast<const coal::Convex<coal::Triangle>*>(hull);
  if (c == nullptr || !c->polygons || !c->points) {
    g_error = "the hull has no triangles";
    return -1;
  }
  n[0] = c->num_points;
  n[1] = c->num_polygons;
  if (P != nullptr)
    for (unsigned int v = 0; v < c->num_points; ++v)
      for (int a = 0; a < 3; ++a) P[3 * v + a] = (*c->points)[v][a];
  if (T != nullptr)
    for (unsigned int f = 0; f < c->num_polygons; ++f)
      for (int a = 0; a < 3; ++a) T[3 * f + a] = static_cast<int64_t>((*c->polygons)[f][a]);
  return 0;
}

coal::BVHModelBase* mesh_at(void* mesh) {
  auto* b = dynamic_cast<coal::BVHModelBase*>(static_cast<coal::CollisionGeometry*>(mesh));
  if (b == nullptr) g_error = "not a coal mesh (BVHModelBase)";
  return b;
}
}  // namespace

MPN_API void* mpn_hulls_new(int64_t k, const int64_t* p0, const double* P, const int64_t* t0, const int64_t* T,
                            int64_t* addrs) {
  auto set = std::make_unique<HullSet>();
  const int64_t rc = guarded([&] {
    for (int64_t i = 0; i < k; ++i) {
      auto hull = make_hull(p0[i + 1] - p0[i], P + 3 * p0[i], t0[i + 1] - t0[i], T + 3 * t0[i],
                            "hull " + std::to_string(i));
      if (!hull) return int64_t(-1);
      addrs[i] = static_cast<int64_t>(reinterpret_cast<intptr_t>(static_cast<coal::CollisionGeometry*>(hull.get())));
      set->hulls.push_back(std::move(hull));
    }
    return int64_t(0);
  });
  return rc < 0 ? nullptr : set.release();
}

MPN_API void mpn_hulls_free(void* hs) { delete static_cast<HullSet*>(hs); }

// Hull i of a set: its number of points and of triangles into n[0], n[1]; with P and T non-null,
// its points (n[0], 3) into P and its triangles (n[1], 3) into T. Returns 0, -1 on error.
MPN_API int64_t mpn_hull_arrays(void* hs, int64_t i, int64_t* n, double* P, int64_t* T) {
  return guarded([&] {
    const HullSet& set = *static_cast<const HullSet*>(hs);
    if (i < 0 || i >= static_cast<int64_t>(set.hulls.size())) {
      g_error = "mpn_hull_arrays: no such hull";
      return int64_t(-1);
    }
    return hull_arrays(set.hulls[i].get(), n, P, T);
  });
}

// The convex hull of the coal mesh at `mesh` (pin's object; its `convex`, which coal's Python API
// reads and the library's hull pre-tests reach through the mesh), made here: from the n points P
// and nt triangles T of a hull made before (mpn_mesh_hull_arrays), or, with nt == 0, qhull's hull
// of the mesh's vertices ("Qt", triangles kept; what coal's buildConvexHull runs). Through coal's
// Python API the hull of a 40k-triangle mesh is a qhull run over all its vertices at every
// start-up (the MBM UR5's 22 meshes: ~90 ms). Returns 0, -1 on error (nothing changed).
MPN_API int64_t mpn_mesh_set_hull(void* mesh, int64_t n, const double* P, int64_t nt, const int64_t* T) {
  return guarded([&] {
    coal::BVHModelBase* b = mesh_at(mesh);
    if (b == nullptr) return int64_t(-1);
    std::shared_ptr<coal::ConvexBase> hull;
    if (nt > 0) {
      hull = make_hull(n, P, nt, T, "mesh hull");
    } else {
      if (!b->vertices || b->num_vertices < 4) {
        g_error = "mesh hull: the mesh has fewer than 4 vertices";
        return int64_t(-1);
      }
      std::vector<double> V(3 * static_cast<size_t>(b->num_vertices));
      for (unsigned int v = 0; v < b->num_vertices; ++v)
        for (int a = 0; a < 3; ++a) V[3 * v + a] = (*b->vertices)[v][a];
      hull = make_hull(b->num_vertices, V.data(), 0, nullptr, "mesh hull");
    }
    if (!hull) return int64_t(-1);
    b->convex = std::move(hull);
    return int64_t(0);
  });
}

// The sizes (points, triangles) of the convex hull the mesh at `mesh` holds into n and, with P
// and T non-null, its points and triangles (as mpn_hull_arrays). -1 when it holds none with
// triangles.
MPN_API int64_t mpn_mesh_hull_arrays(void* mesh, int64_t* n, double* P, int64_t* T) {
  return guarded([&] {
    coal::BVHModelBase* b = mesh_at(mesh);
    if (b == nullptr) return int64_t(-1);
    return hull_arrays(b->convex.get(), n, P, T);
  });
}

MPN_API void* mpn_model_new() { return new Model(); }

MPN_API void mpn_model_free(void* h) { delete static_cast<Model*>(h); }

// The joints' world placements at q (nj row-major 4x4 into out), by fk_into (fast = 0: the
// certified search's) or fk_fast (1: check_state's): for tests against pinocchio's FK.
MPN_API int64_t mpn_fk(void* h, const double* q, int64_t fast, double* out) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    if (m.nj < 1 || m.jfast.empty()) {
      g_error = "mpn_fk: no kinematics set";
      return int64_t(-1);
    }
    if (fast) {
      fk_fast(m, q);
    } else {
      fk(m, q);
    }
    std::copy(m.oMi.begin(), m.oMi.begin() + 16 * m.nj, out);
    return m.nj;
  });
}

// The world-aligned Jacobians (pin's LOCAL_WORLD_ALIGNED: rows linear then angular, columns the
// planned joints) of a point fixed to joint `frame_joint` at `local` (x, y, z in its frame) for
// each of the M rows of Q (M, dof), into out (M, 6, dof): column jq[k] of a revolute joint k
// above the frame is [z x (p - o); z] (its world axis z through its origin o), of a prismatic
// one [z; 0]. Returns M, or -1 on error.
MPN_API int64_t mpn_jacobians(void* h, const double* Q, int64_t M, int64_t dof, int64_t frame_joint,
                              const double* local, double* out) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    if (m.nj < 1 || m.jfast.empty() || frame_joint < 0 || frame_joint >= m.nj || dof < 1) {
      g_error = "mpn_jacobians: no kinematics set, or the frame's joint or dof out of range";
      return int64_t(-1);
    }
    for (int64_t k = frame_joint; k > 0; k = m.parents[k])
      if (m.jtype[k] != JT_FIXED && (m.jq[k] < 0 || m.jq[k] >= dof)) {
        g_error = "mpn_jacobians: a joint's coordinate index is out of range";
        return int64_t(-1);
      }
    const double* o = m.oMi.data();
    for (int64_t s = 0; s < M; ++s) {
      fk_fast(m, Q + dof * s);
      double* J = out + 6 * dof * s;
      std::fill(J, J + 6 * dof, 0.0);
      const double* F = o + 16 * frame_joint;
      double p[3];
      for (int a = 0; a < 3; ++a)
        p[a] = F[4 * a] * local[0] + F[4 * a + 1] * local[1] + F[4 * a + 2] * local[2] + F[4 * a + 3];
      for (int64_t k = frame_joint; k > 0; k = m.parents[k]) {
        const int64_t t = m.jtype[k];
        if (t == JT_FIXED) continue;
        const double* T = o + 16 * k;
        const double* ax = m.jaxis.data() + 3 * k;
        double z[3];
        for (int a = 0; a < 3; ++a) z[a] = T[4 * a] * ax[0] + T[4 * a + 1] * ax[1] + T[4 * a + 2] * ax[2];
        const int64_t c = m.jq[k];
        if (t == JT_REVOLUTE) {
          const double r[3] = {p[0] - T[3], p[1] - T[7], p[2] - T[11]};
          J[c] = z[1] * r[2] - z[2] * r[1];
          J[dof + c] = z[2] * r[0] - z[0] * r[2];
          J[2 * dof + c] = z[0] * r[1] - z[1] * r[0];
          J[3 * dof + c] = z[0];
          J[4 * dof + c] = z[1];
          J[5 * dof + c] = z[2];
        } else {
          J[c] = z[0];
          J[dof + c] = z[1];
          J[2 * dof + c] = z[2];
        }
      }
    }
    return M;
  });
}

namespace {

// The eigenvalues of J J^T, ascending, of the row-major (m, n) matrices s0 .. s1 - 1 of J, into
// out (M, m): Eigen's SelfAdjointEigenSolver (tridiagonalisation and implicit QL, eigenvalues
// only), what numpy.linalg.eigvalsh(J @ J.T) computes with LAPACK. A fixed-size solver for m = 6
// (a spatial Jacobian's rows: no allocation), a dynamic one otherwise. False when one did not
// converge.
template <int R>
bool jjt_eigenvalues(const double* J, int64_t s0, int64_t s1, int64_t m, int64_t n, double* out) {
  using RowMat = Eigen::Matrix<double, R, Eigen::Dynamic, Eigen::RowMajor>;
  using Sym = Eigen::Matrix<double, R, R>;
  Sym A(m, m);
  Eigen::SelfAdjointEigenSolver<Sym> es(m);
  for (int64_t s = s0; s < s1; ++s) {
    Eigen::Map<const RowMat> Js(J + m * n * s, m, n);
    A.noalias() = Js * Js.transpose();
    es.compute(A, Eigen::EigenvaluesOnly);
    if (es.info() != Eigen::Success) return false;
    for (int64_t i = 0; i < m; ++i) out[m * s + i] = es.eigenvalues()[i];
  }
  return true;
}

bool jjt_rows(const double* J, int64_t s0, int64_t s1, int64_t m, int64_t n, double* out) {
  return m == 6 ? jjt_eigenvalues<6>(J, s0, s1, m, n, out) : jjt_eigenvalues<Eigen::Dynamic>(J, s0, s1, m, n, out);
}

}  // namespace

// The eigenvalues of J J^T (ascending) of each of the M row-major (m, n) matrices in J (M, m, n),
// into out (M, m), for the manipulability profile's singular values (see jjt_eigenvalues), the
// rows split between `threads` threads (each row on its own: the same values). Returns M, or -1
// on error (1 <= m <= 64, n >= 1; or no convergence).
MPN_API int64_t mpn_jjt_eigenvalues(const double* J, int64_t M, int64_t m, int64_t n, int64_t threads, double* out) {
  return guarded([&] {
    if (M < 0 || m < 1 || m > 64 || n < 1) {
      g_error = "mpn_jjt_eigenvalues: need M >= 0, 1 <= m <= 64, n >= 1";
      return int64_t(-1);
    }
    const int64_t nt = std::max<int64_t>(1, std::min<int64_t>(threads, std::max<int64_t>(M, 1)));
    const int64_t per = (M + nt - 1) / nt;
    std::vector<char> ok(static_cast<size_t>(nt), 1);
    std::vector<std::thread> pool;
    for (int64_t k = 1; k < nt; ++k) {
      const int64_t s0 = k * per, s1 = std::min(M, s0 + per);
      if (s0 < s1) pool.emplace_back([&, k, s0, s1] { ok[k] = jjt_rows(J, s0, s1, m, n, out); });
    }
    ok[0] = jjt_rows(J, 0, std::min(M, per), m, n, out);
    for (auto& t : pool) t.join();
    if (std::find(ok.begin(), ok.end(), 0) != ok.end()) {
      g_error = "mpn_jjt_eigenvalues: the eigen solver did not converge";
      return int64_t(-1);
    }
    return M;
  });
}

// The helpers of mpn_rnea (below): the recursion runs on RB samples at once, each quantity an
// array of RB lanes (one sample each), so that the compiler turns each operation into one vector
// instruction on the lanes (the same operations in the same order as on one sample: every
// lane's torques are those of its sample alone, to the bit, whatever the block it lands in).
namespace {

#if defined(__GNUC__) || defined(__clang__)
#define MPN_INLINE inline __attribute__((always_inline))
#else
#define MPN_INLINE inline
#endif

// the lanes' loop of one x86-64 build for the CPUs with AVX2 (4 lanes a vector) beside the
// default one (SSE2: 2), chosen when the library is loaded (GCC's function multi-versioning, an
// ifunc: glibc's; not -march=native: the cache folder may be shared by other machines)
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && defined(__GLIBC__)
#define MPN_LANE_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define MPN_LANE_CLONES
#endif

constexpr int RB = 4;  // samples a block
#define MPN_LANES for (int b = 0; b < RB; ++b)

struct RneaJoint {  // per joint and lane: R, p its placement in its parent; w, v, dw, dv; n, f
  double R[9][RB], p[3][RB], w[3][RB], v[3][RB], dw[3][RB], dv[3][RB], n[3][RB], f[3][RB];
};

MPN_INLINE void cross_lanes(const double (&a)[3][RB], const double (&c)[3][RB], double (&o)[3][RB]) {
  MPN_LANES {
    o[0][b] = a[1][b] * c[2][b] - a[2][b] * c[1][b];
    o[1][b] = a[2][b] * c[0][b] - a[0][b] * c[2][b];
    o[2][b] = a[0][b] * c[1][b] - a[1][b] * c[0][b];
  }
}

MPN_INLINE void cross_lanes_c(const double (&a)[3][RB], const double* c, double (&o)[3][RB]) {  // a x c, c fixed
  MPN_LANES {
    o[0][b] = a[1][b] * c[2] - a[2][b] * c[1];
    o[1][b] = a[2][b] * c[0] - a[0][b] * c[2];
    o[2][b] = a[0][b] * c[1] - a[1][b] * c[0];
  }
}

MPN_INLINE void cross_c_lanes(const double* a, const double (&c)[3][RB], double (&o)[3][RB]) {  // a x c, a fixed
  MPN_LANES {
    o[0][b] = a[1] * c[2][b] - a[2] * c[1][b];
    o[1][b] = a[2] * c[0][b] - a[0] * c[2][b];
    o[2][b] = a[0] * c[1][b] - a[1] * c[0][b];
  }
}

// R^T x of each lane (R row-major): sum_k R[3 k + a] x[k]
MPN_INLINE void rot_t_lanes(const double (&R)[9][RB], const double (&x)[3][RB], double (&o)[3][RB]) {
  for (int a = 0; a < 3; ++a) MPN_LANES o[a][b] = R[a][b] * x[0][b] + R[3 + a][b] * x[1][b] + R[6 + a][b] * x[2][b];
}

// R x of each lane: sum_k R[3 a + k] x[k]
MPN_INLINE void rot_lanes(const double (&R)[9][RB], const double (&x)[3][RB], double (&o)[3][RB]) {
  for (int a = 0; a < 3; ++a)
    MPN_LANES o[a][b] = R[3 * a][b] * x[0][b] + R[3 * a + 1][b] * x[1][b] + R[3 * a + 2][b] * x[2][b];
}

// One block of RB samples: q[b], qd[b], qdd[b] the rows of lane b, tau[b] its output row; W the
// scratch of nj joints (W[0] the world: at rest, accelerating against gravity).
MPN_INLINE void rnea_block(const Model& m, const double* const (&q)[RB], const double* const (&qd)[RB],
                           const double* const (&qdd)[RB], double* const (&tau)[RB], int64_t dof,
                           const double* inertia, const double* gravity, RneaJoint* W) {
  const int64_t nj = m.nj;
  const double* jfast = m.jfast.data();
  const double* jaxis = m.jaxis.data();
  const int64_t* parents = m.parents.data();
  const int64_t* jtype = m.jtype.data();
  const int64_t* jq = m.jq.data();
  MPN_LANES for (int64_t k = 0; k < dof; ++k) tau[b][k] = 0.0;
  RneaJoint& w0 = W[0];
  for (int a = 0; a < 3; ++a) MPN_LANES {
    w0.w[a][b] = w0.v[a][b] = w0.dw[a][b] = 0.0;
    w0.dv[a][b] = -gravity[a];
  }
  for (int64_t j = 1; j < nj; ++j) {
    RneaJoint& J = W[j];
    const RneaJoint& P = W[parents[j]];
    const int64_t t = jtype[j];
    const double* f = jfast + FK_ROW * j;
    const int64_t c = jq[j];
    if (t == JT_REVOLUTE) {  // joint_local's terms, per lane
      double cs[RB], sn[RB];
      MPN_LANES {
        const double th = q[b][c];
        cs[b] = std::cos(th);
        sn[b] = std::sin(th);
      }
      for (int k = 0; k < 9; ++k) MPN_LANES J.R[k][b] = f[k] + cs[b] * f[9 + k] + sn[b] * f[18 + k];
      for (int k = 0; k < 3; ++k) MPN_LANES J.p[k][b] = f[27 + k];
    } else {
      for (int k = 0; k < 9; ++k) MPN_LANES J.R[k][b] = f[9 + k];
      for (int k = 0; k < 3; ++k) MPN_LANES {
        const double d = t == JT_PRISMATIC ? q[b][c] : 0.0;
        J.p[k][b] = f[27 + k] + d * f[30 + k];
      }
    }
    // the parent's motion at this joint's origin, in this joint's frame: R^T (x' + w' x p)
    double tv[3][RB], tdv[3][RB], x[3][RB];
    cross_lanes(P.w, J.p, x);
    for (int a = 0; a < 3; ++a) MPN_LANES tv[a][b] = P.v[a][b] + x[a][b];
    cross_lanes(P.dw, J.p, x);
    for (int a = 0; a < 3; ++a) MPN_LANES tdv[a][b] = P.dv[a][b] + x[a][b];
    rot_t_lanes(J.R, P.w, J.w);
    rot_t_lanes(J.R, tv, J.v);
    rot_t_lanes(J.R, P.dw, J.dw);
    rot_t_lanes(J.R, tdv, J.dv);
    if (t != JT_FIXED) {  // S qd: (axis qd, 0) revolute, (0, axis qd) prismatic; + S qdd + v x S qd
      const double* ax = jaxis + 3 * j;
      double sd[3][RB];
      for (int a = 0; a < 3; ++a) MPN_LANES sd[a][b] = ax[a] * qd[b][c];
      if (t == JT_REVOLUTE) {
        for (int a = 0; a < 3; ++a) MPN_LANES J.w[a][b] += sd[a][b];
        cross_lanes(J.w, sd, x);
        for (int a = 0; a < 3; ++a) MPN_LANES J.dw[a][b] += ax[a] * qdd[b][c] + x[a][b];
        cross_lanes(J.v, sd, x);
        for (int a = 0; a < 3; ++a) MPN_LANES J.dv[a][b] += x[a][b];
      } else {
        for (int a = 0; a < 3; ++a) MPN_LANES J.v[a][b] += sd[a][b];
        cross_lanes(J.w, sd, x);
        for (int a = 0; a < 3; ++a) MPN_LANES J.dv[a][b] += ax[a] * qdd[b][c] + x[a][b];
      }
    }
    // the bodies' force: I a + v x* I v, I the spatial inertia (mass mm, centre cm, Ic about it)
    const double* I = inertia + 13 * j;
    const double mm = I[0];
    const double* cm = I + 1;
    const double* Ic = I + 4;
    double hl[3][RB], al[3][RB], ch[3][RB], ca[3][RB];
    cross_lanes_c(J.w, cm, x);
    for (int a = 0; a < 3; ++a) MPN_LANES hl[a][b] = mm * (J.v[a][b] + x[a][b]);  // momentum m (v + w x c)
    cross_lanes_c(J.dw, cm, x);
    for (int a = 0; a < 3; ++a) MPN_LANES al[a][b] = mm * (J.dv[a][b] + x[a][b]);
    cross_c_lanes(cm, hl, ch);
    cross_c_lanes(cm, al, ca);
    double ha[3][RB], aa[3][RB];
    for (int a = 0; a < 3; ++a) MPN_LANES {
      ha[a][b] = Ic[3 * a] * J.w[0][b] + Ic[3 * a + 1] * J.w[1][b] + Ic[3 * a + 2] * J.w[2][b] + ch[a][b];  // Ic w + c x h
      aa[a][b] = Ic[3 * a] * J.dw[0][b] + Ic[3 * a + 1] * J.dw[1][b] + Ic[3 * a + 2] * J.dw[2][b] + ca[a][b];
    }
    double x1[3][RB], x2[3][RB], x3[3][RB];
    cross_lanes(J.w, ha, x1);
    cross_lanes(J.v, hl, x2);
    cross_lanes(J.w, hl, x3);
    for (int a = 0; a < 3; ++a) MPN_LANES {
      J.n[a][b] = aa[a][b] + x1[a][b] + x2[a][b];  // the force: moment n (at the origin), linear f
      J.f[a][b] = al[a][b] + x3[a][b];
    }
  }
  for (int64_t j = nj - 1; j >= 1; --j) {
    const RneaJoint& J = W[j];
    const int64_t t = jtype[j];
    if (t != JT_FIXED) {
      const double* ax = jaxis + 3 * j;
      const double (&g)[3][RB] = t == JT_REVOLUTE ? J.n : J.f;
      MPN_LANES tau[b][jq[j]] = ax[0] * g[0][b] + ax[1] * g[1][b] + ax[2] * g[2][b];
    }
    const int64_t par = parents[j];
    if (par <= 0) continue;
    RneaJoint& PJ = W[par];
    double Rf[3][RB], Rn[3][RB], pRf[3][RB];
    rot_lanes(J.R, J.f, Rf);
    rot_lanes(J.R, J.n, Rn);
    cross_lanes(J.p, Rf, pRf);
    for (int a = 0; a < 3; ++a) MPN_LANES {
      PJ.n[a][b] += Rn[a][b] + pRf[a][b];
      PJ.f[a][b] += Rf[a][b];
    }
  }
}

// mpn_rnea for rows [s0, s1), RB at a time (the last block's spare lanes repeat its last row
// into a scratch row); W: nj joints' scratch of this call
MPN_LANE_CLONES void rnea_rows(const Model& m, const double* Q, const double* QD, const double* QDD, int64_t s0,
                               int64_t s1, int64_t dof, const double* inertia, const double* gravity, double* out,
                               RneaJoint* W) {
  std::vector<double> spare(static_cast<size_t>(dof));
  for (int64_t s = s0; s < s1; s += RB) {
    const double* q[RB];
    const double* qd[RB];
    const double* qdd[RB];
    double* tau[RB];
    for (int b = 0; b < RB; ++b) {
      const int64_t r = std::min<int64_t>(s + b, s1 - 1);
      q[b] = Q + dof * r;
      qd[b] = QD + dof * r;
      qdd[b] = QDD + dof * r;
      tau[b] = s + b < s1 ? out + dof * (s + b) : spare.data();
    }
    rnea_block(m, q, qd, qdd, tau, dof, inertia, gravity, W);
  }
}

}  // namespace

// Inverse dynamics by the recursive Newton-Euler algorithm (Featherstone's, as pinocchio's rnea:
// the same torques to round-off, tested against it) for each of the M rows of Q, QD, QDD (M, dof:
// the planned joints' positions, velocities and accelerations; the held joints at rest at the
// values baked into the kinematic tables) into out (M, dof): each planned joint's generalized
// force. inertia (nj, 13): per joint, the mass, centre of mass (3) and rotational inertia about
// it (3x3 row-major) of the bodies it carries, in its frame (pin's model.inertias); gravity (3):
// the world's gravity acceleration (pin's model.gravity.linear). The rows are split between
// `threads` threads (each row on its own: the same torques). Returns M, or -1 on error.
//
// In each joint's frame: w, v its angular and linear velocity (at its origin), dw, dv its spatial
// acceleration (the world's is (0, -gravity)); a joint with rotation R and origin p in its
// parent's frame maps a motion (w', v') of the parent to (R^T w', R^T (v' + w' x p)), and a force
// (n, f) back to (R n + p x R f, R f).
MPN_API int64_t mpn_rnea(void* h, const double* Q, const double* QD, const double* QDD, int64_t M, int64_t dof,
                         const double* inertia, const double* gravity, int64_t threads, double* out) {
  return guarded([&] {
    const Model& m = *static_cast<const Model*>(h);
    if (m.nj < 1 || m.jfast.empty() || dof < 1 || M < 0) {
      g_error = "mpn_rnea: no kinematics set, or dof or M out of range";
      return int64_t(-1);
    }
    const int64_t nj = m.nj;
    for (int64_t k = 1; k < nj; ++k)
      if (m.jtype[k] != JT_FIXED && (m.jq[k] < 0 || m.jq[k] >= dof)) {
        g_error = "mpn_rnea: a joint's coordinate index is out of range";
        return int64_t(-1);
      }
    const int64_t nt = std::max<int64_t>(1, std::min<int64_t>(threads, std::max<int64_t>(M, 1)));
    std::vector<RneaJoint> W(static_cast<size_t>(nj * nt));
    std::vector<std::thread> pool;
    const int64_t per = (M + nt - 1) / nt;
    for (int64_t k = 1; k < nt; ++k) {
      const int64_t s0 = k * per, s1 = std::min(M, s0 + per);
      if (s0 < s1)
        pool.emplace_back(rnea_rows, std::cref(m), Q, QD, QDD, s0, s1, dof, inertia, gravity, out,
                          W.data() + nj * k);
    }
    rnea_rows(m, Q, QD, QDD, 0, std::min(M, per), dof, inertia, gravity, out, W.data());
    for (auto& t : pool) t.join();
    return M;
  });
}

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
    set_fast_fk(m);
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

// The convex-hull pre-test of each pair (after mpn_model_set_pairs): h1[p], h2[p] = the geometries
// tested in place of pair p's first and second ones (a mesh's hull added by mpn_model_add_geoms,
// or the geometry itself), or -1, -1 for no pre-test. The hull request is the pair's with its
// security margin widened by pad [m] (> 0: GJK's tolerance then cannot call touching hulls
// apart). Returns 0, or -1 on error (nothing changed).
MPN_API int64_t mpn_model_set_pair_hulls(void* h, int64_t np, const int64_t* h1, const int64_t* h2, double pad) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    const int64_t ngeom = static_cast<int64_t>(m.geoms.size());
    if (!m.ready || np != static_cast<int64_t>(m.pairs.size()) || !(pad > 0.0)) {
      g_error = "mpn_model_set_pair_hulls: pairs not set, wrong count or pad <= 0";
      return int64_t(-1);
    }
    for (int64_t p = 0; p < np; ++p) {
      const bool none = h1[p] < 0 && h2[p] < 0;
      if (!none && (h1[p] < 0 || h1[p] >= ngeom || h2[p] < 0 || h2[p] >= ngeom)) {
        g_error = "pair " + std::to_string(p) + ": hull geometry index out of range";
        return int64_t(-1);
      }
    }
    m.oMg.resize(m.geoms.size());  // hulls added after mpn_model_set_pairs (placed as their meshes)
    m.placed_at.resize(m.geoms.size(), 0);
    for (int64_t p = 0; p < np; ++p) {
      Pair& P = m.pairs[p];
      P.hcc.reset();
      P.pdir.clear();  // pieces_apart's warm starts (sized for the pieces it will meet)
      P.psup.clear();
      P.pcc.clear();
      // no pre-test with a negative margin: the hulls' distance request is unsigned, so
      // overlapping hulls (distance 0) would pass for clear
      if ((h1[p] < 0 && h2[p] < 0) || P.req.security_margin < 0.0) {
        P.h1 = P.h2 = -1;
        continue;
      }
      P.h1 = h1[p];
      P.h2 = h2[p];
      // GJK's answer on the hulls is trusted down to its tolerance: coal's default convergence
      // test (its gap below gjk_tolerance (1 + distance)), and a pad of at least 10 tolerances
      const double hp = std::max(pad, 10.0 * P.req.gjk_tolerance);
      P.hreq = P.req;
      P.hreq.gjk_convergence_criterion = coal::GJKConvergenceCriterion::Default;
      P.hreq.gjk_convergence_criterion_type = coal::GJKConvergenceCriterionType::Relative;
      P.hreq.gjk_max_iterations = std::max<size_t>(P.req.gjk_max_iterations, 256);
      P.hreq.security_margin = P.req.security_margin + hp;
      P.hreq.distance_upper_bound = P.hreq.security_margin + 1e-6;
      P.hpad = hp;
      P.hcd.reset();
      P.hdreq = coal::DistanceRequest(false, false, 0.0, 0.0);  // exact GJK distance, no witness points
      static_cast<coal::QueryRequest&>(P.hdreq) = static_cast<const coal::QueryRequest&>(P.hreq);  // GJK settings
      // the hull queries start GJK from the pair's last separating direction and support
      // vertices (consecutive states of a walk are close): fewer iterations, and the verdict is
      // still GJK's proof of separation by more than the padded margin
      P.hreq.gjk_initial_guess = coal::GJKInitialGuess::CachedGuess;
      P.hdreq.gjk_initial_guess = coal::GJKInitialGuess::CachedGuess;
    }
    return int64_t(0);
  });
}

// The convex pieces of meshes (after the pieces' geometries were added by mpn_model_add_geoms,
// placed as their meshes): piece i belongs to geometry owner[i], is geometry geom[i] and has the
// bounding sphere c[3 i ..], r[i] in its mesh's frame. A mesh's pieces must hold all its triangles
// (pieces_apart relies on it). Replaces any pieces set before. Returns 0, or -1 on error (nothing
// changed).
MPN_API int64_t mpn_model_set_pieces(void* h, int64_t n, const int64_t* owner, const int64_t* geom, const double* c,
                                     const double* r) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    const int64_t ngeom = static_cast<int64_t>(m.geoms.size());
    for (int64_t i = 0; i < n; ++i) {
      if (owner[i] < 0 || owner[i] >= ngeom || geom[i] < 0 || geom[i] >= ngeom || !(r[i] >= 0.0) ||
          (i && owner[i] < owner[i - 1])) {
        g_error = "mpn_model_set_pieces: piece " + std::to_string(i) +
                  ": geometry out of range, negative radius or owners not sorted";
        return int64_t(-1);
      }
    }
    for (Pair& P : m.pairs) {  // the warm starts and functors belong to the old pieces
      P.pdir.clear();
      P.psup.clear();
      P.pcc.clear();
    }
    m.pieces.clear();
    m.pc0.assign(n ? static_cast<size_t>(ngeom + 1) : 0, 0);
    for (int64_t i = 0; i < n; ++i) {
      m.pieces.push_back(Piece{geom[i], {c[3 * i], c[3 * i + 1], c[3 * i + 2]}, r[i]});
      ++m.pc0[owner[i] + 1];
    }
    for (int64_t g = 0; g < static_cast<int64_t>(m.pc0.size()) - 1; ++g) m.pc0[g + 1] += m.pc0[g];
    m.oMg.resize(m.geoms.size());
    m.placed_at.resize(m.geoms.size(), 0);
    return int64_t(0);
  });
}

// The collision witnesses (after mpn_model_set_pairs and the obstacles): witness vertex i belongs
// to geometry owner[i] (sorted) at V[3 i ..] in its frame; world pair pid[j] of robot mesh
// geometry wg[j] and kernel obstacle wk[j] gets the witness test, which the caller vouches for:
// the pair's other geometry is that obstacle's very solid (a primitive, not a mesh's box), wg[j]
// has witnesses and the pair's security margin is >= 0. Replaces any set before. Returns 0, or
// -1 on error (nothing changed).
MPN_API int64_t mpn_model_set_witnesses(void* h, int64_t nv, const int64_t* owner, const double* V, int64_t np,
                                        const int64_t* pid, const int64_t* wg, const int64_t* wk) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    const int64_t ngeom = static_cast<int64_t>(m.geoms.size());
    for (int64_t i = 0; i < nv; ++i) {
      if (owner[i] < 0 || owner[i] >= ngeom || (i && owner[i] < owner[i - 1])) {
        g_error = "mpn_model_set_witnesses: vertex " + std::to_string(i) + ": owner out of range or not sorted";
        return int64_t(-1);
      }
    }
    std::vector<int64_t> w0(static_cast<size_t>(ngeom + 1), 0);
    for (int64_t i = 0; i < nv; ++i) ++w0[owner[i] + 1];
    for (int64_t g = 0; g < ngeom; ++g) w0[g + 1] += w0[g];
    for (int64_t j = 0; j < np; ++j) {
      if (pid[j] < 0 || pid[j] >= m.nw || wg[j] < 0 || wg[j] >= ngeom || wk[j] < 0 || wk[j] >= m.no ||
          w0[wg[j] + 1] == w0[wg[j]] || (m.pairs[pid[j]].g1 != wg[j] && m.pairs[pid[j]].g2 != wg[j]) ||
          m.pairs[pid[j]].req.security_margin < 0.0) {
        g_error = "mpn_model_set_witnesses: pair " + std::to_string(j) + " out of range, without witnesses or margin < 0";
        return int64_t(-1);
      }
    }
    m.wv0 = std::move(w0);
    m.wv.assign(V, V + 3 * nv);
    for (Pair& P : m.pairs) P.wg = P.wk = -1;
    for (int64_t j = 0; j < np; ++j) {
      m.pairs[pid[j]].wg = wg[j];
      m.pairs[pid[j]].wk = wk[j];
    }
    return int64_t(0);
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

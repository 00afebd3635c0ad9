// The distance queries (part of mpnative.cpp's one translation unit, after mpn_certify.hpp): coal's
// pair distances (pin.computeDistance) and the certified validator's clearance profile.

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
      out[i] = pair_distance(m, p);
    }
    return int64_t(0);
  });
}

// out[i] = piece_bound of mesh distance pair pairs[i] at q with stop[i] (-inf: no pieces); the
// model's distance pairs are the np mesh pairs, then their np hulls. Returns 0, -1 on error.
MPN_API int64_t mpn_piece_bounds(void* h, const double* q, const int64_t* pairs, int64_t n, const double* stop,
                                 double* out) {
  Model& m = *static_cast<Model*>(h);
  return guarded([&] {
    const int64_t np = static_cast<int64_t>(m.dpairs.size()) / 2;
    ++m.epoch;
    fk(m, q);
    for (int64_t i = 0; i < n; ++i) {
      if (pairs[i] < 0 || pairs[i] >= np) {
        g_error = "mpn_piece_bounds: pair index out of range";
        return int64_t(-1);
      }
      out[i] = piece_bound(m, np, pairs[i], stop[i]);
    }
    return int64_t(0);
  });
}

namespace {

constexpr double CLEARANCE_EXACT_WITHIN = 0.02;  // as certified.distances.CLEARANCE_EXACT_WITHIN

// validator.clearance_profile at one configuration: among the world pairs whose sphere lower bound
// is below the best sphere upper bound, coal's hull distance, and the mesh distance where the hull
// distance is below `near` (CLEARANCE_EXACT_WITHIN; or infinity: every pair's own distance); the
// smallest value and its pair (the lowest index among equals). A pair's mesh distance is not asked
// when its hull distance, a lower bound of it, exceeds the smallest value found by more than
// PRUNE_SLACK (10 um: more than GJK's error at its default tolerance, 1e-6 (1 + d)): the pairs
// needing one go in order of hull distance, so the
// answer is the one every mesh distance would give, for fewer of them.
constexpr double PRUNE_SLACK = 1e-5;  // [m] as certified.validator._PRUNE_SLACK (10x GJK's default tolerance)

void clearance_at(Model& m, Cert& c, const double* q, const std::vector<int64_t>& world, double near,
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
  auto take = [&](double d, int64_t p) {
    if (arg < 0 || d < best || (d == best && p < arg)) best = d, arg = p;
  };
  const bool all = !(near < INF);  // every pair's own distance (a primitive pair's too, as before)
  std::vector<std::pair<double, int64_t>>& mesh = c.mesh_todo;
  mesh.clear();
  for (int64_t k = 0; k < nw; ++k) {
    if (!(c.e[k] <= best_ub)) continue;
    const int64_t p = world[k];
    const double h = pair_distance(m, c.np + p);
    ++cnt[0];
    if ((!c.hull_exact[p] || all) && h < near)
      mesh.emplace_back(h, p);
    else
      take(h, p);
  }
  std::sort(mesh.begin(), mesh.end());
  for (const auto& [h, p] : mesh) {
    if (arg >= 0 && h > best + PRUNE_SLACK) break;  // this and every later one: above the best
    take(pair_distance(m, p), p);
    ++cnt[1];
  }
  *d_out = best;
  *arg_out = arg;
}

}  // namespace

// validator.clearance_profile: out[m], arg[m] for each row of Q (M, dof): the clearance of the
// robot vs the world (hull distances, mesh distances within 2 cm; the profile's minimum row
// recomputed on the meshes) and its pair (-1: no world pair). cnt[0..1] += hull and mesh queries.
MPN_API int64_t mpn_clearance(void* h, const double* Q, int64_t M, double* out, int64_t* arg, int64_t* cnt) {
  return with_cert(h, [&](Model& m, Cert& c) {
    std::vector<int64_t> world;
    for (int64_t p = 0; p < c.np; ++p)
      if (c.pw[p]) world.push_back(p);
    for (int64_t r = 0; r < M; ++r) out[r] = INF, arg[r] = -1;
    if (world.empty() || M == 0) return int64_t(0);
    int64_t rmin = 0;
    for (int64_t r = 0; r < M; ++r) {
      clearance_at(m, c, Q + r * c.dof, world, CLEARANCE_EXACT_WITHIN, out + r, arg + r, cnt);
      if (out[r] < out[rmin]) rmin = r;
    }
    clearance_at(m, c, Q + rmin * c.dof, world, INF, out + rmin, arg + rmin, cnt);
    return int64_t(0);
  });
}

namespace {

// A call running on a thread of its own, and what it returned (its error message: g_error is
// per thread).
struct Background {
  std::thread th;
  int64_t rc = 0;
  std::string err;
  std::atomic<bool> finished{false};  // set when the call returned (mpn_finished)
};

// Run `call` (returning the library call's value) on a thread of its own for model h, returning at
// once (0, or -1 if a call is already running there): see mpn_clearance_start.
template <class F>
int64_t start_background(void* h, const char* who, F call) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    if (m.bg) {
      g_error = std::string(who) + ": a call is already running on this model (mpn_join first)";
      return int64_t(-1);
    }
    auto b = std::make_unique<Background>();
    Background* bp = b.get();
    bp->th = std::thread([call, bp] {
      bp->rc = call();
      if (bp->rc < 0) bp->err = g_error;
      bp->finished.store(true, std::memory_order_release);
    });
    m.bg = std::move(b);
    return int64_t(0);
  });
}

}  // namespace

// mpn_clearance on a thread of its own, returning at once (0, or -1 if it could not start): the
// caller keeps Q, out, arg and cnt alive and makes no other call on this model until mpn_join,
// which waits for it and returns what it returned. Lets the profile run beside the caller's
// other work (the caller's interpreter lock is not held by the thread).
MPN_API int64_t mpn_clearance_start(void* h, const double* Q, int64_t M, double* out, int64_t* arg, int64_t* cnt) {
  return start_background(h, "mpn_clearance_start", [h, Q, M, out, arg, cnt] { return mpn_clearance(h, Q, M, out, arg, cnt); });
}

// mpn_certify on a thread of its own, as mpn_clearance_start runs mpn_clearance (A, D, absd, out
// and cnt kept alive by the caller until mpn_join): a certification runs beside the caller's
// other work (retime_validated times the path while its geometry is certified).
MPN_API int64_t mpn_certify_start(void* h, int64_t kind, int64_t K, const double* A, const double* D,
                                  const double* absd, double tol, int64_t budget, double* out, int64_t* cnt) {
  return start_background(h, "mpn_certify_start", [h, kind, K, A, D, absd, tol, budget, out, cnt] {
    return mpn_certify(h, kind, K, A, D, absd, tol, budget, out, cnt);
  });
}

// 1 when the call mpn_clearance_start or mpn_certify_start began has returned (mpn_join then
// waits for nothing) or none is running, else 0: a poll that never waits.
MPN_API int64_t mpn_finished(void* h) {
  const Model& m = *static_cast<Model*>(h);
  return !m.bg || m.bg->finished.load(std::memory_order_acquire) ? 1 : 0;
}

// Wait for the call mpn_clearance_start or mpn_certify_start began (0 if none): its return value, its error in
// mpn_last_error.
MPN_API int64_t mpn_join(void* h) {
  return guarded([&] {
    Model& m = *static_cast<Model*>(h);
    if (!m.bg) return int64_t(0);
    m.bg->th.join();
    const int64_t rc = m.bg->rc;
    const std::string err = m.bg->err;
    m.bg.reset();
    if (rc < 0) g_error = err;
    return rc;
  });
}


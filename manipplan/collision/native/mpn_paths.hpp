// Path shortcutting in one call (part of mpnative.cpp's one translation unit, after
// mpn_check.hpp): manipplan.paths.shortcut's three steps (greedy vertex reduction, random
// shortcuts between points on the path, greedy vertex reduction again) with every new segment
// checked by mpn_segment_between's walk (its start not assumed free), as the planner checker's
// segment_valid does. The Python loop costs ~2.5 ms of interpreter work per MBM Panda answer
// around ~2 ms of segment checks; here it costs nothing beside them.
//
// The arithmetic is paths.shortcut's, operation for operation, so that both give the same path:
// segment lengths as np.linalg.norm(..., axis=1) computes them (numpy's pairwise sum of the
// squares), the gains' norms as ndarray.dot does (a sequential sum), the joint differences as
// Robot.distance (the short way round continuous joints, Python's floor modulo) and the points on
// segments as _point_on (wrapped as Robot.wrap); the uniform draws come from the caller (two per
// attempt, as the Python loop reads them).

namespace {

// numpy's pairwise summation of n contiguous doubles (its add.reduce over a row): 8 accumulators
// from 8 values on, halves above 128 values.
double np_pairwise_sum(const double* a, int64_t n) {
  if (n < 8) {
    double res = 0.0;
    for (int64_t i = 0; i < n; ++i) res += a[i];
    return res;
  }
  if (n <= 128) {
    double r[8];
    for (int j = 0; j < 8; ++j) r[j] = a[j];
    int64_t i = 8;
    for (; i < n - (n % 8); i += 8)
      for (int j = 0; j < 8; ++j) r[j] += a[i + j];
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += a[i];
    return res;
  }
  int64_t n2 = n / 2;
  n2 -= n2 % 8;
  return np_pairwise_sum(a, n2) + np_pairwise_sum(a + n2, n - n2);
}

struct Shortcutter {
  Model& m;
  int64_t dof;
  double resolution;
  bool cyclic;  // some joint is continuous
  std::chrono::steady_clock::time_point t0;
  std::vector<double> d, q, sq;
  int64_t checked = 0, segments = 0;

  bool continuous(int64_t i) const { return is_continuous(m, i); }

  // Robot.distance(a, b) into out (b - a without continuous joints)
  void diff(const double* a, const double* b, double* out) const {
    for (int64_t i = 0; i < dof; ++i) {
      const double x = b[i] - a[i];
      out[i] = cyclic && continuous(i) ? wrap_pi(x) : x;
    }
  }

  double seq_norm(const double* v) const {  // math.sqrt(float(v.dot(v)))
    double s = 0.0;
    for (int64_t i = 0; i < dof; ++i) s += v[i] * v[i];
    return std::sqrt(s);
  }

  double row_norm(const double* v) {  // one row of np.linalg.norm(V, axis=1)
    for (int64_t i = 0; i < dof; ++i) sq[i] = v[i] * v[i];
    return std::sqrt(np_pairwise_sum(sq.data(), dof));
  }

  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

  // mpn_segment_between(a, b, resolution, first = 0)'s verdict
  bool segment_free(const double* a, const double* b) {
    const int64_t n = segment_steps(m, a, b, dof, resolution, d.data());
    int64_t cnt = 0;
    const int64_t r = pruned_walk(m, a, d.data(), dof, n, 0, q.data(), &cnt);
    checked += cnt;
    ++segments;
    return r == 1;
  }

  // paths._reduce_vertices: from each kept waypoint to the farthest one reachable in a straight
  // free segment; past t_end [s] every remaining waypoint is kept
  std::vector<double> reduce(const std::vector<double>& path, double t_end) {
    const int64_t n = static_cast<int64_t>(path.size()) / dof;
    std::vector<double> out(path.begin(), path.begin() + dof);
    int64_t i = 0;
    while (i < n - 1) {
      int64_t j = n - 1;
      while (j > i + 1) {
        if (elapsed() > t_end) {
          j = i + 1;
          break;
        }
        if (segment_free(&path[i * dof], &path[j * dof])) break;
        --j;
      }
      out.insert(out.end(), path.begin() + j * dof, path.begin() + (j + 1) * dof);
      i = j;
    }
    return out;
  }

  // paths._point_on: the point a fraction f along segment i
  void point_on(const std::vector<double>& path, int64_t i, double f, double* out) const {
    const double* a = &path[i * dof];
    const double* b = &path[(i + 1) * dof];
    if (!cyclic) {
      for (int64_t k = 0; k < dof; ++k) out[k] = a[k] + f * (b[k] - a[k]);
      return;
    }
    for (int64_t k = 0; k < dof; ++k) {
      const double x = b[k] - a[k];
      const double v = a[k] + f * (continuous(k) ? wrap_pi(x) : x);
      out[k] = continuous(k) ? wrap_pi(v) : v;
    }
  }
};

}  // namespace

// manipplan.paths.shortcut of `path` (n, dof) at `resolution`: reduce, then up to `attempts`
// random shortcuts (attempts < 0: max(60, 10 * the reduced path's length)) reading uniforms[2k],
// uniforms[2k + 1] (in [0, 1)) at attempt k, stopping after `patience` attempts in a row that gain
// less than `min_gain` of the length or at `time_limit` [s], then reduce again (within another
// 5 % of time_limit). The result (at most `cap` rows) goes to out; counts[0] its rows, counts[1]
// the states checked, counts[2] the segments checked.
MPN_API int64_t mpn_shortcut(void* h, const double* path, int64_t n, int64_t dof, double resolution,
                             const double* uniforms, int64_t n_uniforms, int64_t attempts, int64_t patience,
                             double min_gain, double time_limit, double* out, int64_t cap, int64_t* counts) {
  Model& m = *static_cast<Model*>(h);
  if (!m.ready) return -1;
  return guarded([&] {
    if (!(resolution > 0.0)) {
      g_error = "mpn_shortcut: resolution must be > 0";
      return int64_t(-1);
    }
    if (n < 1 || dof < 1) {
      g_error = "mpn_shortcut: empty path";
      return int64_t(-1);
    }
    bool cyclic = false;
    for (int64_t i = 0; i < dof; ++i) cyclic = cyclic || is_continuous(m, i);
    Shortcutter s{m, dof, resolution, cyclic, std::chrono::steady_clock::now(), std::vector<double>(dof),
                  std::vector<double>(dof), std::vector<double>(dof)};
    std::vector<double> p(path, path + n * dof);
    if (n > 2) {
      p = s.reduce(p, time_limit);
      int64_t rows = static_cast<int64_t>(p.size()) / dof;
      const int64_t todo = attempts >= 0 ? attempts : std::max<int64_t>(60, 10 * rows);
      if (2 * todo > n_uniforms) {
        g_error = "mpn_shortcut: " + std::to_string(todo) + " attempts need " + std::to_string(2 * todo) +
                  " uniforms, got " + std::to_string(n_uniforms);
        return int64_t(-1);
      }
      int64_t stale = 0;
      bool lengths = false;
      std::vector<double> seg_len, cum, qa(dof), qb(dof), v(dof), next;
      for (int64_t k = 0; k < todo; ++k) {
        if (stale >= patience || s.elapsed() >= time_limit || rows <= 2) break;
        const int64_t segs = rows - 1;
        if (!lengths) {
          seg_len.resize(segs);
          cum.assign(1, 0.0);
          double run = 0.0;
          for (int64_t i = 0; i < segs; ++i) {
            s.diff(&p[i * dof], &p[(i + 1) * dof], v.data());
            seg_len[i] = s.row_norm(v.data());
            run = i == 0 ? seg_len[0] : run + seg_len[i];
            cum.push_back(run);
          }
          lengths = true;
        }
        const double total = cum.back();
        if (total <= 0.0) break;
        double u = total * uniforms[2 * k], w = total * uniforms[2 * k + 1];
        if (w < u) std::swap(u, w);
        const auto index = [&](double x) {  // min(searchsorted(cum, x, "right") - 1, segs - 1)
          const int64_t i = static_cast<int64_t>(std::upper_bound(cum.begin(), cum.end(), x) - cum.begin()) - 1;
          return std::min(i, segs - 1);
        };
        const int64_t ia = index(u), ib = index(w);
        if (ib - ia < 1) {
          ++stale;
          continue;
        }
        s.point_on(p, ia, (u - cum[ia]) / std::max(seg_len[ia], 1e-12), qa.data());
        s.point_on(p, ib, (w - cum[ib]) / std::max(seg_len[ib], 1e-12), qb.data());
        s.diff(qa.data(), &p[(ia + 1) * dof], v.data());
        double old = s.seq_norm(v.data()) + (cum[ib] - cum[ia + 1]);
        s.diff(&p[ib * dof], qb.data(), v.data());
        old += s.seq_norm(v.data());
        s.diff(qa.data(), qb.data(), v.data());
        const double gain = old - s.seq_norm(v.data());
        if (gain <= min_gain * total || !s.segment_free(qa.data(), qb.data())) {
          ++stale;
          continue;
        }
        stale = 0;
        // path[:ia + 1], qa, qb, path[ib + 1:], without a row within 1e-9 of the row before it
        std::vector<double> joined(p.begin(), p.begin() + (ia + 1) * dof);
        joined.insert(joined.end(), qa.begin(), qa.end());
        joined.insert(joined.end(), qb.begin(), qb.end());
        joined.insert(joined.end(), p.begin() + (ib + 1) * dof, p.end());
        const int64_t jr = static_cast<int64_t>(joined.size()) / dof;
        next.assign(joined.begin(), joined.begin() + dof);
        for (int64_t r = 1; r < jr; ++r) {
          for (int64_t i = 0; i < dof; ++i) v[i] = joined[r * dof + i] - joined[(r - 1) * dof + i];
          if (s.row_norm(v.data()) > 1e-9) next.insert(next.end(), joined.begin() + r * dof, joined.begin() + (r + 1) * dof);
        }
        p.swap(next);
        rows = static_cast<int64_t>(p.size()) / dof;
        lengths = false;
      }
      p = s.reduce(p, time_limit + 0.05 * time_limit);
    }
    const int64_t rows = static_cast<int64_t>(p.size()) / dof;
    if (rows > cap) {
      g_error = "mpn_shortcut: " + std::to_string(rows) + " rows, room for " + std::to_string(cap);
      return int64_t(-1);
    }
    std::copy(p.begin(), p.end(), out);
    counts[0] = rows;
    counts[1] = s.checked;
    counts[2] = s.segments;
    return int64_t(0);
  });
}

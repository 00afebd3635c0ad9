// Per-sample kernels of the answer's checks (part of mpnative.cpp's one translation unit; no
// model needed): a timed trajectory's samples. At 1 kHz a 10 s trajectory is 10,000 samples:
// numpy's steps of Trajectory.path_state and _at_state broadcast over the joints (inner loops of
// n elements) and gather the pieces' coefficients, 6.0 ms for 17,500 x 6 samples (q, qd, qdd);
// here one pass over them, 1.1 ms.

namespace {

// numpy's searchsorted(a, v, side="right") - 1, clipped to [0, hi]: the interval of v
inline int64_t interval_of(const double* a, int64_t len, double v, int64_t hi) {
  int64_t k = static_cast<int64_t>(std::upper_bound(a, a + len, v) - a) - 1;
  return k < 0 ? 0 : (k > hi ? hi : k);
}

// numpy's clip(v, lo, hi) of one double (NaN stays NaN; a tie gives the bound)
inline double clip_np(double v, double lo, double hi) {
  const double a = (std::isnan(v) || v > lo) ? v : lo;
  return (std::isnan(a) || a < hi) ? a : hi;
}

}  // namespace

// The samples of a TOPP-RA trajectory at times ts (M): per sample, the path state (s, sd, sdd) of
// Trajectory.path_state (times tg (N) of the grid points, path velocities sd (N), the constant
// path accelerations u (N - 1) of the grid intervals, the grid points g (N); times clamped to
// [0, duration], sd and sdd 0 outside it), then q, qd, qdd of Trajectory._at_state on the
// piecewise cubic (c: (4, K, n) coefficients, x (K + 1) breakpoints; positions only when
// `positions`). The same arithmetic operation for operation as the numpy code (this file is built
// without fused multiply-adds): the same values to the bit. Outputs s_out (M), q_out (M, n; may
// be null when !positions), qd_out, qdd_out (M, n). Returns M, or -1 on bad sizes.
MPN_API int64_t mpn_sample_timed(const double* tg, const double* sd, const double* u, const double* g, int64_t N,
                                 const double* c, const double* x, int64_t K, int64_t n, const double* ts,
                                 int64_t M, double duration, int64_t positions, double* s_out, double* q_out,
                                 double* qd_out, double* qdd_out) {
  if (N < 2 || K < 1 || n < 1 || M < 0 || (positions && !q_out)) {
    g_error = "mpn_sample_timed: a trajectory of at least 2 grid points and a spline of at least 1 piece";
    return -1;
  }
  const int64_t KN = K * n;
  for (int64_t j = 0; j < M; ++j) {
    const double t = ts[j];
    const bool inside = t >= 0.0 && t <= duration;
    const double tc = clip_np(t, 0.0, duration);
    const int64_t i = interval_of(tg, N, tc, N - 2);
    const double dt = tc - tg[i];
    const double ui = u[i];
    double sdv = sd[i] + ui * dt;
    sdv = (sdv >= 0.0 || std::isnan(sdv)) ? sdv : 0.0;  // np.maximum(., 0)
    const double s = clip_np(g[i] + sd[i] * dt + 0.5 * ui * dt * dt, g[i], g[i + 1]);
    if (!inside) sdv = 0.0;
    const double uu = inside ? ui : 0.0;
    s_out[j] = s;
    const int64_t k = interval_of(x, K + 1, s, K - 1);
    const double h = s - x[k];
    const double* c0 = c + k * n;
    const double* c1 = c0 + KN;
    const double* c2 = c1 + KN;
    const double* c3 = c2 + KN;
    const double sd2 = sdv * sdv;
    double* qd = qd_out + j * n;
    double* qdd = qdd_out + j * n;
    for (int64_t a = 0; a < n; ++a) {
      double d1 = 3.0 * c0[a];
      d1 *= h;
      d1 += 2.0 * c1[a];
      d1 *= h;
      d1 += c2[a];
      double d2 = 6.0 * c0[a];
      d2 *= h;
      d2 += 2.0 * c1[a];
      qd[a] = d1 * sdv;
      const double acc = d2 * sd2;
      qdd[a] = acc + d1 * uu;
    }
    if (positions) {
      double* q = q_out + j * n;
      for (int64_t a = 0; a < n; ++a) {
        double v = c0[a] * h;
        v += c1[a];
        v *= h;
        v += c2[a];
        v *= h;
        v += c3[a];
        q[a] = v;
      }
    }
  }
  return M;
}

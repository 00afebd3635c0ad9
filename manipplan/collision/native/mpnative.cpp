// manipplan's compiled exact collision checker: the sphere broadphase of
// manipplan/collision/_kernels.py (same arrays and margins; its sphere tests, with obstacle AABB
// pre-tests in front and the world pairs grouped by rigid group and obstacle) in front of coal's
// exact narrowphase, called through coal's C++ API, one call per state, per batch or per segment
// walk; and single-pair distances (pin.computeDistance) in one call per configuration. A pair the
// spheres clear is free under coal (the balls contain every triangle, obstacles are solids,
// padding and EPS are added), so the answers are coal's.
//
// A C ABI (loaded with ctypes; no OMPL), and, built with MPN_PYTHON (Python's headers found), the
// per-state calls as a CPython extension module in the same file (mpn_python.hpp): see
// manipplan/collision/native/__init__.py for the build (at first use, into the user's cache folder)
// and the Python side.
//
// The narrowphase of a pair is what pinocchio's computeCollision(geom_model, geom_data, pair) does:
// coal::ComputeCollision(o1, o2)(oM1, oM2, request, result) with the pair's collision request (the
// caller passes the fields of pin's requests), distance_upper_bound = security_margin + 1e-6 as
// pinocchio sets it, placements oMg = oMi[parent joint] * geometry placement, on pin's own coal
// geometry objects (their addresses come from Python: ``geometry.id()``), not copies.

#ifdef MPN_PYTHON
#define PY_SSIZE_T_CLEAN
#include <Python.h>  // first, as Python asks
#endif

#include <coal/collision.h>
#include <coal/config.hh>
#include <coal/distance.h>
#include <coal/BVH/BVH_model.h>
#include <coal/shape/convex.h>
#include <coal/narrowphase/support_functions.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <cstdint>
#include <cstring>
#include <exception>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#define MPN_API extern "C" __attribute__((visibility("default")))

// The parts, one job each: headers of this one translation unit (the build compiles this file
// only; they share its anonymous namespace and use what the ones before them declare).
#include "mpn_model.hpp"     // the model, FK, placements, obstacle SDFs, the exact pair query
#include "mpn_setup.hpp"     // C ABI: version, probes, the model from Python's tables
#include "mpn_check.hpp"     // C ABI: state, batch and segment checks, the pruned segment walk
#include "mpn_paths.hpp"     // C ABI: path shortcutting with the pruned segment walk
#include "mpn_tables.hpp"    // C ABI: self pairs' cell tables (proofs per cell of one or two joints)
#include "mpn_certify.hpp"   // C ABI: the certified search and its tables
#include "mpn_distance.hpp"  // C ABI: pair distances, the clearance profile
#include "mpn_samples.hpp"   // C ABI: a timed trajectory's samples (no model needed)

#ifdef MPN_PYTHON
#include "mpn_python.hpp"    // the per-state calls as a CPython extension module
#endif

namespace {

// here, where Cert, SegBounds and Background are complete
Model::~Model() {
  if (bg && bg->th.joinable()) bg->th.join();  // its thread uses this model
}
Cert::~Cert() = default;

}  // namespace

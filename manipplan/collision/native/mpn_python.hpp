// The per-state calls as a CPython extension module (part of mpnative.cpp's one translation unit,
// compiled only with MPN_PYTHON, i.e. when the build found Python's headers): the same library
// file, imported a second time as module ``manipplan_mpnative``, beside the C ABI that ctypes
// loads. A planner asks about one state or one motion at a time; through ctypes each call pays
// argument conversion, a copy of the state into a numpy buffer and a GIL release (~3-4 us on a
// 2.7 us check); here it reads the planner's list or a float64 array directly (~0.1 us).
//
// check holds the GIL while it runs (a few microseconds); segment_between releases it around the
// walk, as the ctypes entry points do: callers that use a model from several threads serialize
// the calls under their own lock (SphereBroadphaseChecker does), as before.
//
// Both take an optional last argument `indexed`: true reads q as q[0] .. q[dof-1] (one
// __getitem__ each, ~0.07 us) instead of as a sequence: the OMPL wheel's RealVectorState has only
// __getitem__ (a slice of it, a new list, costs ~2 us) and does not bound its index, so the
// caller guarantees that q holds dof values (the planner bridge: a state of its dof-dimensional
// space).

namespace {

PyObject* g_py_error = nullptr;  // raised on a C++ error (set_error: NativeUnavailable)

// The dof joint values of `o` into out: a list or tuple of numbers, a C-contiguous float64 buffer
// (a numpy array), or any other sequence of numbers. False with a Python error set otherwise.
bool read_q(PyObject* o, Py_ssize_t dof, double* out) {
  if (PyList_CheckExact(o) || PyTuple_CheckExact(o)) {
    const Py_ssize_t n = PySequence_Fast_GET_SIZE(o);
    if (n != dof) {
      PyErr_Format(PyExc_ValueError, "expected %zd joint values, got %zd", dof, n);
      return false;
    }
    PyObject** items = PySequence_Fast_ITEMS(o);
    for (Py_ssize_t i = 0; i < n; ++i) {
      PyObject* x = items[i];
      if (PyFloat_CheckExact(x)) {
        out[i] = PyFloat_AS_DOUBLE(x);
      } else {
        const double v = PyFloat_AsDouble(x);
        if (v == -1.0 && PyErr_Occurred()) return false;
        out[i] = v;
      }
    }
    return true;
  }
  if (PyObject_CheckBuffer(o)) {
    Py_buffer view;
    if (PyObject_GetBuffer(o, &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) == 0) {
      const char* f = view.format ? view.format : "B";
      if (*f == '<' || *f == '@' || *f == '=') ++f;
      const bool ok = f[0] == 'd' && f[1] == '\0' && view.itemsize == 8 && view.len == 8 * dof;
      if (ok) std::memcpy(out, view.buf, static_cast<size_t>(8 * dof));
      PyBuffer_Release(&view);
      if (ok) return true;
    } else {
      PyErr_Clear();
    }
  }
  PyObject* seq = PySequence_Fast(o, "joint values: expected a sequence of numbers");
  if (!seq) return false;
  const bool ok = read_q(seq, dof, out);  // a list or tuple now
  Py_DECREF(seq);
  return ok;
}

// q[0] .. q[dof-1] of `o` into out (see `indexed` above: o must hold dof values).
bool read_q_indexed(PyObject* o, Py_ssize_t dof, double* out) {
  for (Py_ssize_t i = 0; i < dof; ++i) {
    PyObject* k = PyLong_FromSsize_t(i);  // a cached small int
    if (!k) return false;
    PyObject* x = PyObject_GetItem(o, k);
    Py_DECREF(k);
    if (!x) return false;
    const double v = PyFloat_CheckExact(x) ? PyFloat_AS_DOUBLE(x) : PyFloat_AsDouble(x);
    Py_DECREF(x);
    if (v == -1.0 && PyErr_Occurred()) return false;
    out[i] = v;
  }
  return true;
}

constexpr Py_ssize_t MAX_DOF = 512;  // the calls' state buffers are on the stack

// The model of handle `h` (an int), ready, with dof in [1, MAX_DOF].
Model* model_of(PyObject* h, Py_ssize_t dof) {
  void* p = PyLong_AsVoidPtr(h);
  if (!p) {
    if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "null model handle");
    return nullptr;
  }
  Model* m = static_cast<Model*>(p);
  if (!m->ready) {
    PyErr_SetString(g_py_error ? g_py_error : PyExc_RuntimeError, "model not finished (mpn_model_set_pairs not called)");
    return nullptr;
  }
  if (dof < 1 || dof > MAX_DOF) {
    PyErr_Format(PyExc_ValueError, "dof must be in [1, %zd], got %zd", MAX_DOF, dof);
    return nullptr;
  }
  return m;
}

// The model and dof of a call whose first two arguments are (handle, dof), given `want`
// arguments and optionally `indexed` after them: nullptr with a Python error set otherwise
// (`usage` for a wrong count).
Model* model_args(PyObject* const* args, Py_ssize_t nargs, Py_ssize_t want, const char* usage, Py_ssize_t& dof,
                  bool& indexed) {
  if (nargs != want && nargs != want + 1) {
    PyErr_SetString(PyExc_TypeError, usage);
    return nullptr;
  }
  indexed = false;
  if (nargs == want + 1) {
    const int t = PyObject_IsTrue(args[want]);
    if (t < 0) return nullptr;
    indexed = t == 1;
  }
  dof = PyLong_AsSsize_t(args[1]);
  if (dof == -1 && PyErr_Occurred()) return nullptr;
  return model_of(args[0], dof);
}

bool read_arg(PyObject* o, Py_ssize_t dof, double* out, bool indexed) {
  return indexed ? read_q_indexed(o, dof, out) : read_q(o, dof, out);
}

PyObject* raise_last() {
  PyErr_SetString(g_py_error ? g_py_error : PyExc_RuntimeError, g_error.c_str());
  return nullptr;
}

// check(handle, dof, q[, indexed]) -> bool: mpn_check on q (the planes off, as there).
PyObject* py_check(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  Py_ssize_t dof = 0;
  bool indexed = false;
  Model* m = model_args(args, nargs, 3, "check(handle, dof, q[, indexed])", dof, indexed);
  if (!m) return nullptr;
  double q[MAX_DOF];
  if (!read_arg(args[2], dof, q, indexed)) return nullptr;
  m->planes = false;
  const int64_t r = guarded([&] { return int64_t(check_state(*m, q)); });
  m->planes = true;
  if (r < 0) return raise_last();
  return PyBool_FromLong(r);
}

// segment_between(handle, dof, a, b, resolution, start_valid[, indexed]) -> (free, states checked,
// steps n): mpn_segment_between.
PyObject* py_segment_between(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  Py_ssize_t dof = 0;
  bool indexed = false;
  Model* m = model_args(args, nargs, 6, "segment_between(handle, dof, a, b, resolution, start_valid[, indexed])", dof,
                        indexed);
  if (!m) return nullptr;
  double a[MAX_DOF], b[MAX_DOF], q[MAX_DOF];
  if (!read_arg(args[2], dof, a, indexed) || !read_arg(args[3], dof, b, indexed)) return nullptr;
  const double res = PyFloat_AsDouble(args[4]);
  if (res == -1.0 && PyErr_Occurred()) return nullptr;
  const int start_valid = PyObject_IsTrue(args[5]);
  if (start_valid < 0) return nullptr;
  int64_t checked = 0, n = 0, r = 0;
  Py_BEGIN_ALLOW_THREADS  // a walk may take a millisecond: other Python threads run meanwhile
  r = mpn_segment_between(m, a, b, dof, res, start_valid, q, &checked, &n);
  Py_END_ALLOW_THREADS
  if (r < 0) return raise_last();
  return Py_BuildValue("(OLL)", r == 1 ? Py_True : Py_False, static_cast<long long>(checked),
                       static_cast<long long>(n));
}

PyObject* py_set_error(PyObject*, PyObject* cls) {
  Py_XINCREF(cls);
  PyObject* old = g_py_error;
  g_py_error = cls;
  Py_XDECREF(old);
  Py_RETURN_NONE;
}

PyObject* py_abi(PyObject*, PyObject*) { return PyLong_FromLongLong(mpn_abi_version()); }

PyMethodDef py_methods[] = {
    {"check", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(py_check)), METH_FASTCALL,
     "check(handle, dof, q[, indexed]) -> bool: q collision-free (mpn_check)"},
    {"segment_between", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(py_segment_between)),
     METH_FASTCALL,
     "segment_between(handle, dof, a, b, resolution, start_valid[, indexed]) -> (free, states checked, steps) "
     "(mpn_segment_between)"},
    {"set_error", py_set_error, METH_O, "set_error(cls): the exception class raised on a C++ error"},
    {"abi", py_abi, METH_NOARGS, "abi() -> the library's ABI version"},
    {nullptr, nullptr, 0, nullptr}};

PyModuleDef py_module = {PyModuleDef_HEAD_INIT, "manipplan_mpnative",
                         "manipplan's compiled checker: the per-state calls (see mpn_python.hpp)", -1, py_methods,
                         nullptr, nullptr, nullptr, nullptr};

}  // namespace

extern "C" __attribute__((visibility("default"))) PyObject* PyInit_manipplan_mpnative() {
  return PyModule_Create(&py_module);
}

// The floor of the free-arm step, column (e) of benchmarks/bench_simulate.py: a bare loop of
// pinocchio::aba and the semi-implicit Euler update, and nothing else.
//
// Benchmark-only: it is compiled by cyclic_arm.native.build (the compiler, flags, headers,
// cache and trust rules of cyclic_arm/native/steps.cpp) into its own cache folder, and is
// never part of the package. What the shipped FreeStep does per step beyond this loop: it
// reads the feed-forward row b_j, forms tau = b_j - D qdot, and copies [q; qdot] into the
// interval's rows.

#include <Python.h>

#include <boost/python.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/multibody.hpp>

#include <string>

namespace bp = boost::python;
using Vec = Eigen::VectorXd;

namespace {

// A C-contiguous float64 buffer of a numpy array, held for the call (as in steps.cpp).
class Buffer {
 public:
  Buffer(const bp::object& obj, const char* name, Py_ssize_t size, bool writable) {
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj.ptr(), &view_, flags) != 0) bp::throw_error_already_set();
    const bool f64 = view_.format != nullptr && std::string(view_.format) == "d";
    if (!f64 || view_.len != size * Py_ssize_t(sizeof(double))) {
      PyBuffer_Release(&view_);
      PyErr_SetString(PyExc_ValueError,
                      (std::string(name) + ": expected " + std::to_string(size) + " contiguous float64").c_str());
      bp::throw_error_already_set();
    }
  }
  ~Buffer() { PyBuffer_Release(&view_); }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  double* data() const { return static_cast<double*>(view_.buf); }

 private:
  Py_buffer view_{};
};

// Integrates ns steps from x = [q; qdot] [rad, rad/s] (updated in place) under the constant
// torque tau [N m]: qddot = aba(q, qdot, tau), qdot += dt qddot, q += dt qdot, with dt [s].
// The GIL is released for the loop, as FreeStep releases it.
void run(bp::object model_obj, bp::object data_obj, bp::object x_obj, bp::object tau_obj, double dt, long ns) {
  const pinocchio::Model& model = bp::extract<const pinocchio::Model&>(model_obj);
  pinocchio::Data& data = bp::extract<pinocchio::Data&>(data_obj);
  const int n = model.nv;
  if (model.nq != n) {
    PyErr_SetString(PyExc_ValueError, "model: the floor needs nq == nv");
    bp::throw_error_already_set();
  }
  Buffer x(x_obj, "x", 2 * n, true), t(tau_obj, "tau", n, false);
  Eigen::Map<Vec> q(x.data(), n), v(x.data() + n, n);
  const Vec tau = Eigen::Map<const Vec>(t.data(), n);
  PyThreadState* state = PyEval_SaveThread();
  for (long j = 0; j < ns; ++j) {
    pinocchio::aba(model, data, q, v, tau);
    v += dt * data.ddq;
    q += dt * v;
  }
  PyEval_RestoreThread(state);
}

// Calls fn(): the one function whose calls valgrind --tool=callgrind counts, with
// --collect-atstart=no --toggle-collect='*measured*', so that the interpreter's start-up and
// imports (which vary from run to run by millions of instructions) stay out of the count.
void measured(bp::object fn) { fn(); }

}  // namespace

BOOST_PYTHON_MODULE(_aba_floor) {
  bp::def("run", &run, "run(model, data, x, tau, dt, ns): ns bare aba + semi-implicit Euler steps, x in place.");
  bp::def("measured", &measured, "measured(fn): calls fn() (for callgrind's --toggle-collect).");
}

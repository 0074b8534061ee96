// The step loops of cyclic_arm, compiled: each class runs one interval in one call, without the GIL.
//
// FreeStep: the loop of cyclic_arm.integrator.IntervalIntegrator (its common case: scalar damping D,
// a time-only disturbance, no sampled position loop). Per step tau = b_j - D qdot, one aba on the
// model whose armature is raised by dt D, qdot += dt qddot, q += dt qdot (semi-implicit Euler).
//
// SharedStep: the shared-surface hybrid step of cyclic_arm.hybrid_step_shared. One interval of law (10) on the constrained dynamics (7), for one affine frame constraint
// v(q) = a0 . p(q) - b0 [m] that the controller shares with the plant (m = 1). Per step, in the
// order of SharedSurfaceIntegrator.run (the Python reference, which this must equal to rounding):
//   1. J and v(q) at q; the chart check on J_D; qdot onto J qdot = 0;
//   2. computeAllTerms(q, qdot); gamma = drift + alpha^2 v(q);
//   3. tau = f0 - D qdot + k dt P_D' J_D^-1 r2 - d; one forwardDynamics(tau, J, gamma);
//   4. semi-implicit Euler; one minimum-norm Newton step back onto v(q) = 0 when |v| > tol.
// The state x = [q, qdot, qddot, chi, J, ...] is updated in place and copied into row j of X
// after step j.
//
// Both equal their Python loops (the references, kept in the package) to rounding: tested.
//
// The Pinocchio algorithms run the library's instantiations (declared in steps.library.hpp, with
// the argument types those take), and the KKT solve is compiled apart (steps.kkt.cpp): the
// kernel's two translation units compile in parallel, and neither instantiates what
// libpinocchio_default already holds.

#include <Python.h>

#include <boost/python.hpp>

#include "steps.kkt.hpp"
#include "steps.library.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>
#include <string>

namespace bp = boost::python;
using Vec = Eigen::VectorXd;
using ConstRef = Eigen::Ref<const Vec>;

namespace {

[[noreturn]] void value_error(const std::string& what) {
  PyErr_SetString(PyExc_ValueError, what.c_str());
  throw bp::error_already_set();
}

// A C-contiguous float64 buffer of a Python object (a numpy array), held for the call.
class Buffer {
 public:
  Buffer(const bp::object& obj, const char* name, Py_ssize_t size, bool writable) {
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj.ptr(), &view_, flags) != 0) bp::throw_error_already_set();
    const bool f64 = view_.format != nullptr && std::string(view_.format) == "d";
    if (!f64 || view_.len != size * Py_ssize_t(sizeof(double))) {
      PyBuffer_Release(&view_);
      value_error(std::string(name) + ": expected " + std::to_string(size) + " contiguous float64 values");
    }
  }
  ~Buffer() { PyBuffer_Release(&view_); }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  double* data() const { return static_cast<double*>(view_.buf); }

 private:
  Py_buffer view_{};
};

// Claims a kernel for one run: its scratch and its pin.Data are not shared between threads.
class Claim {
 public:
  explicit Claim(std::mutex& busy) : lock_(busy, std::try_to_lock) {
    if (!lock_.owns_lock()) {
      PyErr_SetString(PyExc_RuntimeError, "this step is already running in another thread (one step per thread)");
      throw bp::error_already_set();
    }
  }

 private:
  std::unique_lock<std::mutex> lock_;
};

// Releases the GIL for its lifetime (also when the loop throws).
class NoGil {
 public:
  NoGil() : state_(PyEval_SaveThread()) {}
  ~NoGil() { PyEval_RestoreThread(state_); }

 private:
  PyThreadState* state_;
};

// offsets[name], checked to leave room for ``size`` values in a state of ``width``.
int offset(const bp::dict& offsets, const char* name, int size, int width) {
  const int o = bp::extract<int>(offsets[name]);
  if (o < 0 || o + size > width) value_error(std::string("offsets: ") + name);
  return o;
}

// The first dimension of a sequence (the number of steps of a grid).
Py_ssize_t length(const bp::object& obj) {
  const Py_ssize_t ns = PyObject_Length(obj.ptr());
  if (ns < 0) bp::throw_error_already_set();
  return ns;
}

// What every step loop holds: the pin.Model and pin.Data it runs on (kept alive here) and the
// lock that lets one thread at a time use them.
class PinocchioLoop {
 protected:
  PinocchioLoop(bp::object model, bp::object data)
      : model_obj_(model), data_obj_(data), model_(bp::extract<const pinocchio::Model&>(model)),
        data_(bp::extract<pinocchio::Data&>(data)), n_(model_.nv) {}

  bp::object model_obj_, data_obj_;
  const pinocchio::Model& model_;
  pinocchio::Data& data_;
  const int n_;
  std::mutex busy_;
};

class FreeStep : PinocchioLoop {
 public:
  // model, data: the pin.Model (armature raised by dt D) and its pin.Data; damping: D [N m s/rad]; dt [s].
  FreeStep(bp::object model, bp::object data, double damping, double dt)
      : PinocchioLoop(model, data), damping_(damping), dt_(dt) {
    if (model_.nq != model_.nv) value_error("model: the free step needs nq == nv (no quaternion joints)");
  }

  // Integrates ns = len(b) steps from x = [q; qdot] (updated in place); b (ns, n) [N m] is the
  // feed-forward minus the disturbance at each step end; rows (ns + 1, 2n) gets the start in
  // row 0 and the state after step j in row j + 1. The last qddot is left in data.ddq.
  void run(bp::object b_obj, bp::object x_obj, bp::object rows_obj) {
    const Py_ssize_t ns = length(b_obj);
    const Py_ssize_t width = 2 * n_;
    Buffer b(b_obj, "b", ns * n_, false), x(x_obj, "x", width, true), rows(rows_obj, "rows", (ns + 1) * width, true);
    Claim claim(busy_);
    double* s = x.data();
    Eigen::Map<Vec> q(s, n_), v(s + n_, n_);
    NoGil nogil;
    std::copy(s, s + width, rows.data());
    for (Py_ssize_t j = 0; j < ns; ++j) {
      tau_ = Eigen::Map<const Vec>(b.data() + j * n_, n_) - damping_ * v;
      pinocchio::aba(model_, data_, ConstRef(q), ConstRef(v), ConstRef(tau_), pinocchio::Convention::LOCAL);
      v += dt_ * data_.ddq;
      q += dt_ * v;
      std::copy(s, s + width, rows.data() + (j + 1) * width);
    }
  }

 private:
  double damping_, dt_;
  Vec tau_ = Vec::Zero(n_);
};

class SharedStep : PinocchioLoop {
 public:
  // model, data: the pin.Model (armature raised by k dt) and its pin.Data.
  // a0 (3): the surface normal row [1]; b0 [m]; dep: the dependent joint D; k = 1/eps [1];
  // dt [s]; alpha: Baumgarte [1/s]; limit: side * chart_limit; tol: projection threshold [m];
  // offsets: the start of "q", "v", "a", "chi", "jt", "vp", "d" in the state vector.
  SharedStep(bp::object model, bp::object data, int frame_id, bp::object a0, double b0, int dep, double k,
             double dt, double alpha, double limit, double tol, bp::dict offsets, int width)
      : PinocchioLoop(model, data), fid_(frame_id), dep_(dep), width_(width), b0_(b0), k_(k), dt_(dt),
        alpha_(alpha), limit_(limit), tol_(tol) {
    if (frame_id < 0 || frame_id >= model_.nframes) value_error("frame_id: not a frame of the model");
    if (dep < 0 || dep >= n_) value_error("dep: not a joint velocity index");
    Buffer a(a0, "a0", 3, false);
    a0_ = Eigen::Map<const Eigen::Vector3d>(a.data());
    oq_ = offset(offsets, "q", n_, width);
    ov_ = offset(offsets, "v", n_, width);
    oa_ = offset(offsets, "a", n_, width);
    ochi_ = offset(offsets, "chi", 1, width);
    ojt_ = offset(offsets, "jt", n_, width);
    ovp_ = offset(offsets, "vp", n_, width);
    od_ = offset(offsets, "d", n_, width);
  }

  // Integrates ns = len(kc) steps; kuz (ns, n) and dgrid (ns, n) or None are read only.
  // Returns (left, max |v| at step starts [m], max |v| after steps [m], projections), with
  // left = the step at which J_D left the chart (q is then that step's start), else -1.
  bp::tuple run(bp::object kuz_obj, bp::object kc_obj, bp::object dgrid_obj, bool record, bp::object x_obj,
                bp::object rows_obj) {
    const Py_ssize_t ns = length(kc_obj);
    Buffer kc(kc_obj, "kuc", ns, false), kuz(kuz_obj, "kuz", ns * n_, false);
    Buffer x(x_obj, "x", width_, true), rows(rows_obj, "rows", ns * width_, true);
    std::unique_ptr<Buffer> dgrid;
    if (!dgrid_obj.is_none()) dgrid = std::make_unique<Buffer>(dgrid_obj, "dgrid", ns * n_, false);
    const double* d_all = dgrid ? dgrid->data() : nullptr;
    Claim claim(busy_);

    double* s = x.data();
    Eigen::Map<Vec> q(s + oq_, n_), v(s + ov_, n_), acc_rec(s + oa_, n_), row(s + ojt_, n_), vp_rec(s + ovp_, n_),
        d_rec(s + od_, n_);
    double& chi = s[ochi_];
    const double dtk = dt_ * k_, alpha2 = alpha_ * alpha_, chi_scale = -1.0 / (k_ - 1.0);
    const Eigen::Vector3d& p = data_.oMf[fid_].translation();  // updated by computeFrameJacobian
    double viol_max = 0.0, defect_max = 0.0;
    long projections = 0;
    Py_ssize_t left = -1;
    {
      NoGil nogil;
      for (Py_ssize_t j = 0; j < ns; ++j) {
        tau_ = Eigen::Map<const Vec>(kuz.data() + j * n_, n_);
        // v(q) and J at the step start; the chart's J_D keeps its sign, away from 0
        qv_ = q;  // the library's instantiation takes a VectorXd, not a Map
        pinocchio::computeFrameJacobian(model_, data_, qv_, fid_, pinocchio::LOCAL_WORLD_ALIGNED, jac6_);
        row.noalias() = jac6_.topRows<3>().transpose() * a0_;
        double val = a0_.dot(p) - b0_;
        viol_max = std::max(viol_max, std::abs(val));
        const double jj = row.squaredNorm(), jd = row[dep_], side = jd * limit_;
        if (!(side > 0.0 && side * side > jj)) {  // NaN fails too
          left = j;
          break;
        }
        v -= row * (row.dot(v) / jj);  // qdot onto J qdot = 0
        if (record) vp_rec = v;
        // B, c and the kinematics at qddot = 0, which give gamma = drift + alpha^2 v(q)
        pinocchio::impl::computeAllTerms(model_, data_, ConstRef(q), ConstRef(v));
        const double gam = a0_.dot(pinocchio::getFrameClassicalAcceleration(model_, data_, fid_, pinocchio::LOCAL_WORLD_ALIGNED).linear()) + alpha2 * val;
        gamma_[0] = gam;
        // law (10): the D row rebuilt from J (what tau_D held cancels)
        tau_ -= k_ * v;
        tau_[dep_] -= (dtk * gam + row.dot(tau_)) / jd;
        tau_ += kc.data()[j] * row;
        if (d_all != nullptr) {
          const Eigen::Map<const Vec> d(d_all + j * n_, n_);
          tau_ -= d;
          if (record) d_rec = d;
        }
        jac_ = row.transpose();
        cyclic_arm_native::kkt_dynamics(model_, data_, tau_, jac_, gamma_);  // the KKT solve on the terms above
        chi = data_.lambda_c[0] * chi_scale;
        v += dt_ * data_.ddq;
        q += dt_ * v;
        if (record) acc_rec = data_.ddq;
        // post-stabilisation: one minimum-norm Newton step back onto v(q) = 0
        qv_ = q;  // the library's instantiation takes a VectorXd, not a Map
        pinocchio::computeFrameJacobian(model_, data_, qv_, fid_, pinocchio::LOCAL_WORLD_ALIGNED, jac6_);
        row_end_.noalias() = jac6_.topRows<3>().transpose() * a0_;
        val = a0_.dot(p) - b0_;
        defect_max = std::max(defect_max, std::abs(val));
        if (std::abs(val) > tol_) {
          q -= row_end_ * (val / row_end_.squaredNorm());
          ++projections;
        }
        std::copy(s, s + width_, rows.data() + j * width_);
      }
      acc_rec = data_.ddq;
    }
    return bp::make_tuple(left, viol_max, defect_max, projections);
  }

 private:
  int fid_, dep_, width_;
  int oq_ = 0, ov_ = 0, oa_ = 0, ochi_ = 0, ojt_ = 0, ovp_ = 0, od_ = 0;
  Eigen::Vector3d a0_;
  double b0_, k_, dt_, alpha_, limit_, tol_;
  // computeFrameJacobian writes only the columns of the frame's support: the rest stay 0
  pinocchio::Data::Matrix6x jac6_ = pinocchio::Data::Matrix6x::Zero(6, n_);
  Eigen::Matrix<double, 1, Eigen::Dynamic> jac_ = Eigen::Matrix<double, 1, Eigen::Dynamic>::Zero(1, n_);
  Vec qv_ = Vec::Zero(n_), tau_ = Vec::Zero(n_), row_end_ = Vec::Zero(n_), gamma_ = Vec::Zero(1);
};

}  // namespace

BOOST_PYTHON_MODULE(_steps) {
  bp::class_<FreeStep, boost::noncopyable>(
      "FreeStep", "The compiled free-arm step (see cyclic_arm.integrator).",
      bp::init<bp::object, bp::object, double, double>())
      .def("run", &FreeStep::run);
  bp::class_<SharedStep, boost::noncopyable>(
      "SharedStep", "The compiled shared-surface hybrid step (see cyclic_arm.hybrid_step_native).",
      bp::init<bp::object, bp::object, int, bp::object, double, int, double, double, double, double, double,
               bp::dict, int>())
      .def("run", &SharedStep::run);
}

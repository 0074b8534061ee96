// The ticks of a constrained arm on MuJoCo's plane contact under the compliant law (10), compiled.
//
// HybridTicks runs, per call, the usual ticks of one interval of the tick loop of
// cyclic_arm/sim/plants/ticked.py:run_ticks with cyclic_arm/sim/servo_hybrid.py:HybridServo and the
// compliant tick law of cyclic_arm/inner/force_laws.py:CompliantForceLaw.torque_into. Per tick j,
// in their order:
//   1. chi: the normal force the plane exerts on the arm, read as MuJoCoEngine.force reads it
//      (mj_contactForce of the tip-plane pair, rotated to the world and taken along the normal);
//   2. the servo's checks of the usual tick: chi within its bound; q within the position band and
//      q, qdot within +-1e100; the time in order, within the interval and no missed tick (a gap
//      above 1.5 dt); a tick at or past the interval's end is the servo's (it measures and plans);
//   3. u_zeta, u_chi interpolated on the interval's grid at t + dt (Servo._grid_position, _between);
//   4. the law: J~ = n' J_p (Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobian of the surface model),
//      S~ from J~ by coordinate partitioning (m = 1), B(q) by CRBA (the upper triangle mirrored),
//      x from (I + (dt/eps) E_I B^-1 S~) x = u_zeta - zeta_dot, f = (1/eps) S~ x - J~'[u_chi + k (u_chi - chi)];
//   5. the watchdog's limit: a motor torque beyond the trip bound or +-1e100 (or a non-finite f)
//      is the servo's; beyond the effort limit E every joint is clipped to +-E;
//   6. the limit extremes (Violations), qfrc_applied = f - d(t + dt), one mj_step.
// A tick the loop does not take here (a check of 2 or 5 fails, or the interval ends) is left
// untouched: the caller runs it through the servo, the reference, and calls again.
//
// The arithmetic is numpy's, in its order (compiled with -ffp-contract=off): the sums of three
// products in sequence from 0, the elementwise operations as written, and the two products
// numpy hands to BLAS and LAPACK (S~ x through dgemv, both solves through dgesv) through the
// functions of numpy's own OpenBLAS, whose addresses the caller passes. Tested equal to the bit.

#include <Python.h>

#include <boost/python.hpp>
#include <mujoco/mujoco.h>
#include <pinocchio/multibody.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <vector>

// The Pinocchio algorithms the law calls, declared and not defined: libpinocchio_default holds
// their instantiations for double (with exactly these argument types), and a call links to those.
namespace pinocchio {
template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl, typename ConfigVectorType>
const typename DataTpl<Scalar, Options, JointCollectionTpl>::MatrixXs& crba(
    const ModelTpl<Scalar, Options, JointCollectionTpl>& model, DataTpl<Scalar, Options, JointCollectionTpl>& data,
    const Eigen::MatrixBase<ConfigVectorType>& q, const Convention convention);

template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl>
const typename DataTpl<Scalar, Options, JointCollectionTpl>::SE3& updateFramePlacement(
    const ModelTpl<Scalar, Options, JointCollectionTpl>& model, DataTpl<Scalar, Options, JointCollectionTpl>& data,
    const FrameIndex frame_id);

template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl, typename Matrix6xLike>
void getFrameJacobian(const ModelTpl<Scalar, Options, JointCollectionTpl>& model,
                      DataTpl<Scalar, Options, JointCollectionTpl>& data, const FrameIndex frame_id,
                      const ReferenceFrame reference_frame, const Eigen::MatrixBase<Matrix6xLike>& J);

namespace impl {
template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl, typename ConfigVectorType>
const typename DataTpl<Scalar, Options, JointCollectionTpl>::Matrix6x& computeJointJacobians(
    const ModelTpl<Scalar, Options, JointCollectionTpl>& model, DataTpl<Scalar, Options, JointCollectionTpl>& data,
    const Eigen::MatrixBase<ConfigVectorType>& q);
}  // namespace impl
}  // namespace pinocchio

namespace bp = boost::python;
using Vec = Eigen::VectorXd;
using ConstRef = Eigen::Ref<const Vec>;

namespace {

// numpy's OpenBLAS (ILP64): cblas_dgemv and LAPACK's dgesv.
using Gemv = void (*)(int, int, std::int64_t, std::int64_t, double, const double*, std::int64_t, const double*,
                      std::int64_t, double, double*, std::int64_t);
using Gesv = void (*)(const std::int64_t*, const std::int64_t*, double*, const std::int64_t*, std::int64_t*, double*,
                      const std::int64_t*, std::int64_t*);
constexpr int kRowMajor = 101, kNoTrans = 111;

// A magnitude no reading or torque reaches (the servo's ABSURD), and the largest float below it.
constexpr double kAbsurd = 1e100;

// Why a call stopped: the interval's end (the servo's boundary tick) or a tick the servo must take.
enum Stop { kDone = 0, kBoundary = 1, kServo = 2 };

[[noreturn]] void value_error(const std::string& what) {
  PyErr_SetString(PyExc_ValueError, what.c_str());
  throw bp::error_already_set();
}

// A C-contiguous buffer of ``size`` items of ``format`` ('d' or 'i'), held for the call.
class Buffer {
 public:
  Buffer(const bp::object& obj, const char* name, Py_ssize_t size, bool writable, char format = 'd') {
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj.ptr(), &view_, flags) != 0) bp::throw_error_already_set();
    const Py_ssize_t itemsize = format == 'd' ? 8 : 4;
    const bool typed = view_.format != nullptr && view_.format[0] == format && view_.format[1] == '\0' &&
                       view_.itemsize == itemsize;
    if (!typed || view_.len != size * itemsize) {
      PyBuffer_Release(&view_);
      value_error(std::string(name) + ": expected " + std::to_string(size) + " contiguous items of type '" + format +
                  "'");
    }
  }
  ~Buffer() { PyBuffer_Release(&view_); }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  template <class T = double>
  T* data() const {
    return static_cast<T*>(view_.buf);
  }

 private:
  Py_buffer view_{};
};

// The mjModel* or mjData* behind a MuJoCo binding object, through its ``_address``.
void* address(const bp::object& obj, const char* type) {
  const std::string tp = Py_TYPE(obj.ptr())->tp_name;
  const std::string want(type);
  if (tp.size() < want.size() || tp.compare(tp.size() - want.size(), want.size(), want) != 0) {
    PyErr_Format(PyExc_TypeError, "expected a mujoco.%s, got %s", type, tp.c_str());
    throw bp::error_already_set();
  }
  const bp::object addr = obj.attr("_address");
  void* ptr = PyLong_AsVoidPtr(addr.ptr());
  if (ptr == nullptr) {
    if (!PyErr_Occurred()) PyErr_Format(PyExc_ValueError, "null %s address", type);
    throw bp::error_already_set();
  }
  return ptr;
}

class NoGil {
 public:
  NoGil() : state_(PyEval_SaveThread()) {}
  ~NoGil() { PyEval_RestoreThread(state_); }

 private:
  PyThreadState* state_;
};

std::vector<int> ints(const bp::object& obj, const char* name, Py_ssize_t size) {
  Buffer b(obj, name, size, false, 'i');
  return std::vector<int>(b.data<int>(), b.data<int>() + size);
}

class HybridTicks {
 public:
  // models: (surface_model, surface_data, robot_model, robot_data, model, data): the pin.Model and a
  // pin.Data of the controller's surface model, those of the arm (for B(q)), MuJoCo's MjModel and
  // MjData. geometry: (frame, normal, qi, vi, independent, dependent, tip, plane, contact_normal):
  // the surface's frame id and unit normal (3), the joints' qpos and qvel addresses (n, int32), the
  // chart's partition (n - 1 int32, and one int), the contact's geom ids and normal (3). gains:
  // (1/eps, dt/eps as the law forms it, the force gain k, the addresses of numpy's cblas_dgemv and dgesv).
  HybridTicks(bp::tuple models, bp::tuple geometry, bp::tuple gains)
      : objects_{models[0], models[1], models[2], models[3], models[4], models[5]},
        smodel_(bp::extract<const pinocchio::Model&>(models[0])),
        sdata_(bp::extract<pinocchio::Data&>(models[1])),
        rmodel_(bp::extract<const pinocchio::Model&>(models[2])),
        rdata_(bp::extract<pinocchio::Data&>(models[3])),
        m_(static_cast<const mjModel*>(address(models[4], "MjModel"))),
        d_(static_cast<mjData*>(address(models[5], "MjData"))),
        n_(smodel_.nv),
        p_(n_ - 1),
        fid_(bp::extract<int>(geometry[0])),
        dep_(bp::extract<int>(geometry[5])),
        tip_(bp::extract<int>(geometry[6])),
        plane_(bp::extract<int>(geometry[7])),
        gain_(bp::extract<double>(gains[0])),
        dt_gain_(bp::extract<double>(gains[1])),
        k_(bp::extract<double>(gains[2])),
        gemv_(reinterpret_cast<Gemv>(static_cast<std::uintptr_t>(bp::extract<std::uintptr_t>(gains[3])))),
        gesv_(reinterpret_cast<Gesv>(static_cast<std::uintptr_t>(bp::extract<std::uintptr_t>(gains[4])))) {
    const int frame = fid_, dependent = dep_, tip = tip_, plane = plane_;
    const bp::object normal = geometry[1], qi = geometry[2], vi = geometry[3], independent = geometry[4],
                     contact_normal = geometry[8];
    if (smodel_.nq != n_ || rmodel_.nq != n_ || rmodel_.nv != n_ || m_->nv != n_ || n_ < 2)
      value_error("models: expected the same n >= 2 joints, nq == nv, on every model");
    if (frame < 0 || frame >= smodel_.nframes) value_error("frame: not a frame of the surface model");
    if (dependent < 0 || dependent >= n_) value_error("dependent: not a joint");
    if (gemv_ == nullptr || gesv_ == nullptr) value_error("gemv, gesv: null addresses");
    qi_ = ints(qi, "qi", n_);
    vi_ = ints(vi, "vi", n_);
    ind_ = ints(independent, "independent", p_);
    for (int i = 0; i < n_; ++i)
      if (qi_[i] < 0 || qi_[i] >= m_->nq || vi_[i] < 0 || vi_[i] >= m_->nv) value_error("qi, vi: not in the model");
    for (int i : ind_)
      if (i < 0 || i >= n_ || i == dependent) value_error("independent: not the joints but the dependent one");
    if (tip < 0 || tip >= m_->ngeom || plane < 0 || plane >= m_->ngeom) value_error("tip, plane: not geoms");
    Buffer a(normal, "normal", 3, false), c(contact_normal, "contact_normal", 3, false);
    std::memcpy(normal_, a.data(), sizeof normal_);
    std::memcpy(cnormal_, c.data(), sizeof cnormal_);
    q_ = Vec::Zero(n_);
    j6_ = pinocchio::Data::Matrix6x::Zero(6, n_);
    jt_.assign(n_, 0.0);
    s_.assign(n_ * p_, 0.0);
    b_.assign(n_ * n_, 0.0);
    bs_.assign(n_ * p_, 0.0);
    mat_.assign(p_ * p_, 0.0);
    x_.assign(p_, 0.0);
    sx_.assign(n_, 0.0);
    out_.assign(n_, 0.0);
    uz_.assign(p_, 0.0);
    ipiv_.assign(n_, 0);
  }

  // The normal force chi [N] as MuJoCoEngine.force reads it after the last step.
  double force() const {
    double chi = 0.0;
    mjtNum f6[6];
    for (int i = 0; i < d_->ncon; ++i) {
      const mjContact& con = d_->contact[i];
      const bool pair = (con.geom1 == tip_ && con.geom2 == plane_) || (con.geom1 == plane_ && con.geom2 == tip_);
      if (!pair) continue;
      mj_contactForce(m_, d_, i, f6);
      // frame.reshape(3, 3).T @ f6[:3], then @ n: sums of three products in order, from 0
      double world[3];
      for (int r = 0; r < 3; ++r) {
        double s = 0.0;
        for (int c = 0; c < 3; ++c) s = s + con.frame[3 * c + r] * f6[c];
        world[r] = s;
      }
      double along = 0.0;
      for (int c = 0; c < 3; ++c) along = along + world[c] * cnormal_[c];
      chi += along * (con.geom2 == tip_ ? 1.0 : -1.0);
    }
    return chi;
  }

  // run(times, uz_rows, uc_rows, dist, grid, bounds, (effort, trip, read_lo, read_hi),
  //     (q, v, sent, hold, chi, extremes)) -> (ticks, stop, saturated, max_gap)
  //
  // times (L + 1): the tick times t_j, accumulated as the loop's clock; uz_rows (ns + 1, n - 1) and
  // uc_rows (ns + 1, 1): u_zeta, u_chi of the interval on its grid j dt; grid: (t0, dt, nodes,
  // end_at, end, length, t_prev, missed_gap) of the servo's interval; bounds: (chi bound, max
  // gap so far); effort, trip (n): E and the trip bound; read_lo, read_hi (2n): the servo's
  // reading bounds of [q; qdot]; dist (L, n) or empty: d(t_j + dt). Out: q, v (L + 1, n) the
  // state at each tick (row 0 the start), sent (L, n) the torque sent, hold (n) the last tick's
  // law torque before clipping, chi (L + 1) the force read at each tick (row j + 1 after step j),
  // extremes (4, n) min q, max q, max |qdot|, max |motor torque| so far, updated.
  bp::tuple run(bp::object times_obj, bp::object uz_obj, bp::object uc_obj, bp::object dist_obj, bp::tuple grid,
                bp::tuple bounds, bp::tuple limits, bp::tuple outs) {
    const bp::object eff_obj = limits[0], trip_obj = limits[1], lo_obj = limits[2], hi_obj = limits[3];
    const bp::object q_obj = outs[0], v_obj = outs[1], sent_obj = outs[2], hold_obj = outs[3], chi_obj = outs[4],
                     ext_obj = outs[5];
    const Py_ssize_t ticks = PyObject_Length(times_obj.ptr()) - 1;
    const Py_ssize_t rows = PyObject_Length(uc_obj.ptr());
    if (ticks < 0 || rows < 2) value_error("times, uc_rows: expected at least one time and two grid rows");
    const double t0 = bp::extract<double>(grid[0]), dt = bp::extract<double>(grid[1]);
    const long nodes = bp::extract<long>(grid[2]);
    const double end_at = bp::extract<double>(grid[3]), end = bp::extract<double>(grid[4]);
    const double length = bp::extract<double>(grid[5]);
    double t_prev = bp::extract<double>(grid[6]);
    const double missed_gap = bp::extract<double>(grid[7]);
    const double chi_bound = bp::extract<double>(bounds[0]);
    double max_gap = bp::extract<double>(bounds[1]);
    if (nodes != rows) value_error("grid: nodes must be the rows of uz_rows and uc_rows");
    const int n = n_, p = p_;
    Buffer times(times_obj, "times", ticks + 1, false), uz(uz_obj, "uz_rows", rows * p, false),
        uc(uc_obj, "uc_rows", rows, false), eff(eff_obj, "effort", n, false), trip(trip_obj, "trip", n, false),
        lo(lo_obj, "read_lo", 2 * n, false), hi(hi_obj, "read_hi", 2 * n, false),
        q(q_obj, "q", (ticks + 1) * n, true), v(v_obj, "v", (ticks + 1) * n, true),
        sent(sent_obj, "sent", ticks * n, true), hold(hold_obj, "hold", n, true), chi(chi_obj, "chi", ticks + 1, true),
        ext(ext_obj, "extremes", 4 * n, true);
    const bool disturbed = PyObject_Length(dist_obj.ptr()) != 0;
    std::unique_ptr<Buffer> dist;
    if (disturbed) dist = std::make_unique<Buffer>(dist_obj, "dist", ticks * n, false);

    const double *T = times.data(), *UZ = uz.data(), *UC = uc.data(), *E = eff.data(), *TR = trip.data();
    const double *LO = lo.data(), *HI = hi.data(), *DI = disturbed ? dist->data() : nullptr;
    double *Q = q.data(), *V = v.data(), *SENT = sent.data(), *HOLD = hold.data(), *CHI = chi.data(),
           *X = ext.data();
    const double below = std::nextafter(kAbsurd, 0.0), big = std::numeric_limits<double>::max();
    Py_ssize_t j = 0;
    int stop = kDone;
    long saturated = 0;
    {
      NoGil nogil;
      for (int i = 0; i < n; ++i) {
        Q[i] = d_->qpos[qi_[i]];
        V[i] = d_->qvel[vi_[i]];
      }
      CHI[0] = force();
      for (; j < ticks; ++j) {
        const double t = T[j], c = CHI[j];
        const double* qj = Q + j * n;
        const double* vj = V + j * n;
        // the servo's checks of a usual tick, in one pass each
        bool usual = -chi_bound <= c && c <= chi_bound;
        for (int i = 0; i < n; ++i)
          usual &= LO[i] <= qj[i] && qj[i] <= HI[i] && LO[n + i] <= vj[i] && vj[i] <= HI[n + i];
        usual &= std::isfinite(t) && t >= t_prev && t - end <= length;
        if (!usual) {
          stop = kServo;
          break;
        }
        if (t >= end_at) {
          stop = kBoundary;
          break;
        }
        const double gap = t - t_prev;
        if (gap > missed_gap) {
          stop = kServo;
          break;
        }
        law(t, t0, dt, nodes, UZ, UC, qj, vj, c);
        bool ok = true, within = true;
        for (int i = 0; i < n; ++i) {
          ok &= -big <= out_[i] && out_[i] <= big;
          const double bound = std::fmin(E[i], below);
          within &= -bound <= out_[i] && out_[i] <= bound;
        }
        bool clipped = false;
        if (ok && !within) {  // Servo._limit: trip beyond the bound, else clip to +-E
          for (int i = 0; i < n; ++i) {
            const double mag = std::fabs(out_[i]);
            ok &= mag <= TR[i] && -kAbsurd < out_[i] && out_[i] < kAbsurd;
            clipped |= mag > E[i];
          }
        }
        if (!ok) {
          stop = kServo;
          break;
        }
        if (gap > max_gap && std::isfinite(gap)) max_gap = gap;
        double* s = SENT + j * n;
        for (int i = 0; i < n; ++i) {
          HOLD[i] = out_[i];
          double f = out_[i];
          if (clipped) f = std::fmax(std::fmin(f, E[i]), -E[i]);
          s[i] = f;
          d_->qfrc_applied[vi_[i]] = DI != nullptr ? f - DI[j * n + i] : f;
          if (qj[i] < X[i]) X[i] = qj[i];
          if (qj[i] > X[n + i]) X[n + i] = qj[i];
          if (std::fabs(vj[i]) > X[2 * n + i]) X[2 * n + i] = std::fabs(vj[i]);
          if (std::fabs(f) > X[3 * n + i]) X[3 * n + i] = std::fabs(f);
        }
        saturated += clipped;
        t_prev = t;
        mj_step(m_, d_);
        double* qn = Q + (j + 1) * n;
        double* vn = V + (j + 1) * n;
        for (int i = 0; i < n; ++i) {
          qn[i] = d_->qpos[qi_[i]];
          vn[i] = d_->qvel[vi_[i]];
        }
        CHI[j + 1] = force();
      }
    }
    return bp::make_tuple(j, stop, saturated, max_gap);
  }

  // settle(count, tau): ``count`` steps under the constant applied joint torque tau (n) [N m].
  void settle(long count, bp::object tau_obj) {
    Buffer tau(tau_obj, "tau", n_, false);
    for (int i = 0; i < n_; ++i) d_->qfrc_applied[vi_[i]] = tau.data()[i];
    NoGil nogil;
    for (long j = 0; j < count; ++j) mj_step(m_, d_);
  }

  // probe(a (n, n), b (n, r), out (n, r), s (n, p), x (p), sx (n)): out = a^-1 b by dgesv and sx = s x by
  // dgemv, as the law calls them (the caller checks them against numpy's).
  void probe(bp::object a_obj, bp::object b_obj, bp::object out_obj, bp::object s_obj, bp::object x_obj,
             bp::object sx_obj, int r) {
    Buffer a(a_obj, "a", n_ * n_, false), b(b_obj, "b", n_ * r, false), out(out_obj, "out", n_ * r, true);
    Buffer s(s_obj, "s", n_ * p_, false), x(x_obj, "x", p_, false), sx(sx_obj, "sx", n_, true);
    solve(a.data(), n_, b.data(), r, out.data());
    gemv_(kRowMajor, kNoTrans, n_, p_, 1.0, s.data(), p_, x.data(), 1, 0.0, sx.data(), 1);
  }

 private:
  // out (n x r, C order) = a^-1 b (a n x n, b n x r, C order) by dgesv, as numpy's solve calls it
  // (Fortran copies in and out); a singular a gives NaN, as numpy's gufunc does.
  void solve(const double* a, int n, const double* b, int r, double* out) {
    fa_.resize(static_cast<std::size_t>(n) * n);
    fb_.resize(static_cast<std::size_t>(n) * r);
    for (int i = 0; i < n; ++i)
      for (int c = 0; c < n; ++c) fa_[c * n + i] = a[i * n + c];
    for (int i = 0; i < n; ++i)
      for (int c = 0; c < r; ++c) fb_[c * n + i] = b[i * r + c];
    const std::int64_t nn = n, rr = r;
    std::int64_t info = 0;
    gesv_(&nn, &rr, fa_.data(), &nn, ipiv_.data(), fb_.data(), &nn, &info);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (int i = 0; i < n; ++i)
      for (int c = 0; c < r; ++c) out[i * r + c] = info == 0 ? fb_[c * n + i] : nan;
  }

  // CompliantForceLaw.torque_into at (q, qdot) with u_zeta, u_chi at tick time t, into out_.
  void law(double t, double t0, double dt, long nodes, const double* UZ, const double* UC, const double* q,
           const double* qdot, double chi) {
    const int n = n_, p = p_;
    // Servo._grid_position: t + dt on the grid, a tick within 1e-6 of a node on it
    double x = (t - t0) / dt + 1.0;
    if (0.0 > x) x = 0.0;
    const double top = nodes - 1.0;
    if (top < x) x = top;
    const double node = std::nearbyint(x);  // round half to even, as Python's round
    if (std::fabs(x - node) < 1e-6) x = node;
    long jg = static_cast<long>(x);
    if (nodes - 2 < jg) jg = nodes - 2;
    const double frac = x - static_cast<double>(jg);
    // _between: lo + frac (hi - lo), in that order
    for (int i = 0; i < p; ++i) {
      const double a = UZ[jg * p + i], b = UZ[(jg + 1) * p + i];
      uz_[i] = a + frac * (b - a);
    }
    const double uc = UC[jg] + frac * (UC[jg + 1] - UC[jg]);
    // J~ = n' J_p of the surface's frame
    for (int i = 0; i < n; ++i) q_[i] = q[i];
    pinocchio::impl::computeJointJacobians(smodel_, sdata_, ConstRef(q_));
    pinocchio::updateFramePlacement(smodel_, sdata_, static_cast<pinocchio::FrameIndex>(fid_));
    j6_.setZero();
    pinocchio::getFrameJacobian(smodel_, sdata_, static_cast<pinocchio::FrameIndex>(fid_),
                                pinocchio::LOCAL_WORLD_ALIGNED, j6_);
    for (int c = 0; c < n; ++c) {
      double s = 0.0;
      for (int r = 0; r < 3; ++r) s = s + normal_[r] * j6_(r, c);
      jt_[c] = s;
    }
    // S~: S_I = I, S_D = J_I * (-1 / J_D)
    std::fill(s_.begin(), s_.end(), 0.0);
    const double scale = -1.0 / jt_[dep_];
    for (int c = 0; c < p; ++c) {
      s_[ind_[c] * p + c] = 1.0;
      s_[dep_ * p + c] = jt_[ind_[c]] * scale;
    }
    // B(q): CRBA's upper triangle, mirrored
    const auto& mass = pinocchio::crba(rmodel_, rdata_, ConstRef(q_), pinocchio::Convention::LOCAL);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) b_[r * n + c] = r <= c ? mass(r, c) : mass(c, r);
    solve(b_.data(), n, s_.data(), p, bs_.data());
    // I + (dt/eps) E_I B^-1 S~, then x
    for (int r = 0; r < p; ++r)
      for (int c = 0; c < p; ++c) mat_[r * p + c] = bs_[ind_[r] * p + c] * dt_gain_ + (r == c ? 1.0 : 0.0);
    for (int i = 0; i < p; ++i) uz_[i] = uz_[i] - qdot[ind_[i]];
    solve(mat_.data(), p, uz_.data(), 1, x_.data());
    gemv_(kRowMajor, kNoTrans, n, p, 1.0, s_.data(), p, x_.data(), 1, 0.0, sx_.data(), 1);
    double force = uc - chi;
    force = force * k_;
    force = uc + force;
    for (int i = 0; i < n; ++i) out_[i] = sx_[i] * gain_ - (0.0 + jt_[i] * force);
  }

  bp::object objects_[6];  // kept alive while the loop holds their pointers
  const pinocchio::Model& smodel_;
  pinocchio::Data& sdata_;
  const pinocchio::Model& rmodel_;
  pinocchio::Data& rdata_;
  const mjModel* m_;
  mjData* d_;
  const int n_, p_, fid_, dep_, tip_, plane_;
  const double gain_, dt_gain_, k_;
  Gemv gemv_;
  Gesv gesv_;
  double normal_[3], cnormal_[3];
  std::vector<int> qi_, vi_, ind_;
  Vec q_;
  pinocchio::Data::Matrix6x j6_;
  std::vector<double> jt_, s_, b_, bs_, mat_, x_, sx_, out_, uz_, fa_, fb_;
  std::vector<std::int64_t> ipiv_;
};

}  // namespace

BOOST_PYTHON_MODULE(_mujoco_hybrid) {
  bp::class_<HybridTicks, boost::noncopyable>(
      "HybridTicks", "The usual ticks of a constrained arm on MuJoCo under the compliant law (see the source).",
      bp::init<bp::tuple, bp::tuple, bp::tuple>())
      .def("run", &HybridTicks::run)
      .def("force", &HybridTicks::force)
      .def("settle", &HybridTicks::settle)
      .def("probe", &HybridTicks::probe);
}

// Loops of mj_step over MuJoCo's C API, compiled against the headers and library of the `mujoco` wheel.
//
// interval: one interval of a free arm under the servo's open-loop command. Within an interval of
// a free run the torque the servo sends is the feed-forward b(t_j + dt), a function of time only,
// and MuJoCo's joint damping closes the velocity loop -D qdot itself; so the interval's commands
// are known before it starts, except where the watchdog saturates a motor torque. Per tick j, in
// the order of Servo.torque and run_ticks (cyclic_arm/sim/servo.py, cyclic_arm/sim/plants/ticked.py):
//   1. the state (q_j, qdot_j) is checked: every entry within +-1e100, q_j inside the admitted band;
//   2. the motor torque m = c_j - D qdot_j is checked against the trip bound; beyond the effort
//      limit E it is clipped to +-E and the command becomes c_j = m + D qdot_j;
//   3. the extremes of the limit bookkeeping (Violations) are taken: min and max q_j, max |qdot_j|
//      and max |c_j - D qdot_j| (the motor torque of the command sent), per joint;
//   4. qfrc_applied = c_j - d_j (d_j the disturbance at the tick's end), one mj_step;
//   5. a MuJoCo warning raised by the step (a bad qpos, qvel or qacc, which resets the data) stops.
// A check that fails stops the loop and says at which tick and why: the caller then hands the run
// to the Python tick path, the reference, which handles every such event.
//
// steps: count bare mj_step calls on the model as it is, the floor a plant on MuJoCo is measured against.
//
// The operations are those of numpy on float64 in the same order (compiled with -ffp-contract=off),
// so the interval equals the Python tick loop to the last bit: tested.

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <mujoco/mujoco.h>

#include <cmath>
#include <cstring>
#include <string>

namespace {

// Why a loop stopped before the end of its interval (the codes the Python side reads).
enum Stop { kDone = 0, kNonFinite = 1, kPosition = 2, kEffort = 3, kWarning = 4 };

// A magnitude no arm's reading or torque reaches (the servo's ABSURD).
constexpr double kAbsurd = 1e100;

// The mjModel* or mjData* behind a MuJoCo binding object, through its ``_address``.
void* address(PyObject* obj, const char* type, const char* name) {
  const char* tp = Py_TYPE(obj)->tp_name;
  const std::size_t lt = std::strlen(tp), lw = std::strlen(type);
  if (lt < lw || std::strcmp(tp + lt - lw, type) != 0) {
    PyErr_Format(PyExc_TypeError, "%s: expected a mujoco.%s, got %s", name, type, tp);
    return nullptr;
  }
  PyObject* addr = PyObject_GetAttrString(obj, "_address");
  if (addr == nullptr) return nullptr;
  void* ptr = PyLong_AsVoidPtr(addr);
  Py_DECREF(addr);
  if (ptr == nullptr && !PyErr_Occurred()) PyErr_Format(PyExc_ValueError, "%s: null address", name);
  return ptr;
}

// A C-contiguous buffer of ``count`` items of ``itemsize`` bytes, released at the end of the call.
class Buffer {
 public:
  Buffer() = default;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  ~Buffer() {
    if (held_) PyBuffer_Release(&view_);
  }
  bool take(PyObject* obj, const char* name, Py_ssize_t count, Py_ssize_t itemsize, char format, bool writable) {
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, &view_, flags) != 0) return false;
    held_ = true;
    const bool typed = view_.format != nullptr && view_.format[0] == format && view_.format[1] == '\0' &&
                       view_.itemsize == itemsize;
    if (!typed || view_.len != count * itemsize) {
      PyErr_Format(PyExc_ValueError, "%s: expected %zd contiguous items of type '%c'", name, count, format);
      return false;
    }
    return true;
  }
  Py_ssize_t len() const { return view_.len; }
  template <class T>
  T* data() const {
    return static_cast<T*>(view_.buf);
  }

 private:
  Py_buffer view_{};
  bool held_ = false;
};

// The number of items of a buffer-like object (to size the others from it).
Py_ssize_t items(PyObject* obj, Py_ssize_t itemsize) {
  Py_buffer view;
  if (PyObject_GetBuffer(obj, &view, PyBUF_C_CONTIGUOUS) != 0) return -1;
  const Py_ssize_t out = view.len / itemsize;
  PyBuffer_Release(&view);
  return out;
}

bool finite(const double* x, int n) {
  for (int i = 0; i < n; ++i)
    if (!(-kAbsurd < x[i] && x[i] < kAbsurd)) return false;  // NaN fails both comparisons
  return true;
}

int warnings(const mjData* d) {
  return d->warning[mjWARN_BADQPOS].number + d->warning[mjWARN_BADQVEL].number + d->warning[mjWARN_BADQACC].number;
}

// interval(model, data, qi, vi, commands, disturbance, damping, effort, trip, lower, upper, q, v, sent,
//          extremes) -> (ticks, stop, saturated)
//
// qi, vi (n,) int32: the joints' qpos and qvel addresses; commands (ns, n): the servo's command
// c_j of each tick; disturbance (ns, n) or empty: d at each tick's end; damping D, effort E, trip
// (the trip bound; inf: none), lower, upper (the admitted band) (n,); out: q, v (ns + 1, n) get
// the state at each tick, the start in row 0; sent (ns, n) the command sent; extremes (4, n) holds
// min q, max q, max |qdot|, max |motor torque| so far, updated with each tick's. ticks: the steps
// taken; stop: a Stop code, at tick ``ticks`` (after its step for kWarning); saturated: ticks
// whose motor torque was clipped.
PyObject* interval(PyObject*, PyObject* args) {
  PyObject *model_obj, *data_obj, *qi_obj, *vi_obj, *c_obj, *d_obj, *damp_obj, *eff_obj, *trip_obj, *lo_obj, *hi_obj,
      *q_obj, *v_obj, *sent_obj, *ext_obj;
  if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOOOO", &model_obj, &data_obj, &qi_obj, &vi_obj, &c_obj, &d_obj, &damp_obj,
                        &eff_obj, &trip_obj, &lo_obj, &hi_obj, &q_obj, &v_obj, &sent_obj, &ext_obj))
    return nullptr;
  const mjModel* m = static_cast<const mjModel*>(address(model_obj, "MjModel", "model"));
  if (m == nullptr) return nullptr;
  mjData* d = static_cast<mjData*>(address(data_obj, "MjData", "data"));
  if (d == nullptr) return nullptr;
  const Py_ssize_t n = items(qi_obj, 4);
  if (n < 0) return nullptr;
  if (n == 0 || n > m->nv) return PyErr_Format(PyExc_ValueError, "qi: expected 1 to %d joints", m->nv);
  const Py_ssize_t total = items(c_obj, 8);
  if (total < 0) return nullptr;
  const Py_ssize_t ns = total / n;
  Buffer qi, vi, c, dist, damp, eff, trip, lo, hi, q, v, sent, ext;
  const bool disturbed = items(d_obj, 8) != 0;
  if (!qi.take(qi_obj, "qi", n, 4, 'i', false) || !vi.take(vi_obj, "vi", n, 4, 'i', false) ||
      !c.take(c_obj, "commands", ns * n, 8, 'd', false) ||
      (disturbed && !dist.take(d_obj, "disturbance", ns * n, 8, 'd', false)) ||
      !damp.take(damp_obj, "damping", n, 8, 'd', false) || !eff.take(eff_obj, "effort", n, 8, 'd', false) ||
      !trip.take(trip_obj, "trip", n, 8, 'd', false) || !lo.take(lo_obj, "lower", n, 8, 'd', false) ||
      !hi.take(hi_obj, "upper", n, 8, 'd', false) || !q.take(q_obj, "q", (ns + 1) * n, 8, 'd', true) ||
      !v.take(v_obj, "v", (ns + 1) * n, 8, 'd', true) || !sent.take(sent_obj, "sent", ns * n, 8, 'd', true) ||
      !ext.take(ext_obj, "extremes", 4 * n, 8, 'd', true))
    return nullptr;
  const int* qa = qi.data<int>();
  const int* va = vi.data<int>();
  for (Py_ssize_t i = 0; i < n; ++i)
    if (qa[i] < 0 || qa[i] >= m->nq || va[i] < 0 || va[i] >= m->nv)
      return PyErr_Format(PyExc_ValueError, "qi, vi: joint %zd is not in the model", i);

  const double *D = damp.data<double>(), *E = eff.data<double>(), *T = trip.data<double>();
  const double *L = lo.data<double>(), *H = hi.data<double>();
  double *Q = q.data<double>(), *V = v.data<double>(), *S = sent.data<double>(), *X = ext.data<double>();
  const double* C = c.data<double>();
  const double* Dist = disturbed ? dist.data<double>() : nullptr;
  Py_ssize_t j = 0;
  int stop = kDone;
  long saturated = 0;
  Py_BEGIN_ALLOW_THREADS
  const int warned = warnings(d);
  for (Py_ssize_t i = 0; i < n; ++i) {
    Q[i] = d->qpos[qa[i]];
    V[i] = d->qvel[va[i]];
  }
  for (; j < ns; ++j) {
    const double* qj = Q + j * n;
    const double* vj = V + j * n;
    if (!finite(qj, n) || !finite(vj, n)) {
      stop = kNonFinite;
      break;
    }
    bool outside = false;
    for (Py_ssize_t i = 0; i < n; ++i) outside |= qj[i] < L[i] || qj[i] > H[i];
    if (outside) {
      stop = kPosition;
      break;
    }
    double* s = S + j * n;
    bool tripped = false, clipped = false;
    for (Py_ssize_t i = 0; i < n; ++i) {
      const double motor = C[j * n + i] - D[i] * vj[i];
      const double mag = std::fabs(motor);
      tripped |= !(mag <= T[i]) || !(-kAbsurd < motor && motor < kAbsurd);
      clipped |= mag > E[i];
    }
    if (tripped) {
      stop = kEffort;
      break;
    }
    for (Py_ssize_t i = 0; i < n; ++i) {
      double cmd = C[j * n + i];
      if (clipped) {  // the servo clips every joint's motor torque once one passes its limit
        const double dv = D[i] * vj[i];
        double motor = cmd - dv;
        motor = std::fmin(motor, E[i]);  // np.minimum, then np.maximum: no NaN reaches here
        motor = std::fmax(motor, -E[i]);
        cmd = motor + dv;
      }
      s[i] = cmd;
      d->qfrc_applied[va[i]] = Dist != nullptr ? cmd - Dist[j * n + i] : cmd;
      const double sent_motor = std::fabs(cmd - D[i] * vj[i]);  // as run_ticks takes it, from the command sent
      if (qj[i] < X[i]) X[i] = qj[i];
      if (qj[i] > X[n + i]) X[n + i] = qj[i];
      if (std::fabs(vj[i]) > X[2 * n + i]) X[2 * n + i] = std::fabs(vj[i]);
      if (sent_motor > X[3 * n + i]) X[3 * n + i] = sent_motor;
    }
    saturated += clipped;
    mj_step(m, d);
    double* qn = Q + (j + 1) * n;
    double* vn = V + (j + 1) * n;
    for (Py_ssize_t i = 0; i < n; ++i) {
      qn[i] = d->qpos[qa[i]];
      vn[i] = d->qvel[va[i]];
    }
    if (warnings(d) != warned) {
      stop = kWarning;
      break;
    }
  }
  Py_END_ALLOW_THREADS
  return Py_BuildValue("nil", j, stop, saturated);
}

// steps(model, data, count): ``count`` bare mj_step calls on the data as it is.
PyObject* steps(PyObject*, PyObject* args) {
  PyObject *model_obj, *data_obj;
  Py_ssize_t count;
  if (!PyArg_ParseTuple(args, "OOn", &model_obj, &data_obj, &count)) return nullptr;
  const mjModel* m = static_cast<const mjModel*>(address(model_obj, "MjModel", "model"));
  if (m == nullptr) return nullptr;
  mjData* d = static_cast<mjData*>(address(data_obj, "MjData", "data"));
  if (d == nullptr) return nullptr;
  Py_BEGIN_ALLOW_THREADS
  for (Py_ssize_t j = 0; j < count; ++j) mj_step(m, d);
  Py_END_ALLOW_THREADS
  Py_RETURN_NONE;
}

PyMethodDef methods[] = {
    {"interval", interval, METH_VARARGS, "One interval of a free arm under the servo's command (see the source)."},
    {"steps", steps, METH_VARARGS, "steps(model, data, count): count bare mj_step calls."},
    {nullptr, nullptr, 0, nullptr},
};

PyModuleDef module = {PyModuleDef_HEAD_INIT, "_mujoco_steps", "Loops of mj_step in C.", -1, methods};

}  // namespace

PyMODINIT_FUNC PyInit__mujoco_steps() { return PyModule_Create(&module); }

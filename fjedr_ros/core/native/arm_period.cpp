// One control period of an arm's FJEDR plant, eqs. (1)-(3), by the ETDRK4 steps of
// fjedr_ros/core/integration.py, with the link's accelerations from Pinocchio's ABA: the same
// scheme as the Python path (FJEDRPlant._integrate), in one call per period. Python keeps
// everything else: when the coefficients are made, the disturbances' pieces, the limiter.
//
// The model comes as Pinocchio's own text serialization of the Python side's pin.Model, so that
// both evaluate the one model (reduced, with its gravity) and no URDF is parsed twice.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <cmath>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

namespace {

using Vector = Eigen::VectorXd;
using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstMatrixMap = Eigen::Map<const Matrix>;

struct Arm {
  pinocchio::Model model;
  pinocchio::Data data;
  int n = 0;
  std::vector<int> index;  // the package's joint i is Pinocchio's velocity index index[i]
  Vector stiffness, gear_ratio, friction, inverse_inductance;
  Vector q, qd, torque;  // in Pinocchio's order
  Vector nx, na, nb, nc, ex, a, b, c, work;

  explicit Arm(int joints) : n(joints) {}

  // N(y) = rhs - A y for the A the coefficients were made for (FJEDRPlant._nonlinear_part):
  // the armature's input net / L, and the link's accelerations less A's link rows times y
  void nonlinear(const Vector& y, const double* net, const ConstMatrixMap& link_rows,
                 Vector& out) {
    out.setZero();
    for (int i = 0; i < n; ++i) {
      const int p = index[i];
      const double angle = y[i], rate = y[n + i], motor = y[2 * n + i];
      q[p] = angle;
      qd[p] = rate;
      torque[p] = stiffness[i] * (gear_ratio[i] * motor - angle) - friction[i] * rate;
      out[4 * n + i] = net[i] * inverse_inductance[i];
    }
    pinocchio::aba(model, data, q, qd, torque);
    out.segment(n, n).noalias() = -link_rows * y;
    for (int i = 0; i < n; ++i) out[n + i] += data.ddq[index[i]];
  }
};

// Whether D(q) at `state` has moved from `reference` by more than `allowed` in some entry (n x n,
// row-major, the package's order): FJEDRPlant._stepper's test for making the integrator again,
// true also where an entry is not a number
bool inertia_moved(Arm& arm, const double* state, const double* reference, const double* allowed) {
  const int n = arm.n;
  for (int i = 0; i < n; ++i) arm.q[arm.index[i]] = state[i];
  pinocchio::crba(arm.model, arm.data, arm.q);  // its upper triangle
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const int p = arm.index[i], r = arm.index[j];
      const double entry = p <= r ? arm.data.M(p, r) : arm.data.M(r, p);
      if (!(std::abs(entry - reference[i * n + j]) <= allowed[i * n + j])) return true;
    }
  }
  return false;
}

// x (5n, in place) after `steps` ETDRK4 steps: fjedr_arm_advance
void advance(Arm* arm, const double* coefficients, const double* link_rows, const double* net,
             int steps, double* state) {
  const int m = 5 * arm->n;
  const size_t size = static_cast<size_t>(m) * m;
  const ConstMatrixMap e_half(coefficients, m, m), half_phi1(coefficients + size, m, m),
      e_full(coefficients + 2 * size, m, m), f1(coefficients + 3 * size, m, m),
      f2(coefficients + 4 * size, m, m), f3(coefficients + 5 * size, m, m);
  const ConstMatrixMap link(link_rows, arm->n, m);
  Eigen::Map<Vector> x(state, m);
  Vector &nx = arm->nx, &na = arm->na, &nb = arm->nb, &nc = arm->nc, &ex = arm->ex;
  Vector &a = arm->a, &b = arm->b, &c = arm->c, &work = arm->work;
  for (int s = 0; s < steps; ++s) {
    // integration.ETDRK4.step, term for term
    arm->nonlinear(x, net, link, nx);
    ex.noalias() = e_half * x;
    a = ex;
    a.noalias() += half_phi1 * nx;
    arm->nonlinear(a, net, link, na);
    b = ex;
    b.noalias() += half_phi1 * na;
    arm->nonlinear(b, net, link, nb);
    c.noalias() = e_half * a;
    work = 2.0 * nb - nx;
    c.noalias() += half_phi1 * work;
    arm->nonlinear(c, net, link, nc);
    work = na + nb;
    ex.noalias() = e_full * x;
    ex.noalias() += f1 * nx;
    ex.noalias() += f2 * work;
    ex.noalias() += f3 * nc;
    x = ex;
  }
}

void copy_error(const char* what, char* error, int capacity) {
  if (error == nullptr || capacity <= 0) return;
  std::strncpy(error, what, static_cast<size_t>(capacity - 1));
  error[capacity - 1] = '\0';
}

}  // namespace

extern "C" {

// A handle for the model in `model_text` (pin.Model.saveToString()), or null with the reason in
// `error`. Each of the four per-joint arrays has n entries, in the package's joint order.
void* fjedr_arm_new(const char* model_text, int n, const int* index, const double* stiffness,
                    const double* gear_ratio, const double* friction,
                    const double* inverse_inductance, char* error, int error_capacity) {
  try {
    auto* arm = new Arm(n);
    arm->model.loadFromString(std::string(model_text));
    if (arm->model.nv != n || arm->model.nq != n) {
      delete arm;
      copy_error("the model's nq and nv differ from the joints given", error, error_capacity);
      return nullptr;
    }
    arm->data = pinocchio::Data(arm->model);
    arm->index.assign(index, index + n);
    arm->stiffness = Eigen::Map<const Vector>(stiffness, n);
    arm->gear_ratio = Eigen::Map<const Vector>(gear_ratio, n);
    arm->friction = Eigen::Map<const Vector>(friction, n);
    arm->inverse_inductance = Eigen::Map<const Vector>(inverse_inductance, n);
    arm->q = arm->qd = arm->torque = Vector::Zero(n);
    for (Vector* v : {&arm->nx, &arm->na, &arm->nb, &arm->nc, &arm->ex, &arm->a, &arm->b,
                      &arm->c, &arm->work})
      *v = Vector::Zero(5 * n);
    return arm;
  } catch (const std::exception& exc) {
    copy_error(exc.what(), error, error_capacity);
    return nullptr;
  }
}

void fjedr_arm_free(void* handle) { delete static_cast<Arm*>(handle); }

// q_ddot by ABA for (q, q_dot, torque) in the package's order: what the Python path's
// UrdfRobot.accelerations gives, for a test to compare.
void fjedr_arm_accelerations(void* handle, const double* q, const double* qd,
                             const double* torque, double* out) {
  auto* arm = static_cast<Arm*>(handle);
  for (int i = 0; i < arm->n; ++i) {
    arm->q[arm->index[i]] = q[i];
    arm->qd[arm->index[i]] = qd[i];
    arm->torque[arm->index[i]] = torque[i];
  }
  pinocchio::aba(arm->model, arm->data, arm->q, arm->qd, arm->torque);
  for (int i = 0; i < arm->n; ++i) out[i] = arm->data.ddq[arm->index[i]];
}

// fjedr_arm_advance where D(q) at `state` is still within `allowed` of `reference`, the D the
// coefficients were made at (inertia_moved), and 0; else 1, the state untouched (remake them)
int fjedr_arm_advance_within(void* handle, const double* coefficients, const double* link_rows,
                             const double* net, int steps, double* state,
                             const double* reference, const double* allowed) {
  auto* arm = static_cast<Arm*>(handle);
  if (inertia_moved(*arm, state, reference, allowed)) return 1;
  advance(arm, coefficients, link_rows, net, steps, state);
  return 0;
}

// x (5n, in place) after `steps` ETDRK4 steps with the net armature voltage `net` (n) held.
// `coefficients`: the six m x m matrices of integration.ETDRK4 (e_half, half_phi1, e_full, f1, f2,
// f3), row-major one after another; `link_rows`: rows n..2n of the A they were made for (n x m).
void fjedr_arm_advance(void* handle, const double* coefficients, const double* link_rows,
                       const double* net, int steps, double* state) {
  advance(static_cast<Arm*>(handle), coefficients, link_rows, net, steps, state);
}

}  // extern "C"

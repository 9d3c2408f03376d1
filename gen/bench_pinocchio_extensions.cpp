// Pinocchio's C++ side of `python -m gen.bench_extensions`: aba, computeMinverse,
// computeRNEADerivatives, computeABADerivatives, the tool frame's placement and Jacobian, and its
// classical acceleration, behind a C interface to one loaded model (whose last frame is the tool).
// Compiled once per (source, flags, compiler, Pinocchio version) and cached; see gen/bench_extensions.py.
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include <string>

namespace {
struct Loaded {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::FrameIndex tool;
  pinocchio::Data::Matrix6x jacobian;
  Eigen::VectorXd zero;  // qdd = 0, allocated once
};
Loaded *loaded = nullptr;

using Vector = Eigen::Map<const Eigen::VectorXd>;
using Output = Eigen::Map<Eigen::MatrixXd>;  // column-major, as Pinocchio stores matrices
}  // namespace

extern "C" {

// Load the model saved by pinocchio.Model.saveToText; returns its nq (0 on failure).
int pinx_load(const char *path) {
  try {
    loaded = new Loaded();
    loaded->model.loadFromText(std::string(path));
    loaded->data = pinocchio::Data(loaded->model);
    loaded->tool = static_cast<pinocchio::FrameIndex>(loaded->model.nframes - 1);
    loaded->jacobian = pinocchio::Data::Matrix6x::Zero(6, loaded->model.nv);
    loaded->zero = Eigen::VectorXd::Zero(loaded->model.nv);
    return loaded->model.nq;
  } catch (...) {
    return 0;
  }
}

void pinx_forward_dynamics(const double *q, const double *qd, const double *tau, double *qdd) {
  const int n = loaded->model.nq;
  pinocchio::aba(loaded->model, loaded->data, Vector(q, n), Vector(qd, n), Vector(tau, n));
  Output(qdd, n, 1) = loaded->data.ddq;
}

// The upper triangle, as Pinocchio computes it.
void pinx_mass_matrix_inverse(const double *q, double *minv) {
  const int n = loaded->model.nq;
  pinocchio::computeMinverse(loaded->model, loaded->data, Vector(q, n));
  Output(minv, n, n) = loaded->data.Minv;
}

// tau, dtau_dq, dtau_dv (and dtau_da = M, the upper triangle, which it also computes).
void pinx_inverse_dynamics_derivatives(const double *q, const double *qd, const double *qdd, double *out) {
  const int n = loaded->model.nq;
  pinocchio::computeRNEADerivatives(loaded->model, loaded->data, Vector(q, n), Vector(qd, n), Vector(qdd, n));
  Output(out, n, 1) = loaded->data.tau;
  Output(out + n, n, n) = loaded->data.dtau_dq;
  Output(out + n + n * n, n, n) = loaded->data.dtau_dv;
}

// ddq, ddq_dq, ddq_dv, Minv.
void pinx_forward_dynamics_derivatives(const double *q, const double *qd, const double *tau, double *out) {
  const int n = loaded->model.nq;
  pinocchio::computeABADerivatives(loaded->model, loaded->data, Vector(q, n), Vector(qd, n), Vector(tau, n));
  Output(out, n, 1) = loaded->data.ddq;
  Output(out + n, n, n) = loaded->data.ddq_dq;
  Output(out + n + n * n, n, n) = loaded->data.ddq_dv;
  Output(out + n + 2 * n * n, n, n) = loaded->data.Minv;
}

// forwardKinematics + updateFramePlacement + computeFrameJacobian (LOCAL_WORLD_ALIGNED): the
// tool's 4x4 pose (column-major) then its 6 x N Jacobian.
void pinx_tool_jacobian(const double *q, double *out) {
  const int n = loaded->model.nq;
  pinocchio::forwardKinematics(loaded->model, loaded->data, Vector(q, n));
  pinocchio::updateFramePlacement(loaded->model, loaded->data, loaded->tool);
  pinocchio::computeFrameJacobian(loaded->model, loaded->data, Vector(q, n), loaded->tool,
                                  pinocchio::LOCAL_WORLD_ALIGNED, loaded->jacobian);
  Output(out, 4, 4) = loaded->data.oMf[loaded->tool].toHomogeneousMatrix();
  Output(out + 16, 6, n) = loaded->jacobian;
}

// computeFrameJacobian alone (it places the joints it needs itself).
void pinx_frame_jacobian(const double *q, double *out) {
  const int n = loaded->model.nq;
  pinocchio::computeFrameJacobian(loaded->model, loaded->data, Vector(q, n), loaded->tool,
                                  pinocchio::LOCAL_WORLD_ALIGNED, loaded->jacobian);
  Output(out + 16, 6, n) = loaded->jacobian;
}

// forwardKinematics at qdd = 0 + getFrameClassicalAcceleration (LOCAL_WORLD_ALIGNED) = Jdot qd.
void pinx_tool_jacobian_dot_qd(const double *q, const double *qd, double *out) {
  const int n = loaded->model.nq;
  pinocchio::forwardKinematics(loaded->model, loaded->data, Vector(q, n), Vector(qd, n), loaded->zero);
  Output(out, 6, 1) = pinocchio::getFrameClassicalAcceleration(loaded->model, loaded->data, loaded->tool,
                                                               pinocchio::LOCAL_WORLD_ALIGNED).toVector();
}

}  // extern "C"

// Pinocchio's C++ side of `python -m gen.bench`: a C interface to one loaded model.
// Compiled once per (source, flags, compiler) and cached; see gen/bench.py.
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/regressor.hpp>

#include <string>

namespace {
struct Loaded {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::Model model_without_gravity;  // nonLinearEffects of this model is V = C(q, qd) qd
  pinocchio::Data data_without_gravity;
};
Loaded *loaded = nullptr;
}  // namespace

extern "C" {

// Load the model saved by pinocchio.Model.saveToText; returns its nq (0 on failure).
int pin_load(const char *path) {
  try {
    loaded = new Loaded();
    loaded->model.loadFromText(std::string(path));
    loaded->data = pinocchio::Data(loaded->model);
    loaded->model_without_gravity = loaded->model;
    loaded->model_without_gravity.gravity.setZero();
    loaded->data_without_gravity = pinocchio::Data(loaded->model_without_gravity);
    return loaded->model.nq;
  } catch (...) {
    return 0;
  }
}

void pin_inverse_dynamics(const double *q, const double *qd, const double *qdd, double *tau) {
  const int n = loaded->model.nq;
  pinocchio::rnea(loaded->model, loaded->data, Eigen::Map<const Eigen::VectorXd>(q, n),
                  Eigen::Map<const Eigen::VectorXd>(qd, n), Eigen::Map<const Eigen::VectorXd>(qdd, n));
  Eigen::Map<Eigen::VectorXd>(tau, n) = loaded->data.tau;
}

// Upper triangle only, as Pinocchio computes it (column-major copy of data.M).
void pin_mass_matrix(const double *q, double *m) {
  const int n = loaded->model.nq;
  pinocchio::crba(loaded->model, loaded->data, Eigen::Map<const Eigen::VectorXd>(q, n));
  Eigen::Map<Eigen::MatrixXd>(m, n, n) = loaded->data.M;
}

// V + G, Pinocchio's own fused bias term.
void pin_bias(const double *q, const double *qd, double *bias) {
  const int n = loaded->model.nq;
  pinocchio::nonLinearEffects(loaded->model, loaded->data, Eigen::Map<const Eigen::VectorXd>(q, n),
                              Eigen::Map<const Eigen::VectorXd>(qd, n));
  Eigen::Map<Eigen::VectorXd>(bias, n) = loaded->data.nle;
}

void pin_coriolis(const double *q, const double *qd, double *v) {
  const int n = loaded->model.nq;
  pinocchio::nonLinearEffects(loaded->model_without_gravity, loaded->data_without_gravity,
                              Eigen::Map<const Eigen::VectorXd>(q, n), Eigen::Map<const Eigen::VectorXd>(qd, n));
  Eigen::Map<Eigen::VectorXd>(v, n) = loaded->data_without_gravity.nle;
}

// Column-major, as Pinocchio stores it.
void pin_coriolis_matrix(const double *q, const double *qd, double *c) {
  const int n = loaded->model.nq;
  pinocchio::computeCoriolisMatrix(loaded->model, loaded->data, Eigen::Map<const Eigen::VectorXd>(q, n),
                                   Eigen::Map<const Eigen::VectorXd>(qd, n));
  Eigen::Map<Eigen::MatrixXd>(c, n, n) = loaded->data.C;
}

// N x 10N, column-major, the parameters of Pinocchio's joint frames.
void pin_regressor(const double *q, const double *qd, const double *qdd, double *y) {
  const int n = loaded->model.nq;
  pinocchio::computeJointTorqueRegressor(loaded->model, loaded->data, Eigen::Map<const Eigen::VectorXd>(q, n),
                                         Eigen::Map<const Eigen::VectorXd>(qd, n),
                                         Eigen::Map<const Eigen::VectorXd>(qdd, n));
  Eigen::Map<Eigen::MatrixXd>(y, n, 10 * n) = loaded->data.jointTorqueRegressor;
}

void pin_gravity(const double *q, double *g) {
  const int n = loaded->model.nq;
  pinocchio::computeGeneralizedGravity(loaded->model, loaded->data, Eigen::Map<const Eigen::VectorXd>(q, n));
  Eigen::Map<Eigen::VectorXd>(g, n) = loaded->data.g;
}

}  // extern "C"

// Pinocchio's own code generation, the peer of `python -m gen.bench` (gen/bench_peer.py):
// Pinocchio's algorithms run on casadi::SX symbols (the model cast with model.cast<casadi::SX>())
// and the traced graphs are emitted as C by casadi::CodeGenerator, each Function built with
// CasADi's common-subexpression elimination ("cse").
//
// Usage: bench_pinocchio_casadi MODEL.txt OUT.c
//   MODEL.txt: a model saved by pinocchio.Model.saveToText. OUT.c: the generated C, one function
//   per quantity, named peer_QUANTITY with CasADi's calling convention
//   (int peer_QUANTITY(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem),
//   sizes from peer_QUANTITY_work), every output dense and column-major as in Pinocchio's Data:
//   inverse_dynamics (rnea), mass_matrix (crba: the upper triangle, the lower one zero),
//   coriolis (nonLinearEffects of the model without gravity), bias (nonLinearEffects),
//   gravity (computeGeneralizedGravity), coriolis_matrix (computeCoriolisMatrix), regressor
//   (computeJointTorqueRegressor).
// Compiled once per (source, flags, compiler, versions) and cached (gen/bench_peer.py).
#include <pinocchio/autodiff/casadi.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/regressor.hpp>

#include <iostream>
#include <string>
#include <vector>

namespace {
typedef casadi::SX SX;
typedef pinocchio::ModelTpl<SX> SymbolicModel;
typedef SymbolicModel::Data SymbolicData;
typedef SymbolicModel::VectorXs SymbolicVector;

SymbolicVector as_vector(const SX &symbols) {
  std::vector<SX> entries = static_cast<std::vector<SX>>(symbols);
  return Eigen::Map<SymbolicVector>(entries.data(), static_cast<Eigen::Index>(entries.size()));
}

template <typename Matrix>
SX as_sx(const Eigen::MatrixBase<Matrix> &values) {
  SX result(values.rows(), values.cols());
  pinocchio::casadi::copy(values, result);
  return result;
}

casadi::Function function(const std::string &quantity, const std::vector<SX> &inputs, const SX &output) {
  return casadi::Function("peer_" + quantity, inputs, {SX::densify(output)}, casadi::Dict{{"cse", true}});
}
}  // namespace

int main(int argc, char **argv) {
  if (argc != 3) {
    std::cerr << "usage: " << argv[0] << " MODEL.txt OUT.c\n";
    return 2;
  }
  pinocchio::Model model;
  model.loadFromText(std::string(argv[1]));
  pinocchio::Model without_gravity = model;
  without_gravity.gravity.setZero();
  const SymbolicModel symbolic = model.cast<SX>(), symbolic_without_gravity = without_gravity.cast<SX>();
  SymbolicData data(symbolic), data_without_gravity(symbolic_without_gravity);
  const SX q = SX::sym("q", model.nq), qd = SX::sym("qd", model.nv), qdd = SX::sym("qdd", model.nv);
  const SymbolicVector configuration = as_vector(q), qd_ = as_vector(qd), qdd_ = as_vector(qdd);

  std::vector<casadi::Function> functions;
  pinocchio::rnea(symbolic, data, configuration, qd_, qdd_);
  functions.push_back(function("inverse_dynamics", {q, qd, qdd}, as_sx(data.tau)));
  pinocchio::crba(symbolic, data, configuration);
  functions.push_back(function("mass_matrix", {q}, as_sx(data.M)));
  pinocchio::nonLinearEffects(symbolic_without_gravity, data_without_gravity, configuration, qd_);
  functions.push_back(function("coriolis", {q, qd}, as_sx(data_without_gravity.nle)));
  pinocchio::nonLinearEffects(symbolic, data, configuration, qd_);
  functions.push_back(function("bias", {q, qd}, as_sx(data.nle)));
  pinocchio::computeGeneralizedGravity(symbolic, data, configuration);
  functions.push_back(function("gravity", {q}, as_sx(data.g)));
  pinocchio::computeCoriolisMatrix(symbolic, data, configuration, qd_);
  functions.push_back(function("coriolis_matrix", {q, qd}, as_sx(data.C)));
  pinocchio::computeJointTorqueRegressor(symbolic, data, configuration, qd_, qdd_);
  functions.push_back(function("regressor", {q, qd, qdd}, as_sx(data.jointTorqueRegressor)));

  const std::string out(argv[2]);
  const std::string::size_type slash = out.find_last_of('/');
  casadi::CodeGenerator generator(slash == std::string::npos ? out : out.substr(slash + 1),
                                  casadi::Dict{{"with_header", false}});
  for (const casadi::Function &f : functions) generator.add(f);
  generator.generate(slash == std::string::npos ? std::string() : out.substr(0, slash + 1));
  return 0;
}

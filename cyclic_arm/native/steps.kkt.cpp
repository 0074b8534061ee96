// The contact KKT solve of the shared-surface step (see steps.kkt.hpp).
//
// pinocchio::forwardDynamics(model, data, tau, J, gamma) has no instantiation in
// libpinocchio_default, so it is compiled here, optimised, apart from steps.cpp, so that the
// two translation units build in parallel.

#include "steps.kkt.hpp"

#include <pinocchio/algorithm/contact-dynamics.hpp>

namespace cyclic_arm_native {

void kkt_dynamics(const pinocchio::Model& model, pinocchio::Data& data, const Eigen::VectorXd& tau,
                  const Eigen::Matrix<double, 1, Eigen::Dynamic>& J, const Eigen::VectorXd& gamma) {
  pinocchio::forwardDynamics(model, data, tau, J, gamma);
}

}  // namespace cyclic_arm_native

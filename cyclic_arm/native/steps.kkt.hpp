// The contact KKT solve of the shared-surface step, compiled in steps.kkt.cpp.

#pragma once

#include <pinocchio/multibody.hpp>

namespace cyclic_arm_native {

// pinocchio::forwardDynamics(model, data, tau, J, gamma), after computeAllTerms: qddot into
// data.ddq and the multipliers into data.lambda_c.
void kkt_dynamics(const pinocchio::Model& model, pinocchio::Data& data, const Eigen::VectorXd& tau,
                  const Eigen::Matrix<double, 1, Eigen::Dynamic>& J, const Eigen::VectorXd& gamma);

}  // namespace cyclic_arm_native

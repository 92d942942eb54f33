// camtrack-bench peer: the same control step written the way a user of the
// standard libraries would write it: Orocos KDL for FK and the geometric
// Jacobian (ChainFkSolverPos_recursive, ChainJntToJacSolver on a KDL::Chain
// built from the robot's joints), dynamic-size Eigen (MatrixXd/VectorXd, heap
// temporaries) and a JacobiSVD damped pseudoinverse.
//
// Same law as Controller::step: the scaled stereographic task with the tangent
// basis (task.hpp), mobility weighting M, the same damping rule (mu^2 =
// (1 - sigma_min^2 / sigma_th^2) mu_max^2 below sigma_th), the joint-limit
// gradient in the nullspace, and the same limiter.  Point targets only.
#pragma once

#include <Eigen/Dense>
#include <memory>

#include "camtrack/controller.hpp"

namespace camtrack::bench {

class PeerKdl {
  public:
    PeerKdl(const RobotSpec& spec, const Controller& reference);
    ~PeerKdl();
    PeerKdl(const PeerKdl&) = delete;
    PeerKdl& operator=(const PeerKdl&) = delete;

    /// One step: the law's joint velocity `qdot` and the limited increment `dq`.
    void step(const StepInput& in, Eigen::VectorXd& qdot, Eigen::VectorXd& dq);

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace camtrack::bench

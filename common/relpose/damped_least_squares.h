// One damped least-squares loop (Levenberg-Marquardt), kept apart from the
// cost as Ceres' tiny_solver keeps its solver apart from the function. The
// cost hands over its Gauss-Newton system rather than residual rows, because
// the fit eliminates the ambient inside the normal equations
// (relpose_ambient.h). A fixed number of iterations, no early exit: the same
// time on the MCU for every segment.
//
// Cost concept:
//   using Scalar, State, System;  static constexpr int kNumParameters;
//   bool linearize(const State& x, System& sys)   sys.H, sys.g, sys.cost at x
//   State plus(const State& x, const Vector& dx)  the step on the state's manifold
//   void reweight(const State& x, System& sys)    after an accepted step: new
//       robust weights from sys's residuals, and sys relinearised under them
#pragma once

#include <cstdint>

#include "common/eigen.h"

namespace magstride {

enum class DampedLsqStatus : uint8_t {
  kConverged = 0,     // the last iteration's step below the tolerance (a rejected step counts as none)
  kNotConverged = 1,  // still stepping at the last iteration
  kSingular = 2,      // the damped normal matrix not positive definite
};

template <typename T>
struct DampedLsqOptions {
  int iterations = 6;
  T lambda0 = T(1e-3);            // initial damping, relative to the diagonal
  T step_tolerance = T(1e-3);     // |dx| of the last step for kConverged
};

template <typename T>
struct DampedLsqSummary {
  DampedLsqStatus status = DampedLsqStatus::kConverged;
  int iterations = 0;
  T last_step_norm = T(0);
};

// x and sys: the start and its linearisation in, the end and its out.
template <typename Cost>
DampedLsqSummary<typename Cost::Scalar> solve_damped_least_squares(Cost& cost, typename Cost::State& x,
                                                                   typename Cost::System& sys,
                                                                   const DampedLsqOptions<typename Cost::Scalar>& o) {
  using T = typename Cost::Scalar;
  constexpr int kN = Cost::kNumParameters;
  using Matrix = Eigen::Matrix<T, kN, kN>;
  using Vector = Eigen::Matrix<T, kN, 1>;
  DampedLsqSummary<T> summary;
  T lambda = o.lambda0;
  T last_step = T(0);
  for (int it = 0; it < o.iterations; ++it) {
    summary.iterations = it + 1;
    Matrix A = sys.H;
    for (int j = 0; j < kN; ++j) A(j, j) += lambda * sys.H(j, j);
    const Eigen::LLT<Matrix> llt(A);
    if (llt.info() != Eigen::Success) {
      summary.status = DampedLsqStatus::kSingular;
      return summary;
    }
    const Vector dx = llt.solve(sys.g);
    const typename Cost::State x_try = cost.plus(x, dx);
    typename Cost::System trial;
    if (cost.linearize(x_try, trial) && trial.cost < sys.cost) {
      x = x_try;
      sys = trial;
      cost.reweight(x, sys);
      lambda *= T(0.1);
      last_step = dx.norm();
    } else {
      lambda *= T(10);
      last_step = T(0);
    }
  }
  summary.last_step_norm = last_step;
  summary.status = last_step > o.step_tolerance ? DampedLsqStatus::kNotConverged : DampedLsqStatus::kConverged;
  return summary;
}

}  // namespace magstride

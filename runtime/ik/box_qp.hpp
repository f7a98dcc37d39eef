// Exact solver for small box-constrained strictly convex QPs:
//   minimise 1/2 x^T H x + g^T x  subject to  lb <= x <= ub,  H symmetric positive definite.
// This is the QP of the differential-IK arm head once its frozen DoFs are eliminated
// (diff_ik_arms.hpp): joint limits are the only constraints. A primal active-set method
// (Nocedal & Wright, Numerical Optimization, 2nd ed., alg. 16.3) on the bound constraints:
// the working set holds the variables fixed at a bound; each iteration minimises over the
// free ones (Cholesky of H_FF), steps to the first bound it would cross, and at a subspace
// minimiser releases the bound whose multiplier has the wrong sign. With H positive
// definite it terminates at the unique optimum. Work buffers are sized once (n <= kMaxVars),
// so solving does not allocate.
#pragma once

#include <array>

#include <Eigen/Dense>

namespace handoff {

class BoxQp {
 public:
  static constexpr int kMaxVars = 32;
  using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxVars, kMaxVars>;
  using Vector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxVars, 1>;

  enum class Status { kSolved, kInfeasible, kNotConverged };

  // x: the solution on kSolved (untouched otherwise). `iterations` counts active-set steps.
  Status solve(const Matrix& H, const Vector& g, const Vector& lb, const Vector& ub, Vector& x);
  int iterations() const { return iterations_; }

 private:
  Vector x_, gradient_;
  std::array<double, kMaxVars> y_{};                   // the free variables' minimiser
  std::array<double, kMaxVars> inv_diag_{};            // 1 / the factor's diagonal
  std::array<double, kMaxVars * kMaxVars> chol_{};     // Cholesky factor of H_FF, row-major, nf x nf
  Eigen::Matrix<int, Eigen::Dynamic, 1, 0, kMaxVars, 1> state_, free_;  // state: 0 free, -1 at lb, +1 at ub
  int iterations_ = 0;
};

}  // namespace handoff

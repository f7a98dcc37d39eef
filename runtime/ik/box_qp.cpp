#include "ik/box_qp.hpp"

#include <algorithm>
#include <cmath>

namespace handoff {

BoxQp::Status BoxQp::solve(const Matrix& H, const Vector& g, const Vector& lb, const Vector& ub, Vector& x) {
  const int n = static_cast<int>(g.size());
  iterations_ = 0;
  for (int i = 0; i < n; ++i) {
    if (!(lb[i] <= ub[i])) return Status::kInfeasible;  // also catches NaN bounds
  }
  // Start at the projection of 0 (the IK's "no motion" step, feasible whenever the joints are
  // inside their limits); clamped variables start in the working set.
  x_.resize(n);
  state_.resize(n);
  gradient_.resize(n);
  for (int i = 0; i < n; ++i) {
    x_[i] = std::clamp(0.0, lb[i], ub[i]);
    state_[i] = (lb[i] == ub[i] || (x_[i] == lb[i] && lb[i] > 0.0)) ? -1 : (x_[i] == ub[i] && ub[i] < 0.0 ? 1 : 0);
  }
  double h_max = -1.0, g_max = 0.0;  // the problem's scales, found at the first multiplier test
  const int max_iterations = 10 * n + 20;
  for (iterations_ = 1; iterations_ <= max_iterations; ++iterations_) {
    // Minimiser over the free variables with the others fixed.
    free_.resize(n);
    int nf = 0;
    for (int i = 0; i < n; ++i) {
      if (state_[i] == 0) free_[nf++] = i;
    }
    bool blocked = false;
    if (nf > 0) {
      for (int a = 0; a < nf; ++a) {
        const int i = free_[a];
        double r = -g[i];
        for (int j = 0; j < n; ++j) {
          if (state_[j] != 0) r -= H(i, j) * x_[j];
        }
        y_[a] = r;
      }
      // Cholesky H_FF = L L^T, then L L^T y = rhs: plain loops, as the blocks are a few
      // variables (Eigen's dynamic-size kernels cost more than the arithmetic here).
      for (int a = 0; a < nf; ++a) {
        double* la = &chol_[a * nf];
        for (int b = 0; b < a; ++b) {
          const double* lb_row = &chol_[b * nf];
          double v = H(free_[a], free_[b]);
          for (int k = 0; k < b; ++k) v -= la[k] * lb_row[k];
          la[b] = v * inv_diag_[b];
        }
        double v = H(free_[a], free_[a]);
        for (int k = 0; k < a; ++k) v -= la[k] * la[k];
        if (!(v > 0.0)) return Status::kNotConverged;  // H not positive definite
        la[a] = std::sqrt(v);
        inv_diag_[a] = 1.0 / la[a];  // one division per row: the solves multiply
      }
      for (int a = 0; a < nf; ++a) {
        double v = y_[a];
        for (int k = 0; k < a; ++k) v -= chol_[a * nf + k] * y_[k];
        y_[a] = v * inv_diag_[a];
      }
      for (int a = nf - 1; a >= 0; --a) {
        double v = y_[a];
        for (int k = a + 1; k < nf; ++k) v -= chol_[k * nf + a] * y_[k];
        y_[a] = v * inv_diag_[a];
      }
      // Step from x_F towards y, stopping at the first bound crossed.
      double alpha = 1.0;
      int block = -1, block_side = 0;
      for (int a = 0; a < nf; ++a) {
        const int i = free_[a];
        const double p = y_[a] - x_[i];
        if (y_[a] < lb[i] && p < 0.0) {
          const double t = (lb[i] - x_[i]) / p;
          if (t < alpha) alpha = t, block = i, block_side = -1;
        } else if (y_[a] > ub[i] && p > 0.0) {
          const double t = (ub[i] - x_[i]) / p;
          if (t < alpha) alpha = t, block = i, block_side = 1;
        }
      }
      alpha = std::max(alpha, 0.0);
      for (int a = 0; a < nf; ++a) {
        const int i = free_[a];
        x_[i] = block < 0 ? y_[a] : std::clamp(x_[i] + alpha * (y_[a] - x_[i]), lb[i], ub[i]);
      }
      if (block >= 0) {
        x_[block] = block_side < 0 ? lb[block] : ub[block];
        state_[block] = block_side;
        blocked = true;
      }
    }
    if (blocked) continue;
    // Subspace minimiser: optimal iff every fixed variable's multiplier has the right sign
    // (gradient >= 0 at a lower bound, <= 0 at an upper bound); with none fixed (the usual
    // small IK step) it is the unconstrained minimiser.
    bool any_fixed = false;
    for (int i = 0; i < n && !any_fixed; ++i) any_fixed = state_[i] != 0 && lb[i] != ub[i];
    if (!any_fixed) {
      x = x_;
      return Status::kSolved;
    }
    for (int i = 0; i < n; ++i) {
      double v = g[i];
      for (int j = 0; j < n; ++j) v += H(i, j) * x_[j];
      gradient_[i] = v;
    }
    // Relative to the gradient's scale at the current point (not the box width, which is
    // ~1e10 for an unlimited joint).
    int release = -1;
    if (h_max < 0.0) {
      h_max = H.cwiseAbs().maxCoeff();
      g_max = g.cwiseAbs().maxCoeff();
    }
    double worst = 1e-13 * (1.0 + g_max + h_max * x_.cwiseAbs().maxCoeff());
    for (int i = 0; i < n; ++i) {
      if (state_[i] == 0 || lb[i] == ub[i]) continue;
      const double violation = state_[i] < 0 ? -gradient_[i] : gradient_[i];
      if (violation > worst) worst = violation, release = i;
    }
    if (release < 0) {
      x = x_;
      return Status::kSolved;
    }
    state_[release] = 0;
  }
  return Status::kNotConverged;
}

}  // namespace handoff

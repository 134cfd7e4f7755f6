#pragma once
// One control step of a trial: outer loop → inner loop → saturation → one log row
// (Python: dqadmittance.compiled.row_layout; the object-by-object reference is
// Admittance.step → InnerController.step → Safety.filter in dqadmittance.sim.trial).
//
// Log row (doubles, caller-owned, row_width(n, kind) of them):
//   q, dq, q_true, tau_cmd, tau_applied (n each), x, x_c (8 each), wrench_eff, wrench_c (6 each),
//   cond_M, and for TAC: cond_MD, a_hat (n, before the update), beta_min, beta_max,
//   projected (n, 0/1), bounds_valid (0/1), md_indefinite (0/1).
#include <cstdint>

#include "dqadmittance/admittance.hpp"
#include "dqadmittance/inner.hpp"
#include "dqadmittance/types.hpp"

namespace dqa {

/// Number of doubles of one log row (the layout above).
inline int row_width(int n, InnerKind kind) { return 5 * n + 29 + (kind == InnerKind::Tac ? 2 * n + 5 : 0); }

/// τ clipped to ±τ_max into `out` (n entries each); returns whether any joint was clipped and
/// counts the clipped joints in `per_joint` (may be null). A non-finite τ is copied unclipped,
/// counts nothing, and sets `finite` false. (Python: Safety.filter.)
bool saturate(const double* tau, const double* tau_max, int n, double* out, std::int64_t* per_joint, bool& finite);

/// The admittance, an inner loop and the torque saturation in one step. The parts are the
/// caller's (held by reference: their state is the state of this loop, readable between steps).
template <int N>
class ClosedLoop {
 public:
  /// tau_max [N m] (n). Throws std::invalid_argument if its size differs from the inner loop's n.
  ClosedLoop(Admittance& admittance, InnerLoop<N>& inner, const VecN<N>& tau_max);

  /// Where the per-joint saturation counts go (n int64, caller-owned; null: not counted).
  void set_saturation_counts(std::int64_t* per_joint) { per_joint_ = per_joint; }

  /// One control step.
  ///   q, dq: measured joint angles [rad] and estimated rates [rad/s]; q_true: the true angles
  ///   (logged only); wrench: [f; m] on the effector, effector frame; x_d, x_d_dot, x_d_ddot:
  ///   vec8 of the desired pose and its derivatives; terms: the model terms at (q, dq).
  /// Outputs: tau_applied (the saturated τ; see Status), clipped (any joint saturated), row.
  /// Status (nothing throws):
  ///   Ok;
  ///   BadInput: q or x not finite (checked first: nothing updated, τ = 0), or an inner-loop
  ///     input (dq, x_c, ẋ_c, ẍ_c, ς^c) not finite (the admittance has advanced, the inner
  ///     loop's state is untouched, τ = NaN);
  ///   BadWrench: the wrench is not finite (after q, before x: nothing updated, τ = 0);
  ///   BadTorque: τ not finite or its squared norm overflows (the states have advanced; τ is the
  ///     unsaturated command, not saturated, not counted; the row's τ fields are not written).
  Status step(const VecN<N>& q, const VecN<N>& dq, const VecN<N>& q_true, const Vec6& wrench, const Vec8& x_d,
              const Vec8& x_d_dot, const Vec8& x_d_ddot, const Terms<N>& terms, VecN<N>& tau_applied, bool& clipped,
              double* row);

  Admittance& admittance() { return adm_; }
  InnerLoop<N>& inner() { return inner_; }
  int width() const { return row_width(inner_.n(), inner_.params().kind); }

 private:
  Admittance& adm_;
  InnerLoop<N>& inner_;
  VecN<N> tau_max_, tau_;
  Vec8 x_c_, x_c_dot_, x_c_ddot_;
  std::int64_t* per_joint_ = nullptr;
};

extern template class ClosedLoop<7>;
extern template class ClosedLoop<Eigen::Dynamic>;

}  // namespace dqa

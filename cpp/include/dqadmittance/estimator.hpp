#pragma once
// Joint velocity and acceleration from the measured angles (dqadmittance.sim.estimator,
// Section 5 of the paper: only q is measured).
//   q̇_k = (q_k − q_{k−1}) / Ts,   q̈_k = (q̇_k − q̇_{k−1}) / Ts          (α = 0: the paper)
//   q̇_k = α q̇_{k−1} + (1 − α)(q_k − q_{k−1}) / Ts,
//   q̈_k = α q̈_{k−1} + (1 − α)(q̇_k − q̇_{k−1}) / Ts                     (α = exp(−2π f_c Ts))
// The first sample gives q̇ = q̈ = 0 (the arm starts at rest). Units: rad, rad/s, rad/s².
// update() allocates nothing, throws nothing and cannot fail (a non-finite q propagates; the
// monitor and the controllers check their inputs).
#include "dqadmittance/types.hpp"

namespace dqa {

template <int N>
class BackwardDifference {
 public:
  /// n joints (n = N for fixed N), period Ts [s] > 0, filter pole α in [0, 1] (0: none; the
  /// caller computes exp(−2π f_c Ts), so that Python and C++ use the same number).
  /// Throws std::invalid_argument otherwise.
  BackwardDifference(int n, double Ts, double alpha = 0.0);

  int n() const { return static_cast<int>(q_.size()); }
  double Ts() const { return Ts_; }
  double alpha() const { return alpha_; }

  /// Forget the past samples (the next update gives q̇ = q̈ = 0).
  void reset();
  /// Take the new angles q [rad] (n doubles).
  void update(const double* q);
  void update(const Eigen::Ref<const VecN<N>>& q) { update(q.data()); }

  bool started() const { return started_; }
  const VecN<N>& q() const { return q_; }      ///< the last sample [rad]
  const VecN<N>& dq() const { return dq_; }    ///< q̇ [rad/s]
  const VecN<N>& ddq() const { return ddq_; }  ///< q̈ [rad/s²]

 private:
  double Ts_, inv_ts_, alpha_;
  bool started_ = false;
  VecN<N> q_, dq_, ddq_;
};

extern template class BackwardDifference<7>;
extern template class BackwardDifference<Eigen::Dynamic>;

}  // namespace dqa

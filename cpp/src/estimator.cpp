// BackwardDifference (estimator.hpp): the reference's arithmetic in the same order, no FMA.
#pragma GCC optimize("fp-contract=off")
#include "dqadmittance/estimator.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace dqa {

template <int N>
BackwardDifference<N>::BackwardDifference(int n, double Ts, double alpha)
    : Ts_(Ts), inv_ts_(1.0 / Ts), alpha_(alpha), q_(n < 1 ? 1 : n), dq_(n < 1 ? 1 : n), ddq_(n < 1 ? 1 : n) {
  if (n < 1 || (N != Eigen::Dynamic && n != N))
    throw std::invalid_argument("BackwardDifference: n = " + std::to_string(n) + " joints is not allowed here");
  if (!(Ts > 0.0) || !std::isfinite(Ts)) throw std::invalid_argument("BackwardDifference: Ts must be > 0 and finite");
  if (!(alpha >= 0.0 && alpha <= 1.0)) throw std::invalid_argument("BackwardDifference: alpha must be in [0, 1]");
  reset();
}

template <int N>
void BackwardDifference<N>::reset() {
  started_ = false;
  q_.setZero();
  dq_.setZero();
  ddq_.setZero();
}

template <int N>
void BackwardDifference<N>::update(const double* q) {
  const int n = static_cast<int>(q_.size());
  if (!started_) {
    for (int i = 0; i < n; ++i) q_[i] = q[i];
    started_ = true;
    return;
  }
  const double a = alpha_, inv_ts = inv_ts_;
  for (int i = 0; i < n; ++i) {
    double v = (q[i] - q_[i]) * inv_ts;
    if (a > 0.0) {
      v = a * dq_[i] + (1.0 - a) * v;
      ddq_[i] = a * ddq_[i] + (1.0 - a) * (v - dq_[i]) * inv_ts;
    } else {
      ddq_[i] = (v - dq_[i]) * inv_ts;
    }
    dq_[i] = v;
    q_[i] = q[i];
  }
}

template class BackwardDifference<7>;
template class BackwardDifference<Eigen::Dynamic>;

}  // namespace dqa

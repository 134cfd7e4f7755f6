// MomentumObserver (observer.hpp): the reference's arithmetic in the same order, no FMA.
#pragma GCC optimize("fp-contract=off")
#include "dqadmittance/observer.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace dqa {

namespace {
bool finite_nonneg(const Eigen::VectorXd& v) {
  for (int i = 0; i < v.size(); ++i)
    if (!(v[i] >= 0.0) || !std::isfinite(v[i])) return false;
  return true;
}
}  // namespace

template <int N>
MomentumObserver<N>::MomentumObserver(int n, const ObserverParams& p)
    : p_(p), fv_(n < 1 ? 1 : n), fc_(n < 1 ? 1 : n), p0_(n < 1 ? 1 : n), I_(n < 1 ? 1 : n), r_raw_(n < 1 ? 1 : n),
      r_(n < 1 ? 1 : n), bias_(n < 1 ? 1 : n), beta_(n < 1 ? 1 : n), mom_(n < 1 ? 1 : n), tau_prev_(n < 1 ? 1 : n), JT_(n < 1 ? 1 : n, 6), svd_(n < 1 ? 1 : n, 6, kOptions) {
  if (n < 1 || (N != Eigen::Dynamic && n != N))
    throw std::invalid_argument("MomentumObserver: n = " + std::to_string(n) + " joints is not allowed here");
  if (!(p.Ts > 0.0) || !std::isfinite(p.Ts)) throw std::invalid_argument("MomentumObserver: Ts must be > 0 and finite");
  if (!(p.gain > 0.0) || !std::isfinite(p.gain)) throw std::invalid_argument("MomentumObserver: the gain K_O must be > 0 and finite");
  if (!(p.friction_velocity > 0.0) || !std::isfinite(p.friction_velocity))
    throw std::invalid_argument("MomentumObserver: friction_velocity must be > 0 and finite");
  if (!(p.dls_epsilon >= 0.0) || !std::isfinite(p.dls_epsilon) || !(p.dls_lambda_max >= 0.0) || !std::isfinite(p.dls_lambda_max))
    throw std::invalid_argument("MomentumObserver: dls_epsilon and dls_lambda_max must be >= 0 and finite");
  if (!(p.rcond >= 0.0) || !(p.rcond < 1.0)) throw std::invalid_argument("MomentumObserver: rcond must be in [0, 1)");
  for (const Eigen::VectorXd* v : {&p.friction_viscous, &p.friction_coulomb}) {
    if (v->size() != 0 && v->size() != n)
      throw std::invalid_argument("MomentumObserver: a friction vector must have n = " + std::to_string(n) + " values or none");
    if (!finite_nonneg(*v)) throw std::invalid_argument("MomentumObserver: friction coefficients must be >= 0 and finite");
  }
  fv_.setZero();
  fc_.setZero();
  if (p.friction_viscous.size()) fv_ = p.friction_viscous;
  if (p.friction_coulomb.size()) fc_ = p.friction_coulomb;
  friction_ = p.friction_viscous.size() || p.friction_coulomb.size();
  kd_ = -std::expm1(-p.gain * p.Ts) / p.Ts;
  bias_.setZero();
  reset();
}

template <int N>
void MomentumObserver<N>::reset() {
  started_ = false;
  p0_.setZero();
  I_.setZero();
  r_raw_.setZero();
  tau_prev_.setZero();
  r_ = -bias_;
}

template <int N>
Status MomentumObserver<N>::update(const Eigen::Ref<const VecN<N>>& dq, const Eigen::Ref<const VecN<N>>& tau,
                                   const MatN<N>& M, const MatN<N>& C, const VecN<N>& g) {
  const int n = this->n();
  if (dq.size() != n || tau.size() != n) return Status::BadInput;
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(dq[i]) || !std::isfinite(tau[i])) return Status::BadInput;
  // mom = M q̇ by rows (the reference: the same sum order)
  for (int i = 0; i < n; ++i) {
    double s = 0.0;
    for (int j = 0; j < n; ++j) s += M(i, j) * dq[j];
    mom_[i] = s;
  }
  if (!started_) {
    p0_ = mom_;
    tau_prev_ = tau;
    I_.setZero();
    r_raw_.setZero();
    r_ = r_raw_ - bias_;
    started_ = true;
    return Status::Ok;
  }
  const double Ts = p_.Ts, inv_vc = 1.0 / p_.friction_velocity;
  for (int i = 0; i < n; ++i) {
    double ct = 0.0;  // (Cᵀ q̇)_i = Σ_j C(j, i) q̇_j
    for (int j = 0; j < n; ++j) ct += C(j, i) * dq[j];
    double t = p_.midpoint ? 0.5 * (tau[i] + tau_prev_[i]) : tau[i];
    if (friction_) t = t - (fv_[i] * dq[i] + fc_[i] * std::tanh(dq[i] * inv_vc));
    beta_[i] = t + ct - g[i] + r_raw_[i];
  }
  for (int i = 0; i < n; ++i) {
    I_[i] = I_[i] + Ts * beta_[i];
    r_raw_[i] = kd_ * (mom_[i] - p0_[i] - I_[i]);
    r_[i] = r_raw_[i] - bias_[i];
    tau_prev_[i] = tau[i];
  }
  return Status::Ok;
}

template <int N>
double MomentumObserver<N>::wrench(const Mat6N<N>& J, Vec6& out) {
  out.setZero();
  if (J.cols() != n()) return 0.0;
  JT_ = J.transpose();
  svd_.compute(JT_, kOptions);  // Jᵀ = V Σ Uᵀ: Jᵀ's U is J's V (n×6), Jᵀ's V is J's U (6×6)
  const auto& s = svd_.singularValues();
  const auto& U = svd_.matrixV();
  const auto& V = svd_.matrixU();
  const int k_all = static_cast<int>(s.size());
  const double tol = p_.rcond * s(0);
  const double sigma_min = s(std::min(kTaskRank, k_all) - 1);
  const double lam2 = p_.dls_epsilon > 0.0 ? dls_damping(sigma_min, p_.dls_epsilon, p_.dls_lambda_max) : 0.0;
  for (int k = 0; k < k_all; ++k) {
    if (!(s(k) > tol)) continue;
    const double gk = lam2 == 0.0 ? 1.0 / s(k) : s(k) / (s(k) * s(k) + lam2);
    const double c = gk * V.col(k).dot(r_);
    out.noalias() += c * U.col(k);
  }
  return lam2;
}

template class MomentumObserver<7>;
template class MomentumObserver<Eigen::Dynamic>;

}  // namespace dqa

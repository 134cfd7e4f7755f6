#pragma once
// Template bodies of inner.hpp (explicitly instantiated in cpp/src/control.cpp).
#include <cmath>
#include <limits>
#include <stdexcept>

#include "dqadmittance/inner.hpp"
#include "dqadmittance/linalg.hxx"

namespace dqa {

template <typename Derived>
inline bool all_finite(const Eigen::MatrixBase<Derived>& v) {
  double total = 0.0;  // x·0 is NaN for ±inf and NaN
  for (Eigen::Index i = 0; i < v.size(); ++i) total += v.coeff(i) * 0.0;
  return total == 0.0;
}

template <int N>
InnerLoop<N>::InnerLoop(const InnerParams<N>& params, const VecN<N>& a_hat0)
    : n_(static_cast<int>(params.kp.size())), p_(params), diag_(n_), a_hat_(a_hat0), pinv_(n_), eig_(n_),
      Jp_(n_, 8), U_(n_, n_), j1_(n_), j2_(n_), j3_(n_), combined_(n_), dq_r_(n_), ddq_r_(n_), sigma_(n_),
      proj_(n_), us_(n_), nu_(n_), cond_term_(n_) {
  if (n_ < 1 || n_ > kMaxJoints || (N != Eigen::Dynamic && n_ != N))
    throw std::invalid_argument("InnerLoop: the number of joints must be in [1, 64] (and N for a fixed-size loop)");
  if (p_.kd.size() != n_ || p_.ki.size() != n_ || p_.L.size() != n_ || p_.Lambda.size() != n_ || a_hat_.size() != n_)
    throw std::invalid_argument("InnerLoop: kp, kd, ki, L, Lambda and a_hat0 must all have n entries");
  if (!(p_.Ts > 0.0) || !std::isfinite(p_.Ts)) throw std::invalid_argument("InnerLoop: Ts must be a positive finite number");
  if (!(p_.integral_limit.array() > 0.0).all()) throw std::invalid_argument("InnerLoop: integral_limit must be > 0");
  integral_.setZero();
}

template <int N>
void InnerLoop<N>::task_acceleration(const VecN<N>& dq, const Terms<N>& t, const Vec8& x_c, const Vec8& x_c_dot,
                                     const Vec8& x_c_ddot, bool transpose) {
  x_err_ = t.x - x_c;
  x_err_dot_.noalias() = t.J * dq;
  x_err_dot_ -= x_c_dot;
  for (int i = 0; i < 8; ++i) {
    const double v = integral_(i) + p_.Ts * x_err_(i);
    integral_(i) = std::min(std::max(v, -p_.integral_limit(i)), p_.integral_limit(i));
  }
  j1_.noalias() = Jp_ * x_err_;
  j2_.noalias() = Jp_ * x_err_dot_;
  j3_.noalias() = Jp_ * integral_;
  combined_ = p_.kp.cwiseProduct(j1_) + p_.kd.cwiseProduct(j2_) + p_.ki.cwiseProduct(j3_);
  if (transpose)
    v8_.noalias() = Jp_.transpose() * combined_;
  else
    v8_.noalias() = t.J * combined_;
  a_x_ = x_c_ddot - v8_;
}

template <int N>
void InnerLoop<N>::tac_law(const VecN<N>& dq, const Terms<N>& t, const Vec8& x_c_dot, const Vec8& x_c_ddot,
                           VecN<N>& tau) {
  const int n = n_;
  v8_ = x_c_dot - p_.alpha * x_err_;
  dq_r_.noalias() = Jp_ * v8_;
  v8_.noalias() = -(t.J_dot * dq);
  v8_ += x_c_ddot - p_.alpha * x_err_dot_;
  ddq_r_.noalias() = Jp_ * v8_;
  eig_.compute(t.M, Eigen::ComputeEigenvectors);
  const auto& ev = eig_.eigenvalues();
  const auto& evec = eig_.eigenvectors();
  for (int i = 0; i < n; ++i) {  // descending
    sigma_(i) = ev(n - 1 - i);
    U_.col(i) = evec.col(n - 1 - i);
  }
  const double s1 = sigma_(0), sn = sigma_(n - 1);
  const double d_sigma = (sn + s1) / 10.0;
  const double beta_min = sn + d_sigma, beta_max = s1 - d_sigma;
  const double delta = (beta_max - beta_min) / n;
  diag_.a_hat = a_hat_;
  proj_.noalias() = U_.transpose() * ddq_r_;  // Y = U diag(Uᵀ q̈_r): Y â = D̄ q̈_r
  diag_.projected.setConstant(false);
  cond_term_.setZero();
  const bool valid = beta_min < beta_max;
  const double cond_m = s1 / sn;
  double cond_md = cond_m;  // D̄ not applied (collapsed bounds, or no conditioning): M + D̄ = M
  bool md_indefinite = false;
  if (valid && p_.conditioning) {
    j1_ = diag_.a_hat.cwiseProduct(proj_);
    cond_term_.noalias() = U_ * j1_;
    j2_ = dq - dq_r_;
    us_.noalias() = U_.transpose() * j2_;
    nu_ = -p_.L.cwiseProduct(proj_.cwiseProduct(us_));  // −L Yᵀ s
    double md_max = -std::numeric_limits<double>::infinity(), md_min = std::numeric_limits<double>::infinity();
    bool positive = true;
    for (int i = 0; i < n; ++i) {
      const double eta_max = beta_max - i * delta;
      const double eta_min = beta_max - (i + 1.0) * delta;
      const double ai = diag_.a_hat(i);
      bool p;
      if (p_.fig3) {
        const double nominal = ai + p_.Ts * nu_(i);
        p = (ai < eta_min && nominal < eta_min) || (ai > eta_max && nominal > eta_max);
      } else {
        p = (ai < eta_min && nu_(i) <= 0.0) || (ai > eta_max && nu_(i) >= 0.0);
      }
      diag_.projected(i) = p;
      double rate;
      if (p) {
        const double d = eta_min - ai;
        const double rho = d > 0 ? 1.0 : (d < 0 ? -1.0 : 0.0);
        rate = p_.L(i) * p_.Lambda(i) * rho;
      } else {
        rate = nu_(i);
      }
      // departures (off by default: rate_limit = inf, clip_to_region = false leave the paper's step)
      rate = std::min(std::max(rate, -p_.rate_limit), p_.rate_limit);
      double next = ai + p_.Ts * rate;
      if (p_.clip_to_region) next = std::min(std::max(next, eta_min), eta_max);
      a_hat_(i) = next;
      // the eigenvalues of M + D̄ = U (S + diag(â)) Uᵀ, with the â applied in this step
      const double md = sigma_(i) + ai;
      if (!(md > 0.0)) positive = false;  // ≤ 0 or NaN
      md_max = std::max(md_max, md);
      md_min = std::min(md_min, md);
    }
    md_indefinite = !positive;
    cond_md = positive ? md_max / md_min : std::numeric_limits<double>::infinity();
  }
  tau.noalias() = t.J.transpose() * a_x_;
  tau.noalias() += t.M * ddq_r_;
  tau.noalias() += t.C * dq_r_;
  tau += t.g;
  tau += cond_term_;
  diag_.cond_M = cond_m;
  diag_.cond_MD = cond_md;
  diag_.beta_min = beta_min;
  diag_.beta_max = beta_max;
  diag_.bounds_valid = valid;
  diag_.md_indefinite = md_indefinite;
}

template <int N>
bool InnerLoop<N>::step(const VecN<N>& dq, const Terms<N>& t, const Vec8& x_c, const Vec8& x_c_dot,
                        const Vec8& x_c_ddot, const Vec6& wrench_c, VecN<N>& tau) {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  if (!(all_finite(dq) && all_finite(x_c) && all_finite(x_c_dot) && all_finite(x_c_ddot) && all_finite(wrench_c))) {
    tau.setConstant(nan);
    diag_.cond_M = diag_.cond_MD = diag_.beta_min = diag_.beta_max = nan;
    diag_.a_hat = a_hat_;
    diag_.projected.setConstant(false);
    diag_.bounds_valid = false;
    diag_.md_indefinite = false;
    return false;
  }
  pinv_.compute(t.J, p_.pinv, Jp_);
  switch (p_.kind) {
    case InnerKind::Tidfl:
      task_acceleration(dq, t, x_c, x_c_dot, x_c_ddot, false);
      v8_ = a_x_;
      v8_.noalias() -= t.J_dot * dq;
      j1_.noalias() = Jp_ * v8_;  // a_q
      tau.noalias() = t.M * j1_;
      tau.noalias() += t.C * dq;
      tau += t.g;
      diag_.cond_M = cond_spd(t.M, eig_);
      break;
    case InnerKind::Tpid:
      task_acceleration(dq, t, x_c, x_c_dot, x_c_ddot, false);
      tau.noalias() = Jp_ * a_x_;
      tau += t.g;
      diag_.cond_M = cond_spd(t.M, eig_);
      break;
    case InnerKind::Tac:
      task_acceleration(dq, t, x_c, x_c_dot, x_c_ddot, true);
      tac_law(dq, t, x_c_dot, x_c_ddot, tau);
      break;
  }
  if (p_.null_space_damping != 0.0) {
    v8_.noalias() = t.J * dq;
    j1_.noalias() = Jp_ * v8_;
    tau -= p_.null_space_damping * (dq - j1_);
  }
  return true;
}

}  // namespace dqa

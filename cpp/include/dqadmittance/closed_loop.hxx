#pragma once
// Template bodies of closed_loop.hpp (explicitly instantiated in cpp/src/control.cpp).
#include <cmath>
#include <stdexcept>

#include "dqadmittance/closed_loop.hpp"
#include "dqadmittance/inner.hxx"

namespace dqa {

template <int N>
ClosedLoop<N>::ClosedLoop(Admittance& admittance, InnerLoop<N>& inner, const VecN<N>& tau_max)
    : adm_(admittance), inner_(inner), tau_max_(tau_max), tau_(inner.n()) {
  if (tau_max.size() != inner.n()) throw std::invalid_argument("ClosedLoop: tau_max must have n entries");
}

template <int N>
Status ClosedLoop<N>::step(const VecN<N>& q, const VecN<N>& dq, const VecN<N>& q_true, const Vec6& wrench,
                           const Vec8& x_d, const Vec8& x_d_dot, const Vec8& x_d_ddot, const Terms<N>& terms,
                           VecN<N>& tau_applied, bool& clipped, double* row) {
  const int n = inner_.n();
  clipped = false;
  // in the order the object-by-object loop meets them: q, the wrench (admittance), x, then the
  // inner loop's inputs
  if (!all_finite(q)) {
    tau_applied.setZero();
    return Status::BadInput;
  }
  if (!all_finite(wrench)) {
    tau_applied.setZero();
    return Status::BadWrench;
  }
  if (!all_finite(terms.x)) {
    tau_applied.setZero();
    return Status::BadInput;
  }
  const Vec4 r_eff = terms.x.template head<4>();
  adm_.step(x_d, x_d_dot, x_d_ddot, r_eff, wrench);
  const Mat3x8& xc = adm_.xc();
  x_c_ = xc.row(0).transpose();
  x_c_dot_ = xc.row(1).transpose();
  x_c_ddot_ = xc.row(2).transpose();
  // the log: measurements and poses first (the diagnostics after the law)
  for (int i = 0; i < n; ++i) {
    row[i] = q(i);
    row[n + i] = dq(i);
    row[2 * n + i] = q_true(i);
  }
  int o = 5 * n;
  for (int i = 0; i < 8; ++i) {
    row[o + i] = terms.x(i);
    row[o + 8 + i] = x_c_(i);
  }
  o += 16;
  for (int i = 0; i < 6; ++i) {
    row[o + i] = wrench(i);
    row[o + 6 + i] = adm_.wrench_c()(i);
  }
  o += 12;
  const bool ok = inner_.step(dq, terms, x_c_, x_c_dot_, x_c_ddot_, adm_.wrench_c(), tau_);
  const InnerDiagnostics<N>& d = inner_.diagnostics();
  row[o] = d.cond_M;
  if (inner_.params().kind == InnerKind::Tac) {
    row[o + 1] = d.cond_MD;
    for (int i = 0; i < n; ++i) {
      row[o + 2 + i] = d.a_hat(i);
      row[o + 4 + n + i] = d.projected(i) ? 1.0 : 0.0;
    }
    row[o + 2 + n] = d.beta_min;
    row[o + 3 + n] = d.beta_max;
    row[o + 4 + 2 * n] = d.bounds_valid ? 1.0 : 0.0;
    row[o + 5 + 2 * n] = d.md_indefinite ? 1.0 : 0.0;
  }
  if (!ok) {
    tau_applied = tau_;
    return Status::BadInput;
  }
  double squares = 0.0;
  for (int i = 0; i < n; ++i) squares += tau_(i) * tau_(i);
  if (!std::isfinite(squares)) {  // as InnerController.step: non-finite or overflowing
    tau_applied = tau_;
    return Status::BadTorque;
  }
  bool finite = true;
  clipped = saturate(tau_.data(), tau_max_.data(), n, tau_applied.data(), per_joint_, finite);
  for (int i = 0; i < n; ++i) {
    row[3 * n + i] = tau_(i);
    row[4 * n + i] = tau_applied(i);
  }
  return Status::Ok;
}

}  // namespace dqa

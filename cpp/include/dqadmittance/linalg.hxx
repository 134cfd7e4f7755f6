#pragma once
// Template bodies of linalg.hpp (explicitly instantiated in cpp/src/control.cpp).
#include <algorithm>

#include "dqadmittance/linalg.hpp"

namespace dqa {

template <int N>
PosePinv<N>::PosePinv(int n) : svd_(8, n, kOptions) {}

template <int N>
double PosePinv<N>::compute(const Mat8N<N>& J, const PinvOptions& opt, MatN8<N>& out) {
  svd_.compute(J, kOptions);
  const auto& s = svd_.singularValues();
  const auto& U = svd_.matrixU();
  const auto& V = svd_.matrixV();
  const int k_all = static_cast<int>(s.size());
  const double tol = opt.rcond * s(0);
  const double sigma_min = s(std::min(kTaskRank, k_all) - 1);
  const double lam2 = opt.dls_epsilon > 0.0 ? dls_damping(sigma_min, opt.dls_epsilon, opt.dls_lambda_max) : 0.0;
  out.setZero();
  for (int k = 0; k < k_all; ++k) {
    if (!(s(k) > tol)) continue;
    const double inv = lam2 == 0.0 ? 1.0 / s(k) : s(k) / (s(k) * s(k) + lam2);
    out.noalias() += (inv * V.col(k)) * U.col(k).transpose();
  }
  return lam2;
}

}  // namespace dqa

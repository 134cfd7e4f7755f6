#include "dqadmittance/admittance_gains.hpp"

#include <Eigen/LU>
#include <cmath>
#include <stdexcept>
#include <unsupported/Eigen/MatrixFunctions>

namespace dqa {

AdmittanceMatrices admittance_matrices(const Eigen::Matrix<double, 6, 6>& M_d, const Eigen::Matrix<double, 6, 6>& B_d,
                                       const Eigen::Matrix<double, 6, 6>& K_d, double Ts) {
  if (!(Ts > 0.0) || !std::isfinite(Ts)) throw std::invalid_argument("admittance: Ts must be a positive finite period [s]");
  if (!M_d.allFinite() || !B_d.allFinite() || !K_d.allFinite())
    throw std::invalid_argument("admittance: M_d, B_d and K_d must be finite");
  Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(M_d);
  if (!lu.isInvertible()) throw std::invalid_argument("admittance: M_d must be invertible");
  AdmittanceMatrices out;
  out.m_inv = lu.inverse();
  Eigen::Matrix<double, 12, 12> a = Eigen::Matrix<double, 12, 12>::Zero();
  a.topRightCorner<6, 6>().setIdentity();
  a.bottomLeftCorner<6, 6>() = -out.m_inv * K_d;
  a.bottomRightCorner<6, 6>() = -out.m_inv * B_d;
  Eigen::Matrix<double, 18, 18> big = Eigen::Matrix<double, 18, 18>::Zero();
  big.topLeftCorner<12, 12>() = a * Ts;
  big.block<6, 6>(6, 12) = -out.m_inv * Ts;
  const Eigen::Matrix<double, 18, 18> e = big.exp();
  if (!e.allFinite()) throw std::invalid_argument("admittance: the gains give a non-finite discretisation at this Ts");
  out.ad = e.topLeftCorner<12, 12>();
  out.bd = e.topRightCorner<12, 6>();
  out.a_low = a.bottomRows<6>();
  return out;
}

Admittance make_admittance(const Eigen::Matrix<double, 6, 6>& M_d, const Eigen::Matrix<double, 6, 6>& B_d,
                           const Eigen::Matrix<double, 6, 6>& K_d, double Ts) {
  const AdmittanceMatrices m = admittance_matrices(M_d, B_d, K_d, Ts);
  return Admittance(m.ad, m.bd, m.a_low, m.m_inv);
}

}  // namespace dqa

// SensorModel (sensors.hpp). The operations are those of the NumPy/Numba reference in the same
// order; no contraction into fused multiply-adds, so that the logs stay bit-identical.
#pragma GCC optimize("fp-contract=off")
#include "dqadmittance/sensors.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace dqa {

void ft_wrench(const double* R, const double* force, const double* torque, const Vec3& tw, double c, Vec6& w) {
  // Rᵀ m_tool g (site_xmat is row-major, site → world)
  const double f0 = R[0] * tw[0] + R[3] * tw[1] + R[6] * tw[2];
  const double f1 = R[1] * tw[0] + R[4] * tw[1] + R[7] * tw[2];
  const double f2 = R[2] * tw[0] + R[5] * tw[1] + R[8] * tw[2];
  w[0] = -force[0] - f0;
  w[1] = -force[1] - f1;
  w[2] = -force[2] - f2;
  // c × f = c (−f_y, f_x, 0)
  w[3] = -torque[0] + c * f1;
  w[4] = -torque[1] - c * f0;
  w[5] = -torque[2];
}

template <int N>
SensorModel<N>::SensorModel(int n, const SensorParams& params)
    : n_(n), n_normals_(0), p_(params), noisy_ft_(false), q_(n < 1 ? 1 : n) {
  if (n < 1 || (N != Eigen::Dynamic && n != N))
    throw std::invalid_argument("SensorModel: n = " + std::to_string(n) + " joints is not allowed here");
  if (!(p_.encoder_noise >= 0.0) || !(p_.encoder_resolution >= 0.0) || !std::isfinite(p_.encoder_noise) ||
      !std::isfinite(p_.encoder_resolution))
    throw std::invalid_argument("SensorModel: encoder noise and resolution must be finite and >= 0");
  if (!(p_.ft_alpha >= 0.0 && p_.ft_alpha <= 1.0))
    throw std::invalid_argument("SensorModel: the F/T filter pole alpha must be in [0, 1]");
  if (!p_.ft_std.allFinite() || (p_.ft_std.array() < 0.0).any() || !p_.ft_bias.allFinite() ||
      !p_.tool_weight.allFinite() || !std::isfinite(p_.tool_com_z))
    throw std::invalid_argument("SensorModel: F/T noise, bias and tool weight must be finite (noise >= 0)");
  if (p_.site < 0 || p_.force_adr < 0 || p_.torque_adr < 0)
    throw std::invalid_argument("SensorModel: MuJoCo ids and addresses must be >= 0");
  noisy_ft_ = (p_.ft_std.array() > 0.0).any();
  n_normals_ = (p_.encoder_noise > 0.0 ? n : 0) + (noisy_ft_ ? 6 : 0);
  q_.setZero();
  w_.setZero();
  w_true_.setZero();
  w_filt_.setZero();
}

template <int N>
void SensorModel<N>::read(const double* qpos, const double* xmat, const double* sensordata, const double* normals) {
  const int n = n_;
  for (int i = 0; i < n; ++i) q_[i] = qpos[i];
  int k = 0;
  if (p_.encoder_noise > 0.0) {
    for (int i = 0; i < n; ++i) q_[i] += p_.encoder_noise * normals[i];
    k = n;
  }
  if (p_.encoder_resolution > 0.0) {
    const double res = p_.encoder_resolution;
    for (int i = 0; i < n; ++i) q_[i] = res * std::rint(q_[i] / res);
  }
  ft_wrench(xmat, sensordata + p_.force_adr, sensordata + p_.torque_adr, p_.tool_weight, p_.tool_com_z, w_true_);
  for (int i = 0; i < 6; ++i) w_[i] = w_true_[i] + p_.ft_bias[i];
  if (noisy_ft_)
    for (int i = 0; i < 6; ++i) w_[i] += p_.ft_std[i] * normals[k + i];
  const double a = p_.ft_alpha;
  if (a > 0.0) {
    if (filter_started_)
      for (int i = 0; i < 6; ++i) w_[i] = a * w_filt_[i] + (1.0 - a) * w_[i];
    w_filt_ = w_;
  }
  filter_started_ = true;
}

template class SensorModel<7>;
template class SensorModel<Eigen::Dynamic>;

}  // namespace dqa

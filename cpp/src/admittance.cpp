// The admittance outer loop (see dqadmittance/admittance.hpp).
#include "dqadmittance/admittance.hpp"

#include <cmath>

namespace dqa {

void theta_functions(double s, double& big_theta, double& f, double& fp_over_s) {
  if (s < kSeriesBelow) {
    const double s2 = s * s;
    big_theta = 1.0 - s2 / 6.0 + s2 * s2 / 120.0 - std::pow(s2, 3) / 5040.0;
    f = -1.0 / 3.0 + s2 / 30.0 - s2 * s2 / 840.0 + std::pow(s2, 3) / 45360.0;
    fp_over_s = 1.0 / 15.0 - s2 / 210.0 + s2 * s2 / 7560.0 - std::pow(s2, 3) / 498960.0;
    return;
  }
  const double sn = std::sin(s), cs = std::cos(s);
  big_theta = sn / s;
  f = (s * cs - sn) / std::pow(s, 3);
  fp_over_s = (3.0 * sn - 3.0 * s * cs - s * s * sn) / std::pow(s, 5);
}

namespace {

/// out[o..o+3] = a ⊗ b (Hamilton product)
inline void qmul(const double* a, const double* b, double* out) {
  const double a0 = a[0], a1 = a[1], a2 = a[2], a3 = a[3];
  const double b0 = b[0], b1 = b[1], b2 = b[2], b3 = b[3];
  out[0] = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3;
  out[1] = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2;
  out[2] = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1;
  out[3] = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0;
}

/// out[0..3] += scale · (0, u) ⊗ q
inline void pure_mul(double u1, double u2, double u3, double q0, double q1, double q2, double q3, double* out,
                     double scale) {
  out[0] += scale * -(u1 * q1 + u2 * q2 + u3 * q3);
  out[1] += scale * (q0 * u1 + u2 * q3 - u3 * q2);
  out[2] += scale * (q0 * u2 + u3 * q1 - u1 * q3);
  out[3] += scale * (q0 * u3 + u1 * q2 - u2 * q1);
}

const double kConj8[8] = {1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0};

}  // namespace

Vec8 dq_mul(const Vec8& a, const Vec8& b) {
  Vec8 out;
  double tmp[4];
  qmul(a.data(), b.data(), out.data());
  qmul(a.data(), b.data() + 4, out.data() + 4);
  qmul(a.data() + 4, b.data(), tmp);
  for (int i = 0; i < 4; ++i) out(4 + i) += tmp[i];
  return out;
}

void exp_and_derivatives(const Vec6& y, const Vec6& y_dot, const Vec6& y_ddot, Mat3x8& out) {
  const double a = y(0), b = y(1), c = y(2);
  const double ad = y_dot(0), bd = y_dot(1), cd = y_dot(2);
  const double add = y_ddot(0), bdd = y_ddot(1), cdd = y_ddot(2);
  const double s = std::sqrt(a * a + b * b + c * c);
  double big_theta, f, fp;
  theta_functions(s, big_theta, f, fp);
  const double th_thd = a * ad + b * bd + c * cd;
  const double thd_thd = ad * ad + bd * bd + cd * cd;
  const double th_thdd = a * add + b * bdd + c * cdd;
  const double big_theta_dot = f * th_thd;
  const double f_dot = fp * th_thd;
  out.setZero();
  out(0, 0) = std::cos(s);
  out(0, 1) = big_theta * a;
  out(0, 2) = big_theta * b;
  out(0, 3) = big_theta * c;
  const double k1 = f * th_thd;
  out(1, 0) = -big_theta * th_thd;
  out(1, 1) = k1 * a + big_theta * ad;
  out(1, 2) = k1 * b + big_theta * bd;
  out(1, 3) = k1 * c + big_theta * cd;
  const double k2 = f_dot * th_thd + f * thd_thd;
  const double k3 = f * th_thd + big_theta_dot;
  const double k4 = f * th_thdd;
  out(2, 0) = -big_theta_dot * th_thd - big_theta * thd_thd - big_theta * th_thdd;
  out(2, 1) = k2 * a + k3 * ad + k4 * a + big_theta * add;
  out(2, 2) = k2 * b + k3 * bd + k4 * b + big_theta * bdd;
  out(2, 3) = k2 * c + k3 * cd + k4 * c + big_theta * cdd;
  // dual parts with p = 2t pure: ½ p r ; ½ (ṗ r + p ṙ) ; ½ (p̈ r + 2 ṗ ṙ + p r̈)  (½·2 = 1)
  const double p1 = y(3), p2 = y(4), p3 = y(5);
  const double pd1 = y_dot(3), pd2 = y_dot(4), pd3 = y_dot(5);
  const double pdd1 = y_ddot(3), pdd2 = y_ddot(4), pdd3 = y_ddot(5);
  const double r0 = out(0, 0), r1 = out(0, 1), r2 = out(0, 2), r3 = out(0, 3);
  const double rd0 = out(1, 0), rd1 = out(1, 1), rd2 = out(1, 2), rd3 = out(1, 3);
  const double rdd0 = out(2, 0), rdd1 = out(2, 1), rdd2 = out(2, 2), rdd3 = out(2, 3);
  double* row0 = out.data() + 4;  // row-major: row r starts at 8 r
  double* row1 = out.data() + 12;
  double* row2 = out.data() + 20;
  pure_mul(p1, p2, p3, r0, r1, r2, r3, row0, 1.0);
  pure_mul(pd1, pd2, pd3, r0, r1, r2, r3, row1, 1.0);
  pure_mul(p1, p2, p3, rd0, rd1, rd2, rd3, row1, 1.0);
  pure_mul(pdd1, pdd2, pdd3, r0, r1, r2, r3, row2, 1.0);
  pure_mul(pd1, pd2, pd3, rd0, rd1, rd2, rd3, row2, 2.0);
  pure_mul(p1, p2, p3, rdd0, rdd1, rdd2, rdd3, row2, 1.0);
}

Vec6 rotate_wrench(const Vec4& q, const Vec6& w) {
  const double qw = q(0), qx = q(1), qy = q(2), qz = q(3);
  Vec6 out;
  for (int k = 0; k < 6; k += 3) {
    const double vx = w(k), vy = w(k + 1), vz = w(k + 2);
    // v' = v + 2 q_w (u × v) + 2 u × (u × v), u = (qx, qy, qz)
    const double cx = qy * vz - qz * vy, cy = qz * vx - qx * vz, cz = qx * vy - qy * vx;
    out(k) = vx + 2.0 * (qw * cx + qy * cz - qz * cy);
    out(k + 1) = vy + 2.0 * (qw * cy + qz * cx - qx * cz);
    out(k + 2) = vz + 2.0 * (qw * cz + qx * cy - qy * cx);
  }
  return out;
}

Vec6 gamma_log(const Vec6& y, const Vec6& wrench_c) {
  const double a = y(0), b = y(1), c = y(2);
  const double s = std::sqrt(a * a + b * b + c * c);
  double big_theta, f, fp;
  theta_functions(s, big_theta, f, fp);
  const double w = std::cos(s), x1 = big_theta * a, x2 = big_theta * b, x3 = big_theta * c;
  const double m1 = wrench_c(3), m2 = wrench_c(4), m3 = wrench_c(5);
  // v = m̄ r (quaternion product (0, m)(w, x))
  const double v0 = -m1 * x1 - m2 * x2 - m3 * x3;
  const double v1 = m1 * w + m2 * x3 - m3 * x2;
  const double v2 = -m1 * x3 + m2 * w + m3 * x1;
  const double v3 = m1 * x2 - m2 * x1 + m3 * w;
  const double proj = f * (a * v1 + b * v2 + c * v3) - big_theta * v0;
  Vec6 out;
  out << 2.0 * (proj * a + big_theta * v1), 2.0 * (proj * b + big_theta * v2), 2.0 * (proj * c + big_theta * v3),
      2.0 * wrench_c(0), 2.0 * wrench_c(1), 2.0 * wrench_c(2);
  return out;
}

Admittance::Admittance(const Mat12& ad, const Mat12x6& bd, const Mat6x12& a_low, const Mat6& m_inv)
    : ad_(ad), bd_(bd), a_low_(a_low), m_inv_(m_inv) {}

void Admittance::reset(const Vec12& state, const Vec8& x_c0, double sign) {
  state_ = state;
  x_c_prev_ = x_c0;
  sign_ = sign;
}

void Admittance::step(const Vec8& x_d, const Vec8& x_d_dot, const Vec8& x_d_ddot, const Vec4& r_eff,
                      const Vec6& wrench) {
  // the wrench in the compliant frame: r_c* r_eff
  const double rc_conj[4] = {x_c_prev_(0), -x_c_prev_(1), -x_c_prev_(2), -x_c_prev_(3)};
  Vec4 rel;
  qmul(rc_conj, r_eff.data(), rel.data());
  wrench_c_ = rotate_wrench(rel, wrench);
  const Vec6 y = state_.head<6>(), y_dot = state_.tail<6>();
  const Vec6 gamma = gamma_log(y, wrench_c_);
  const Vec6 y_ddot = a_low_ * state_ - m_inv_ * gamma;
  Mat3x8 xdc;
  exp_and_derivatives(y, y_dot, y_ddot, xdc);
  Vec8 conj[3];
  for (int r = 0; r < 3; ++r) {
    for (int i = 0; i < 8; ++i) conj[r](i) = kConj8[i] * xdc(r, i);
    xc_.row(r) = sign_ * dq_mul(x_d, conj[r]).transpose();
  }
  bool moving = false;
  for (int i = 0; i < 8; ++i) moving = moving || x_d_dot(i) != 0.0 || x_d_ddot(i) != 0.0;
  if (moving) {  // the product rule with ẋ_d, ẍ_d
    const Vec8 t1 = dq_mul(x_d_dot, conj[0]), t2 = dq_mul(x_d_ddot, conj[0]), t3 = dq_mul(x_d_dot, conj[1]);
    for (int i = 0; i < 8; ++i) {
      xc_(1, i) += sign_ * t1(i);
      xc_(2, i) += sign_ * (t2(i) + 2.0 * t3(i));
    }
  }
  y_old_ = state_;
  state_.noalias() = ad_ * y_old_;
  state_.noalias() += bd_ * gamma;
  x_c_prev_ = xc_.row(0).transpose();
}

}  // namespace dqa

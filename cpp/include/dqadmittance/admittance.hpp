#pragma once
// The outer loop: dual-quaternion-log admittance (eq. 18, Section 3.1 of Fonseca, Adorno,
// Fraisse), one step per control period. Python reference: dqadmittance.admittance.Admittance
// (backend="numpy"; its helpers _exp_and_derivatives, _rotate_wrench, _gamma_log).
//
// State [y; ẏ] with y = vec6 log(x_dc) = [θ; t] (rotation [rad] first: half angle × axis; then
// translation [m]: half the translation), x_dc = x_c* x_d. M_d ÿ + B_d ẏ + K_d y = −Γ_log^c with
// Γ_log^c = G_logᵀ(x_dc) ς^c (eq. 17); ς^c = [f; m] the measured wrench rotated from the effector
// into the compliant frame by r_c* r_eff. The linear part is integrated exactly over Ts with Γ held
// (zero-order hold): [y; ẏ]⁺ = A_d [y; ẏ] + B_d Γ.
#include <Eigen/Core>

#include "dqadmittance/types.hpp"

namespace dqa {

using Vec12 = Eigen::Matrix<double, 12, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat12 = Eigen::Matrix<double, 12, 12>;
using Mat12x6 = Eigen::Matrix<double, 12, 6>;
using Mat6x12 = Eigen::Matrix<double, 6, 12>;
/// rows x, ẋ, ẍ of a vec8 and its first two time derivatives
using Mat3x8 = Eigen::Matrix<double, 3, 8, Eigen::RowMajor>;

/// |θ| below which the small-angle series of theta_functions is used (dqadmittance.dq._SERIES_BELOW)
constexpr double kSeriesBelow = 2e-2;

/// Θ(s) = sin s / s, f(s) = (s cos s − sin s)/s³ and f'(s)/s for s = |θ| = φ/2
/// (dqadmittance.dq._theta_functions; Taylor series below kSeriesBelow).
void theta_functions(double s, double& big_theta, double& f, double& fp_over_s);

/// Rows: vec8 of x = exp(y), ẋ = Q8 ẏ, ẍ = Q̇8 ẏ + Q8 ÿ (eq. 11 and its derivative; small-angle safe).
void exp_and_derivatives(const Vec6& y, const Vec6& y_dot, const Vec6& y_ddot, Mat3x8& out);

/// [r f r*; r m r*] for the unit quaternion q = vec4 r and w = [f; m].
Vec6 rotate_wrench(const Vec4& q, const Vec6& w);

/// Γ_log = G_logᵀ(exp y) ς (eq. 17) without forming G_log: [2 Q4ᵀ vec4(m̄ r); 2 f].
Vec6 gamma_log(const Vec6& y, const Vec6& wrench_c);

/// vec8 of the dual-quaternion product a b.
Vec8 dq_mul(const Vec8& a, const Vec8& b);

/// The admittance outer loop with its state held inside. Real-time shape: fixed-size, no heap,
/// no exceptions in step().
class Admittance {
 public:
  /// From the exact ZOH discretisation (A_d 12×12, B_d 12×6), the lower half of the continuous
  /// system matrix a_low = [−M_d⁻¹K_d, −M_d⁻¹B_d] (6×12) and M_d⁻¹ (as the Python Admittance
  /// computes them with SciPy's expm; dqadmittance.admittance.Admittance.__init__).
  Admittance(const Mat12& ad, const Mat12x6& bd, const Mat6x12& a_low, const Mat6& m_inv);

  /// Start from [y; ẏ] = state, x_c(0) = x_c0 (vec8), σ = sign (±1, see Admittance.shortest_path).
  void reset(const Vec12& state, const Vec8& x_c0, double sign);

  /// One control period: x_c, ẋ_c, ẍ_c now (x_c = σ x_d x_dc*, product rule with ẋ_d, ẍ_d
  /// when either is non-zero), the compliant wrench, and [y; ẏ] advanced by Ts.
  ///   x_d, x_d_dot, x_d_ddot: vec8 of the desired pose and its derivatives (base frame);
  ///   r_eff: vec4 of the effector's orientation P(x); wrench: [f; m] on the effector,
  ///   effector frame [N, N m]. No input checks (the callers check finiteness first).
  void step(const Vec8& x_d, const Vec8& x_d_dot, const Vec8& x_d_ddot, const Vec4& r_eff, const Vec6& wrench);

  // outputs of the last step
  const Mat3x8& xc() const { return xc_; }         ///< rows x_c, ẋ_c, ẍ_c (vec8)
  const Vec6& wrench_c() const { return wrench_c_; }  ///< ς^c = [f; m], compliant frame
  const Vec12& state_before() const { return y_old_; }  ///< [y; ẏ] before the update

  // state (read/write between steps)
  Vec12& state() { return state_; }              ///< [y; ẏ]
  const Vec12& state() const { return state_; }
  Vec8& x_c() { return x_c_prev_; }              ///< the last x_c (x_c(0) after reset)
  const Vec8& x_c() const { return x_c_prev_; }
  double sign() const { return sign_; }
  void set_sign(double s) { sign_ = s; }

 private:
  Mat12 ad_;
  Mat12x6 bd_;
  Mat6x12 a_low_;
  Mat6 m_inv_;
  Vec12 state_ = Vec12::Zero();
  Vec8 x_c_prev_ = (Vec8() << 1, 0, 0, 0, 0, 0, 0, 0).finished();
  double sign_ = 1.0;
  Mat3x8 xc_ = Mat3x8::Zero();
  Vec6 wrench_c_ = Vec6::Zero();
  Vec12 y_old_ = Vec12::Zero();
};

}  // namespace dqa

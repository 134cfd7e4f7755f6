#pragma once
// The generalized-momentum observer of the external joint torque and the effector wrench it
// implies (issue 21; De Luca & Mattone, ICRA 2005; Haddadin, De Luca, Albu-Schäffer, IEEE
// T-RO 33(6), 2017). Python reference: dqadmittance.sim.momentum_observer.MomentumObserver.
//
// Continuous law: r = K_O (p(t) − p(0) − ∫₀ᵗ (τ + Cᵀq̇ − g + r) ds),  p = M q̇, so that
// ṙ = K_O (τ_ext − r): a first-order filtered τ_ext with no q̈ and no M⁻¹.
// As implemented, per control period Ts (k = 0 the first sample, the arm taken at rest or not):
//   k = 0:  p₀ = M₀ q̇₀,  I₀ = 0,  r₀ = 0
//   k ≥ 1:  τ_f = F_v ⊙ q̇_k + F_c ⊙ tanh(q̇_k / v_c)                 (friction model, 0 by default)
//           I_k = I_{k−1} + Ts (τ̄_k − τ_f + C_kᵀ q̇_k − g_k + r_{k−1})
//           τ̄_k = τ_k, or with `midpoint` ½ (τ_k + τ_{k−1})
//           r_k = K_d (M_k q̇_k − p₀ − I_k),   K_d = (1 − e^{−K_O Ts}) / Ts
// τ_k is the measured joint torque over the period that ends at sample k (on the testbed: the
// torque applied since the previous sample). With the momentum balance p_k − p_{k−1} =
// Ts (τ_k − τ_f + Cᵀq̇ − g + τ_ext) this gives r_k = r_{k−1} + (1 − e^{−K_O Ts})(τ_ext − r_{k−1}):
// the continuous lag e^{−K_O t} sampled exactly (K_d → K_O as Ts → 0).
// `midpoint`: for a q̇ that is the backward difference (q_k − q_{k−1})/Ts — the mean velocity of
// the last period, the velocity at t_k − Ts/2 — p_k is the momentum at t_k − Ts/2, and the
// balance between two such instants takes half of each of the last two periods' torques.
// Without it, such a q̇ makes r respond to the acceleration (≈ −K_O (Ts/2) M q̈), which on the
// testbed at 5 ms destabilises the admittance loop; with it the pairing error is O(Ts²).
// A bias taken at rest (take_bias) is subtracted from the output only: r_out = r_k − r_bias.
//
// The wrench [f; m] on the effector (N, N m; the effector frame, m about its origin: the F/T
// sensor's frame and the admittance's input) from τ_ext = Jᵀ [f; m], J the 6×n Jacobian of the
// effector twist [v; ω] in the effector frame (Pinocchio's LOCAL frame Jacobian), by the damped
// least-squares inverse of Jᵀ through one SVD J = Σ σ_k u_k v_kᵀ (computed as Jᵀ's, Eigen's JacobiSVD):
//   [f; m] = Σ_{σ_k > rcond σ₁} σ_k / (σ_k² + λ²) u_k (v_kᵀ r_out),
//   λ² = dls_damping(σ_min, ε, λ_max) = (1 − (σ_min/ε)²) λ_max² for σ_min < ε, else 0
// (σ_min the min(6, n)-th singular value; linalg.hpp): the least-squares wrench away from
// singularities, damped near them.
// update() and wrench() allocate nothing and throw nothing; constructors validate and throw
// std::invalid_argument.
#include <type_traits>

#include <Eigen/SVD>

#include "dqadmittance/linalg.hpp"
#include "dqadmittance/types.hpp"

namespace dqa {

template <int N>
using Mat6N = Eigen::Matrix<double, 6, N>;

/// The observer's parameters (MomentumObserver in Python; sim.testbed.observer_* keys).
struct ObserverParams {
  double Ts = 0.005;             ///< control period [s] > 0
  double gain = 50.0;            ///< K_O, the observer's bandwidth [1/s] > 0
  Eigen::VectorXd friction_viscous;  ///< F_v per joint [N m s/rad] ≥ 0 (empty: none)
  Eigen::VectorXd friction_coulomb;  ///< F_c per joint [N m] ≥ 0 (empty: none)
  double friction_velocity = 0.01;   ///< v_c of tanh(q̇/v_c) [rad/s] > 0
  double dls_epsilon = 0.05;     ///< ε of the wrench's damping (σ_min below it: damped) ≥ 0
  double dls_lambda_max = 0.05;  ///< λ_max of the wrench's damping ≥ 0
  double rcond = 1e-10;          ///< singular values below rcond σ₁ are dropped
  bool midpoint = false;         ///< τ̄_k = ½ (τ_k + τ_{k−1}): q̇ is a backward difference
};

template <int N>
class MomentumObserver {
 public:
  MomentumObserver(int n, const ObserverParams& p);

  int n() const { return static_cast<int>(r_.size()); }
  const ObserverParams& params() const { return p_; }
  double discrete_gain() const { return kd_; }  ///< K_d [1/s]

  /// Forget the past (the next update is sample 0); the bias is kept.
  void reset();
  /// One sample: joint velocity q̇ [rad/s], measured joint torque τ [N m], M, C, g of the
  /// controller's model at (q, q̇). Status::BadInput (state untouched) if q̇ or τ is not finite.
  Status update(const Eigen::Ref<const VecN<N>>& dq, const Eigen::Ref<const VecN<N>>& tau, const MatN<N>& M,
                const MatN<N>& C, const VecN<N>& g);
  /// The effector wrench [f; m] from r_out through J (6×n, effector frame, rows [v; ω]);
  /// returns λ² (0: undamped).
  double wrench(const Mat6N<N>& J, Vec6& out);

  /// Take the current r as the bias (at rest); clear it.
  void take_bias() {
    bias_ = r_raw_;
    r_ = r_raw_ - bias_;
  }
  void clear_bias() {
    bias_.setZero();
    r_ = r_raw_;
  }

  bool started() const { return started_; }
  const VecN<N>& r() const { return r_; }          ///< r_out = r − bias [N m]
  const VecN<N>& r_raw() const { return r_raw_; }  ///< r before the bias [N m]
  const VecN<N>& bias() const { return bias_; }
  const VecN<N>& integral() const { return I_; }
  const VecN<N>& p0() const { return p0_; }

 private:
  // Jᵀ (n×6, tall as PosePinv's J): for N = Dynamic a fully dynamic matrix with thin U, V (the
  // forms whose SVD does not allocate once sized); for N = 7 fixed-size with full U, V
  using SvdMat = std::conditional_t<N == Eigen::Dynamic, Eigen::MatrixXd, Eigen::Matrix<double, N, 6>>;
  static constexpr int kOptions = (N == Eigen::Dynamic) ? (Eigen::ComputeThinU | Eigen::ComputeThinV)
                                                        : (Eigen::ComputeFullU | Eigen::ComputeFullV);
  ObserverParams p_;
  double kd_;
  bool started_ = false, friction_ = false;
  VecN<N> fv_, fc_, p0_, I_, r_raw_, r_, bias_, beta_, mom_, tau_prev_;
  SvdMat JT_;
  Eigen::JacobiSVD<SvdMat> svd_;
};

extern template class MomentumObserver<7>;
extern template class MomentumObserver<Eigen::Dynamic>;

}  // namespace dqa

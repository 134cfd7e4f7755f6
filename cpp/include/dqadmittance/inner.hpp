#pragma once
// The inner motion loops (Section 4): TIDFL (eqs. 20–22), TPID (22–23) and TAC (22, 24–26, 28)
// with its adaptive conditioning of M (Section 4.3.1). Python reference:
// dqadmittance.controllers.{tidfl,tpid,tac} (backend="numpy") and controllers.base.
//
// Shared (controllers.base.InnerController): the pseudoinverse J⁺ (PosePinv: Moore–Penrose or
// damped least squares), the saturated integral of vec8 x̃, a_x of eq. 22 with the task gains
// applied as left (K_q (J⁺ e)) (left = J for eq. 27, J⁺ᵀ for TAC's eq. 28), and the optional
// null-space damping −k (I − J⁺J) q̇.
//   TIDFL: u = M J⁺ (a_x − J̇ q̇) + C q̇ + g
//   TPID:  u = J⁺ a_x + g
//   TAC:   u = Jᵀ a_x + M q̈_r + C q̇_r + g + Y â, q̇_r = J⁺(ẋ_c − α x̃), q̈_r = J⁺(ẍ_c − α ẋ̃ − J̇ q̇),
//          M = U S Uᵀ (descending), Y â = U diag(â) Uᵀ q̈_r, â advanced by forward Euler over Ts
//          with the projection of eq. 26 ("fig3" or "eq26" reading, see controllers/tac.py);
//          cond(M) ≤ 1.5 (β_min ≥ β_max): adaptation frozen, no conditioning term.
//          cond(M + D̄) = max(σ_i + â_i)/min(σ_i + â_i) of the â this step applies, +inf (and
//          md_indefinite) when some σ_i + â_i ≤ 0 or is NaN: an indefinite or singular M + D̄.
//          Departures from the paper, off by default: conditioning = false (D̄ ≡ 0: no Y â, no
//          update; the ablation "tac_nodbar"), a bound on |â̇_i| (rate_limit), â clipped into its
//          sub-interval of Ω after each update (clip_to_region).
// Units: SI (q̇ [rad/s], τ [N m]); vec8 in the base frame; Ts [s].
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <limits>
#include <type_traits>

#include "dqadmittance/linalg.hpp"
#include "dqadmittance/types.hpp"

namespace dqa {

enum class InnerKind : int { Tidfl = 0, Tpid = 1, Tac = 2 };

template <int N>
using VecNb = Eigen::Matrix<bool, N, 1>;

/// the most joints of a Dynamic-size loop (controllers.base.MAX_JOINTS)
constexpr int kMaxJoints = 64;
/// M's type in the eigensolver: for N = Dynamic a bounded-size matrix stored inline, since
/// Eigen's SelfAdjointEigenSolver allocates a workspace per compute() for heap-sized matrices
template <int N>
using EigMat = std::conditional_t<N == Eigen::Dynamic,
                                  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxJoints, kMaxJoints>, MatN<N>>;

/// Parameters of an inner loop (validated by the Python constructors; the C++ constructor
/// checks sizes and signs only).
template <int N>
struct InnerParams {
  InnerKind kind = InnerKind::Tac;
  double Ts = 0.005;              ///< control period [s] (integral, adaptation)
  VecN<N> kp, kd, ki;             ///< diagonals of K_Pq, K_Dq, K_Iq (eq. 29)
  Vec8 integral_limit;            ///< symmetric saturation of ∫ vec8 x̃ dt
  PinvOptions pinv;               ///< J⁺ (paper: dls_epsilon = 0)
  double null_space_damping = 0;  ///< k of −k (I − J⁺J) q̇ [N m s/rad]; 0: the paper
  // TAC only
  double alpha = 0.5;             ///< α of ẋ_r, ẍ_r [1/s]
  VecN<N> L, Lambda;              ///< diagonals of the adaptation gain L and of Λ
  bool fig3 = true;               ///< projection reading: true "fig3", false "eq26"
  bool conditioning = true;       ///< false: D̄ ≡ 0 (no Y â, â not updated): TAC without D̄
  double rate_limit = std::numeric_limits<double>::infinity();  ///< |â̇_i| ≤ this [kg m²/s]; inf: the paper
  bool clip_to_region = false;    ///< â_i clipped into [η_min,i, η_max,i] after each update; false: the paper
  explicit InnerParams(int n = N)
      : kp(VecN<N>::Constant(n, 25.0)), kd(VecN<N>::Constant(n, 10.0)), ki(VecN<N>::Constant(n, 10.0)),
        integral_limit((Vec8() << 1, 1, 1, 1, 0.06, 0.06, 0.06, 0.06).finished()),
        L(VecN<N>::Constant(n, 0.1)), Lambda(VecN<N>::Constant(n, 10.0)) {}
};

/// Diagnostics of the last step (the log's diag_* fields). TIDFL/TPID fill cond_M only.
template <int N>
struct InnerDiagnostics {
  double cond_M = 0, cond_MD = 0, beta_min = 0, beta_max = 0;
  VecN<N> a_hat;        ///< â before this step's update
  VecNb<N> projected;   ///< p_i = 0 of eq. 26 (the projection acted)
  bool bounds_valid = false;
  bool md_indefinite = false;  ///< some σ_i + â_i ≤ 0 (or NaN): M + D̄ not positive definite; cond_MD = +inf
  explicit InnerDiagnostics(int n = N) : a_hat(VecN<N>::Zero(n)), projected(VecNb<N>::Constant(n, false)) {}
};

/// One inner loop (TIDFL, TPID or TAC) with its state (integral, â) held inside; every buffer
/// sized at construction, so step() neither allocates nor throws.
template <int N>
class InnerLoop {
 public:
  /// Throws std::invalid_argument for inconsistent sizes or a non-positive Ts.
  InnerLoop(const InnerParams<N>& params, const VecN<N>& a_hat0);

  /// τ for this step (eq. 20, 23 or 24, plus the null-space term) into `tau`; updates the
  /// integral and (TAC) â. Returns false, with τ = NaN and nothing updated, if dq, x_c, ẋ_c,
  /// ẍ_c or ς^c is not finite (terms are the caller's to check: x is checked by ClosedLoop).
  bool step(const VecN<N>& dq, const Terms<N>& terms, const Vec8& x_c, const Vec8& x_c_dot, const Vec8& x_c_ddot,
            const Vec6& wrench_c, VecN<N>& tau);

  const InnerDiagnostics<N>& diagnostics() const { return diag_; }
  InnerParams<N>& params() { return p_; }  ///< e.g. params().fig3 may change between steps
  const InnerParams<N>& params() const { return p_; }
  Vec8& integral() { return integral_; }   ///< ∫ vec8 x̃ dt (saturated)
  VecN<N>& a_hat() { return a_hat_; }      ///< TAC's estimate â
  int n() const { return n_; }
  /// clear the integral, â := a_hat0
  void reset(const VecN<N>& a_hat0) { integral_.setZero(); a_hat_ = a_hat0; }

 private:
  void task_acceleration(const VecN<N>& dq, const Terms<N>& t, const Vec8& x_c, const Vec8& x_c_dot,
                         const Vec8& x_c_ddot, bool transpose);
  void tac_law(const VecN<N>& dq, const Terms<N>& t, const Vec8& x_c_dot, const Vec8& x_c_ddot, VecN<N>& tau);

  int n_;
  InnerParams<N> p_;
  InnerDiagnostics<N> diag_;
  Vec8 integral_ = Vec8::Zero();
  VecN<N> a_hat_;
  // workspace
  PosePinv<N> pinv_;
  Eigen::SelfAdjointEigenSolver<EigMat<N>> eig_;
  MatN8<N> Jp_;
  MatN<N> U_;
  Vec8 x_err_, x_err_dot_, a_x_, v8_;
  VecN<N> j1_, j2_, j3_, combined_, dq_r_, ddq_r_, sigma_, proj_, us_, nu_, cond_term_;
};

extern template class InnerLoop<7>;
extern template class InnerLoop<Eigen::Dynamic>;

}  // namespace dqa

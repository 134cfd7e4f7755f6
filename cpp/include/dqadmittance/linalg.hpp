#pragma once
// Dense helpers of the control laws: the pseudoinverse of the 8×N pose Jacobian (Moore–Penrose,
// or damped least squares near a singularity) and cond(M) of a symmetric positive definite M.
// Python reference: dqadmittance.controllers.base (pinv, dls_pinv, dls_damping, condition_number).
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "dqadmittance/types.hpp"

namespace dqa {

template <int N>
using MatN8 = Eigen::Matrix<double, N, 8>;

/// Rank of the pose Jacobian of a unit dual quaternion (8 coefficients, 6 degrees of freedom):
/// σ_min of the damping is the min(6, n)-th singular value (controllers.base.TASK_RANK).
constexpr int kTaskRank = 6;

/// How J⁺ is formed (controllers.base.InnerController: pinv, dls_epsilon, dls_lambda_max).
struct PinvOptions {
  double rcond = 1e-10;        ///< singular values below rcond·σ₁ are dropped (np.linalg.pinv's rcond)
  double dls_epsilon = 0.0;    ///< ε: damping where σ_min < ε; 0 is the paper's (undamped) inverse
  double dls_lambda_max = 0.0; ///< λ_max of the damping
};

/// λ² of the damped inverse (Nakamura & Hanafusa 1986, Chiaverini 1997): 0 for σ_min ≥ ε,
/// (1 − (σ_min/ε)²) λ_max² below (controllers.base.dls_damping).
inline double dls_damping(double sigma_min, double epsilon, double lambda_max) {
  if (!(sigma_min < epsilon)) return 0.0;
  const double r = sigma_min / epsilon;
  return (1.0 - r * r) * (lambda_max * lambda_max);
}

/// Pseudoinverse (N×8) of the pose Jacobian J (8×N) by one SVD (Eigen's JacobiSVD, sized at
/// construction): Σ_k g(σ_k) v_k u_kᵀ over σ_k > rcond·σ₁, g(σ) = 1/σ (Moore–Penrose) while
/// σ_min ≥ ε, else σ/(σ² + λ²) with λ² = dls_damping(σ_min, ε, λ_max).
/// No allocation in compute() (all of it preallocated, also for N = Eigen::Dynamic).
template <int N>
class PosePinv {
 public:
  explicit PosePinv(int n = N);
  /// J⁺ into `out` (N×8); returns λ² (0: undamped).
  double compute(const Mat8N<N>& J, const PinvOptions& opt, MatN8<N>& out);

 private:
  static constexpr int kOptions = (N == Eigen::Dynamic) ? (Eigen::ComputeThinU | Eigen::ComputeThinV)
                                                        : (Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::JacobiSVD<Mat8N<N>> svd_;
};

/// cond(M) = λ_max/λ_min of a symmetric positive definite M by its eigenvalues
/// (controllers.base.condition_number); `solver` is preallocated by the caller.
template <typename Matrix, typename Solver>
double cond_spd(const Matrix& M, Solver& solver) {
  solver.compute(M, Eigen::EigenvaluesOnly);
  const auto& s = solver.eigenvalues();
  return s(s.size() - 1) / s(0);
}

extern template class PosePinv<7>;
extern template class PosePinv<Eigen::Dynamic>;

}  // namespace dqa

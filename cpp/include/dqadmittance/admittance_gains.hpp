#pragma once
// The admittance's discretisation from its gains, for C++ callers (a ros2_control plugin, a
// libfranka/FRI callback) that have no Python to compute it. Python reference:
// dqadmittance.admittance.Admittance.__init__ (SciPy's expm); the same construction here with
// Eigen's matrix exponential (unsupported/MatrixFunctions: scaling and squaring with a Padé
// approximant, as SciPy's), equal to it to round-off (tested).
#include <Eigen/Core>

#include "dqadmittance/admittance.hpp"

namespace dqa {

/// The matrices dqa::Admittance is built from, for the impedance of eq. 11
/// M_d ÿ + B_d ẏ + K_d y = −Γ with y = 2 log(x_c* x_d) [rotation; translation] (6 each):
///   a = [[0, I], [−M_d⁻¹K_d, −M_d⁻¹B_d]] (12×12), b = [0; −M_d⁻¹] (12×6),
///   exp([[a, b], [0, 0]] Ts) = [[A_d, B_d], [0, I]] (exact zero-order hold over Ts [s]).
struct AdmittanceMatrices {
  Eigen::Matrix<double, 12, 12> ad;
  Eigen::Matrix<double, 12, 6> bd;
  Eigen::Matrix<double, 6, 12> a_low;  ///< the lower half of a
  Eigen::Matrix<double, 6, 6> m_inv;   ///< M_d⁻¹
};

/// A_d, B_d, a_low and M_d⁻¹ from M_d [kg, kg m²], B_d [N s/m, N m s/rad], K_d [N/m, N m/rad]
/// (6×6 each, order [rotation; translation], as the Python gains) and Ts [s].
/// Throws std::invalid_argument if Ts is not positive and finite, M_d is not invertible, or
/// the result is not finite (set-up only: never called in a step).
AdmittanceMatrices admittance_matrices(const Eigen::Matrix<double, 6, 6>& M_d, const Eigen::Matrix<double, 6, 6>& B_d,
                                       const Eigen::Matrix<double, 6, 6>& K_d, double Ts);

/// dqa::Admittance built from those matrices (state [y; ẏ] = 0, x_c = 1: call reset()).
Admittance make_admittance(const Eigen::Matrix<double, 6, 6>& M_d, const Eigen::Matrix<double, 6, 6>& B_d,
                           const Eigen::Matrix<double, 6, 6>& K_d, double Ts);

}  // namespace dqa

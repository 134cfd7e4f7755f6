// Binding of the admittance's discretisation from its gains (admittance_gains.hpp), for the
// test against the Python Admittance (SciPy's expm).
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/tuple.h>

#include <stdexcept>

#include "dqadmittance/admittance_gains.hpp"
#include "expose.hpp"

namespace nb = nanobind;

namespace dqa::py {
void expose_gains(nb::module_& m) {
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  m.def(
      "admittance_matrices",
      [](const Mat6& M_d, const Mat6& B_d, const Mat6& K_d, double Ts) {
        try {
          const AdmittanceMatrices r = admittance_matrices(M_d, B_d, K_d, Ts);
          return nb::make_tuple(Eigen::MatrixXd(r.ad), Eigen::MatrixXd(r.bd), Eigen::MatrixXd(r.a_low),
                                Eigen::MatrixXd(r.m_inv));
        } catch (const std::invalid_argument& e) {
          throw nb::value_error(e.what());
        }
      },
      nb::arg("M_d"), nb::arg("B_d"), nb::arg("K_d"), nb::arg("Ts"),
      "(A_d 12×12, B_d 12×6, a_low 6×12, M_d⁻¹ 6×6) of the admittance with gains M_d, B_d, K_d (6×6) at Ts [s]: "
      "dqa::admittance_matrices, the C++ callers' discretisation (Eigen's matrix exponential)");
}
}  // namespace dqa::py

// Bindings of the momentum observer (observer.hpp) as dqadmittance._core.observer, for
// dqadmittance.sim.momentum_observer (backend="compiled"). The Eigen::Dynamic instantiation
// (any n). Arrays are float64 (M, C, J 2-D); results are new NumPy arrays.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>

#include <string>

#include "dqadmittance/observer.hpp"
#include "expose.hpp"

namespace nb = nanobind;

namespace dqa::py {
namespace {
using Obs = MomentumObserver<Eigen::Dynamic>;
}

void expose_observer(nb::module_& root) {
  nb::module_ m = root.def_submodule("observer", "the generalized-momentum observer of the external torque (observer.hpp)");
  nb::class_<Obs>(m, "MomentumObserver", "Generalized-momentum observer and its DLS wrench (observer.hpp).")
      .def(
          "__init__",
          [](Obs* self, int n, double Ts, double gain, const Eigen::VectorXd& fv, const Eigen::VectorXd& fc, double vc,
             double eps, double lam, double rcond, bool midpoint) {
            ObserverParams p;
            p.Ts = Ts;
            p.gain = gain;
            p.friction_viscous = fv;
            p.friction_coulomb = fc;
            p.friction_velocity = vc;
            p.dls_epsilon = eps;
            p.dls_lambda_max = lam;
            p.rcond = rcond;
            p.midpoint = midpoint;
            try {
              new (self) Obs(n, p);
            } catch (const std::invalid_argument& e) {
              throw nb::value_error(e.what());
            }
          },
          nb::arg("n"), nb::arg("Ts"), nb::arg("gain"), nb::arg("friction_viscous"), nb::arg("friction_coulomb"),
          nb::arg("friction_velocity"), nb::arg("dls_epsilon"), nb::arg("dls_lambda_max"), nb::arg("rcond") = 1e-10, nb::arg("midpoint") = false)
      .def("reset", &Obs::reset)
      .def(
          "update",
          [](Obs& o, const Eigen::VectorXd& dq, const Eigen::VectorXd& tau, const Eigen::MatrixXd& M,
             const Eigen::MatrixXd& C, const Eigen::VectorXd& g) {
            const int n = o.n();
            if (dq.size() != n || tau.size() != n || g.size() != n || M.rows() != n || M.cols() != n || C.rows() != n ||
                C.cols() != n)
              throw nb::value_error(("update: dq, tau, g need " + std::to_string(n) + " values, M and C " +
                                     std::to_string(n) + "x" + std::to_string(n)).c_str());
            return static_cast<int>(o.update(dq, tau, M, C, g));
          },
          nb::arg("dq"), nb::arg("tau"), nb::arg("M"), nb::arg("C"), nb::arg("g"),
          "One sample; returns the Status (0 ok, 2 a non-finite dq or tau: nothing updated).")
      .def(
          "wrench",
          [](Obs& o, const Eigen::MatrixXd& J) {
            if (J.rows() != 6 || J.cols() != o.n())
              throw nb::value_error(("wrench: J must be 6x" + std::to_string(o.n())).c_str());
            Mat6N<Eigen::Dynamic> Jm = J;
            Vec6 w;
            const double lam2 = o.wrench(Jm, w);
            return nb::make_tuple(Eigen::VectorXd(w), lam2);
          },
          nb::arg("J"), "([f; m] (6,), lambda^2) from r through the DLS inverse of J^T.")
      .def("take_bias", &Obs::take_bias)
      .def("clear_bias", &Obs::clear_bias)
      .def_prop_ro("n", &Obs::n)
      .def_prop_ro("discrete_gain", &Obs::discrete_gain)
      .def_prop_ro("started", &Obs::started)
      .def_prop_ro("r", [](const Obs& o) { return Eigen::VectorXd(o.r()); })
      .def_prop_ro("r_raw", [](const Obs& o) { return Eigen::VectorXd(o.r_raw()); })
      .def_prop_ro("bias", [](const Obs& o) { return Eigen::VectorXd(o.bias()); })
      .def_prop_ro("integral", [](const Obs& o) { return Eigen::VectorXd(o.integral()); })
      .def_prop_ro("p0", [](const Obs& o) { return Eigen::VectorXd(o.p0()); });
}

}  // namespace dqa::py

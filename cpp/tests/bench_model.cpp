// Benchmark of dqa::RobotModel<N>::terms() against the Pinocchio primitives it is made of (the
// rows of the floor measured before the core was written), on the same model and states in one run.
//
// Usage: bench_model [SPEC_FILE [CALLS [ROUNDS]]]  (spec: dqadmittance.robots.core_model.
// write_spec; default a synthetic 7-joint arm). Random states q, q̇ uniform in ±2.5; every call
// timed (steady_clock); ROUNDS interleaved rounds; medians and p99 over all calls [µs].
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include "dqadmittance/model.hpp"
#include "spec_io.hpp"

namespace {
volatile double sink = 0.0;
using Clock = std::chrono::steady_clock;
}  // namespace

int main(int argc, char** argv) {
  const dqa::ModelSpec spec = argc > 1 ? dqa::testing::read_spec(argv[1]) : dqa::testing::synthetic_spec();
  const int calls = argc > 2 ? std::atoi(argv[2]) : 20000;
  const int rounds = argc > 3 ? std::atoi(argv[3]) : 5;
  const int n = static_cast<int>(spec.joints.size());
  if (n != 7) {
    std::fprintf(stderr, "bench_model: a 7-joint spec is needed\n");
    return 2;
  }
  dqa::RobotModel<7> model7(spec);
  dqa::RobotModel<Eigen::Dynamic> modelX(spec);
  dqa::Terms<7> t7;
  dqa::Terms<Eigen::Dynamic> tX(n);
  const pinocchio::Model& pm = model7.pinocchio_model();
  pinocchio::Data pd(pm);
  const auto fid = model7.frame_id();
  Eigen::Matrix<double, 6, Eigen::Dynamic> Jw = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, n), dJw = Jw;

  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-2.5, 2.5);
  std::vector<Eigen::VectorXd> qs(calls, Eigen::VectorXd(n)), dqs(calls, Eigen::VectorXd(n));
  std::vector<dqa::VecN<7>> qs7(calls), dqs7(calls);
  for (int k = 0; k < calls; ++k)
    for (int i = 0; i < n; ++i) {
      qs7[k][i] = qs[k][i] = u(rng);
      dqs7[k][i] = dqs[k][i] = u(rng);
    }
  using RefV = Eigen::Ref<const Eigen::VectorXd>;

  struct Row {
    std::string name;
    std::function<void(int)> fn;
    std::vector<double> us;
  };
  std::vector<Row> rows;
  auto add = [&rows](std::string name, std::function<void(int)> fn) {
    rows.push_back(Row{std::move(name), std::move(fn), {}});
  };
  add("RobotModel<7>::terms (x, J, J̇, M, C, g)", [&](int k) {
                    model7.terms(qs7[k], dqs7[k], t7);
                    sink = sink + t7.C(6, 0);
                  });
  add("RobotModel<Dynamic>::terms", [&](int k) {
                    modelX.terms(qs[k], dqs[k], tX);
                    sink = sink + tX.C(6, 0);
                  });
  add("RobotModel<7>::kinematics (x, J, J̇)", [&](int k) {
                    model7.kinematics(qs7[k], dqs7[k], t7.x, t7.J, t7.J_dot);
                    sink = sink + t7.J_dot(7, 0);
                  });
  add("  joint Jacobians time variation + frame J, J̇ (WORLD)", [&](int k) {
                    const RefV q(qs[k]), v(dqs[k]);
                    pinocchio::computeJointJacobiansTimeVariation(pm, pd, q, v);
                    pinocchio::updateFramePlacement(pm, pd, fid);
                    Jw.setZero();
                    pinocchio::getFrameJacobian(pm, pd, fid, pinocchio::WORLD, Jw);
                    dJw.setZero();
                    pinocchio::getFrameJacobianTimeVariation(pm, pd, fid, pinocchio::WORLD, dJw);
                    sink = sink + dJw(0, 0);
                  });
  add("  crba (upper triangle)", [&](int k) {
                    pinocchio::crba(pm, pd, RefV(qs[k]), pinocchio::Convention::LOCAL);
                    sink = sink + pd.M(0, 6);
                  });
  add("  computeCoriolisMatrix", [&](int k) {
                    pinocchio::computeCoriolisMatrix(pm, pd, RefV(qs[k]), RefV(dqs[k]));
                    sink = sink + pd.C(6, 0);
                  });
  add("  computeGeneralizedGravity", [&](int k) {
                    pinocchio::computeGeneralizedGravity(pm, pd, RefV(qs[k]));
                    sink = sink + pd.g(1);
                  });
  add("computeAllTerms (the floor's first row; M, nle, J, ... no C)", [&](int k) {
                    pinocchio::computeAllTerms(pm, pd, RefV(qs[k]), RefV(dqs[k]));
                    sink = sink + pd.M(0, 6);
                  });

  for (Row& r : rows) {  // warm-up
    for (int k = 0; k < std::min(calls, 500); ++k) r.fn(k);
    r.us.reserve(static_cast<size_t>(calls) * rounds);
  }
  for (int round = 0; round < rounds; ++round)
    for (Row& r : rows)
      for (int k = 0; k < calls; ++k) {
        const auto t0 = Clock::now();
        r.fn(k);
        const auto t1 = Clock::now();
        r.us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      }
  auto quantile = [](std::vector<double> v, double p) {
    const size_t i = static_cast<size_t>(p * (v.size() - 1));
    std::nth_element(v.begin(), v.begin() + i, v.end());
    return v[i];
  };
  std::printf("%d calls x %d rounds, per call [us]: median [p99]\n", calls, rounds);
  double med[16];
  for (size_t i = 0; i < rows.size(); ++i) {
    med[i] = quantile(rows[i].us, 0.5);
    std::printf("%-62s %7.3f [%7.3f]\n", rows[i].name.c_str(), med[i], quantile(rows[i].us, 0.99));
  }
  const double parts = med[3] + med[4] + med[5] + med[6];
  std::printf("sum of the Pinocchio parts (J + crba + Coriolis + gravity): %.3f us; terms<7> / sum = %.2f\n", parts,
              med[0] / parts);
  std::printf("DQ maps + symmetrisation + copies (terms<7> - sum of parts): %.3f us; kinematics - Jacobian part: %.3f us\n",
              med[0] - parts, med[2] - med[3]);
  std::printf("terms<7> / computeAllTerms = %.2f; terms<Dynamic> / terms<7> = %.2f\n", med[0] / med[7], med[1] / med[0]);
  return sink == 12345.678 ? 1 : 0;
}

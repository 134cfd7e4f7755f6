// The physical floor of one control step and the core's fused step, in one run on the same
// model and states (issue 12: the rows of the floor measured before the core was written).
//
// Usage: bench_floor SPEC_FILE INPUTS_FILE [ROUNDS]
//   SPEC_FILE:   the robot, dqadmittance.robots.core_model.write_spec (7 joints).
//   INPUTS_FILE: raw float64, written by benchmarks/bench_floor.py:
//     admittance: A_d (144), B_d (72), a_low (72), M_d⁻¹ (36), all column-major; [y; ẏ](0) (12),
//                 x_c(0) (8), sign (1); τ_max (7);
//     TAC:        Ts, kp (7), kd (7), ki (7), integral_limit (8), rcond, dls_epsilon,
//                 dls_lambda_max, null_space_damping, alpha, L (7), Lambda (7), fig3 (0/1);
//     then S steps of (q 7, q̇ 7, q_true 7, wrench 6, x_d 8) recorded along a TAC trial.
// Rows (every call timed with steady_clock, ROUNDS interleaved rounds; median and p99 [µs]):
//   the primitives: computeAllTerms; joint Jacobians' time variation + frame J, J̇ (WORLD);
//   computeCoriolisMatrix; the DQ pose, pose Jacobian and its derivative (RobotModel::kinematics
//   minus its Pinocchio part is not separable, so the DQ row is kinematics() − the J̇ row);
//   JacobiSVD of the 8×7 pose Jacobian (fixed size, full U/V); SelfAdjointEigenSolver 7×7;
//   the admittance step alone (dqa::Admittance::step).
//   floor = sum of their medians (the inner law's own arithmetic, ~0.3 µs in the earlier floor, is not
//   in it: the ratio below is conservative).
//   fused step: RobotModel<7>::terms + ClosedLoop<7>::step (TAC), the core's whole control step.
// Output: one line per row "name median p99", then "floor", "fused", "ratio".
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include "../tests/spec_io.hpp"
#include "dqadmittance/closed_loop.hpp"
#include "dqadmittance/model.hpp"

using namespace dqa;
using Clock = std::chrono::steady_clock;

namespace {
volatile double sink = 0.0;

struct Row {
  std::string name;
  std::vector<double> us;
};

double quantile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size() - 1) + 0.5));
  return v[i];
}

std::vector<double> read_raw(const char* path) {
  std::ifstream g(path, std::ios::binary | std::ios::ate);
  if (!g) {
    std::fprintf(stderr, "bench_floor: cannot open %s\n", path);
    std::exit(2);
  }
  const size_t bytes = static_cast<size_t>(g.tellg());
  g.seekg(0);
  std::vector<double> out(bytes / sizeof(double));
  g.read(reinterpret_cast<char*>(out.data()), static_cast<std::streamsize>(bytes));
  return out;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: bench_floor SPEC_FILE INPUTS_FILE [ROUNDS]\n");
    return 2;
  }
  const ModelSpec spec = dqa::testing::read_spec(argv[1]);
  if (spec.joints.size() != 7) {
    std::fprintf(stderr, "bench_floor: a 7-joint spec is needed\n");
    return 2;
  }
  const int rounds = argc > 3 ? std::atoi(argv[3]) : 5;
  const std::vector<double> raw = read_raw(argv[2]);
  const double* d = raw.data();
  auto take = [&](int k) { const double* p = d; d += k; return p; };
  using Mat12 = Eigen::Matrix<double, 12, 12>;
  using Mat12x6 = Eigen::Matrix<double, 12, 6>;
  using Mat6x12 = Eigen::Matrix<double, 6, 12>;
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  using Vec12 = Eigen::Matrix<double, 12, 1>;
  const Mat12 ad = Eigen::Map<const Mat12>(take(144));
  const Mat12x6 bd = Eigen::Map<const Mat12x6>(take(72));
  const Mat6x12 al = Eigen::Map<const Mat6x12>(take(72));
  const Mat6 mi = Eigen::Map<const Mat6>(take(36));
  const Vec12 y0 = Eigen::Map<const Vec12>(take(12));
  const Vec8 xc0 = Eigen::Map<const Vec8>(take(8));
  const double sign = *take(1);
  const VecN<7> tau_max = Eigen::Map<const VecN<7>>(take(7));
  InnerParams<7> p;
  p.kind = InnerKind::Tac;
  p.Ts = *take(1);
  p.kp = Eigen::Map<const VecN<7>>(take(7));
  p.kd = Eigen::Map<const VecN<7>>(take(7));
  p.ki = Eigen::Map<const VecN<7>>(take(7));
  p.integral_limit = Eigen::Map<const Vec8>(take(8));
  p.pinv.rcond = *take(1);
  p.pinv.dls_epsilon = *take(1);
  p.pinv.dls_lambda_max = *take(1);
  p.null_space_damping = *take(1);
  p.alpha = *take(1);
  p.L = Eigen::Map<const VecN<7>>(take(7));
  p.Lambda = Eigen::Map<const VecN<7>>(take(7));
  p.fig3 = *take(1) != 0.0;
  const int per = 7 * 3 + 6 + 8;
  const long S = static_cast<long>((raw.data() + raw.size() - d) / per);
  if (S < 10) {
    std::fprintf(stderr, "bench_floor: too few recorded steps (%ld)\n", S);
    return 2;
  }
  std::vector<VecN<7>> Q(S), DQ(S), QT(S);
  std::vector<Vec6> W(S);
  std::vector<Vec8> XD(S);
  for (long s = 0; s < S; ++s) {
    Q[s] = Eigen::Map<const VecN<7>>(take(7));
    DQ[s] = Eigen::Map<const VecN<7>>(take(7));
    QT[s] = Eigen::Map<const VecN<7>>(take(7));
    W[s] = Eigen::Map<const Vec6>(take(6));
    XD[s] = Eigen::Map<const Vec8>(take(8));
  }

  RobotModel<7> model(spec);
  const pinocchio::Model& pm = model.pinocchio_model();
  pinocchio::Data data(pm);
  const auto fid = static_cast<pinocchio::FrameIndex>(model.frame_id());
  Eigen::Matrix<double, 6, 7> Jw, dJw;
  Terms<7> terms;
  // the pose Jacobians along the trajectory (for the SVD row) and M (for the eigen row)
  std::vector<Mat8N<7>> JS(S);
  std::vector<MatN<7>> MS(S);
  for (long s = 0; s < S; ++s) {
    model.terms(Q[s], DQ[s], terms);
    JS[s] = terms.J;
    MS[s] = terms.M;
  }
  Eigen::JacobiSVD<Mat8N<7>> svd;
  Eigen::SelfAdjointEigenSolver<MatN<7>> eig;
  Vec8 x;
  Mat8N<7> J, Jd;

  Admittance adm(ad, bd, al, mi);
  adm.reset(y0, xc0, sign);
  Admittance adm_only(ad, bd, al, mi);
  adm_only.reset(y0, xc0, sign);
  InnerLoop<7> inner(p, VecN<7>::Zero());
  ClosedLoop<7> loop(adm, inner, tau_max);
  VecN<7> tau;
  bool clipped = false;
  std::vector<double> row(static_cast<size_t>(loop.width()));
  const Vec8 zero8 = Vec8::Zero();

  std::vector<Row> rows = {{"computeAllTerms", {}},  {"jdot_and_frame_jacobians", {}}, {"coriolis", {}},
                           {"dq_maps", {}},          {"jacobi_svd_8x7", {}},          {"eigensolver_7x7", {}},
                           {"admittance_step", {}},  {"kinematics", {}},              {"fused_step", {}}};
  for (Row& r : rows) r.us.reserve(static_cast<size_t>(S * rounds));
  auto timed = [](std::vector<double>& out, const std::function<void()>& f) {
    const auto t0 = Clock::now();
    f();
    out.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
  };
  for (int r = 0; r < rounds; ++r) {
    for (long s = 0; s < S; ++s) {
      const auto& q = Q[s];
      const auto& dq = DQ[s];
      timed(rows[0].us, [&] { pinocchio::computeAllTerms(pm, data, q, dq); sink = sink + data.M(0, 0); });
      timed(rows[1].us, [&] {
        pinocchio::computeJointJacobiansTimeVariation(pm, data, q, dq);
        pinocchio::updateFramePlacement(pm, data, fid);
        Jw.setZero();
        dJw.setZero();
        pinocchio::getFrameJacobian(pm, data, fid, pinocchio::WORLD, Jw);
        pinocchio::getFrameJacobianTimeVariation(pm, data, fid, pinocchio::WORLD, dJw);
        sink = sink + dJw(0, 0);
      });
      timed(rows[2].us, [&] { pinocchio::computeCoriolisMatrix(pm, data, q, dq); sink = sink + data.C(0, 0); });
      timed(rows[7].us, [&] { model.kinematics(q, dq, x, J, Jd); sink = sink + Jd(0, 0); });
      timed(rows[4].us, [&] { svd.compute(JS[s], Eigen::ComputeFullU | Eigen::ComputeFullV); sink = sink + svd.singularValues()(0); });
      timed(rows[5].us, [&] { eig.compute(MS[s]); sink = sink + eig.eigenvalues()(0); });
      timed(rows[6].us, [&] {
        adm_only.step(XD[s], zero8, zero8, x.head<4>(), W[s]);
        sink = sink + adm_only.wrench_c()(0);
      });
      timed(rows[8].us, [&] {
        model.terms(q, dq, terms);
        loop.step(q, dq, QT[s], W[s], XD[s], zero8, zero8, terms, tau, clipped, row.data());
        sink = sink + tau(0);
      });
    }
  }
  // the DQ maps: kinematics() minus its Pinocchio part (the J̇ row), per call
  rows[3].us.resize(rows[7].us.size());
  for (size_t i = 0; i < rows[7].us.size(); ++i) rows[3].us[i] = rows[7].us[i] - rows[1].us[i];
  double floor_sum = 0.0;
  for (int i = 0; i < 7; ++i) {
    const double med = quantile(rows[i].us, 0.5);
    floor_sum += med;
    std::printf("%s %.3f %.3f\n", rows[i].name.c_str(), med, quantile(rows[i].us, 0.99));
  }
  const double fused = quantile(rows[8].us, 0.5);
  std::printf("kinematics %.3f %.3f\n", quantile(rows[7].us, 0.5), quantile(rows[7].us, 0.99));
  std::printf("floor %.3f\n", floor_sum);
  std::printf("fused_step %.3f %.3f\n", fused, quantile(rows[8].us, 0.99));
  std::printf("ratio %.3f\n", fused / floor_sum);
  std::printf("steps %ld rounds %d checksum %.6g\n", S, rounds, static_cast<double>(sink));
  return 0;
}

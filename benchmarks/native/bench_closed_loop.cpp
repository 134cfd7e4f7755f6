// ClosedLoop<7>::step alone (no Python), on recorded inputs: per-step median and p99 [µs].
// Input: a raw float64 file of S steps × (q 7, dq 7, q_true 7, wrench 6, x 8, J 56 col-major,
// J_dot 56, M 49, C 49, g 7, x_d 8) written by benchmarks/bench_core_step.py, plus the
// admittance matrices (ad 144, bd 72, a_low 72, m_inv 36, all col-major) and the TAC/inner
// parameters as in that script. Build (from the worktree, after make core-dev):
//   g++ -O3 -std=c++17 -DEIGEN_MPL2_ONLY -Icpp/include -I<site>/cmeel.prefix/include/eigen3 \
//       benchmarks/native/bench_closed_loop.cpp build/dev/libdqa_core.a -o build/dev/bench_closed_loop
// Run: build/dev/bench_closed_loop inputs.bin kind   (kind 0 TIDFL, 1 TPID, 2 TAC)
#include <algorithm>
#include <cstdlib>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <vector>

#include "dqadmittance/closed_loop.hpp"

using namespace dqa;

int main(int argc, char** argv) {
  if (argc < 3) return 2;
  std::vector<double> data;
  {
    std::ifstream g(argv[1], std::ios::binary | std::ios::ate);
    const size_t bytes = static_cast<size_t>(g.tellg());
    g.seekg(0);
    data.resize(bytes / sizeof(double));
    g.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(bytes));
  }
  const int kind = std::atoi(argv[2]);
  const double* d = data.data();
  Mat12 ad = Eigen::Map<const Mat12>(d); d += 144;
  Mat12x6 bd = Eigen::Map<const Mat12x6>(d); d += 72;
  Mat6x12 al = Eigen::Map<const Mat6x12>(d); d += 72;
  Mat6 mi = Eigen::Map<const Mat6>(d); d += 36;
  Vec12 y0 = Eigen::Map<const Vec12>(d); d += 12;
  Vec8 xc0 = Eigen::Map<const Vec8>(d); d += 8;
  VecN<7> tau_max = Eigen::Map<const VecN<7>>(d); d += 7;
  const int per = 7 * 3 + 6 + 8 + 56 * 2 + 49 * 2 + 7 + 8;
  const long S = static_cast<long>((data.data() + data.size() - d) / per);
  Admittance adm(ad, bd, al, mi);
  adm.reset(y0, xc0, 1.0);
  InnerParams<7> ip;
  ip.kind = static_cast<InnerKind>(kind);
  VecN<7> a0;
  a0 << 0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02;
  InnerLoop<7> inner(ip, a0);
  ClosedLoop<7> loop(adm, inner, tau_max);
  std::vector<std::int64_t> counts(7, 0);
  loop.set_saturation_counts(counts.data());
  std::vector<double> row(loop.width());
  Terms<7> t;
  VecN<7> q, dq, qt, tau;
  Vec6 w;
  Vec8 xd, zero = Vec8::Zero();
  bool clipped;
  std::vector<double> us;
  for (int round = 0; round < 3; ++round) {
    adm.reset(y0, xc0, 1.0);
    inner.reset(a0);
    const double* s = d;
    for (long k = 0; k < S; ++k, s += per) {
      const double* c = s;
      q = Eigen::Map<const VecN<7>>(c); c += 7;
      dq = Eigen::Map<const VecN<7>>(c); c += 7;
      qt = Eigen::Map<const VecN<7>>(c); c += 7;
      w = Eigen::Map<const Vec6>(c); c += 6;
      t.x = Eigen::Map<const Vec8>(c); c += 8;
      t.J = Eigen::Map<const Mat8N<7>>(c); c += 56;
      t.J_dot = Eigen::Map<const Mat8N<7>>(c); c += 56;
      t.M = Eigen::Map<const MatN<7>>(c); c += 49;
      t.C = Eigen::Map<const MatN<7>>(c); c += 49;
      t.g = Eigen::Map<const VecN<7>>(c); c += 7;
      xd = Eigen::Map<const Vec8>(c);
      const auto t0 = std::chrono::steady_clock::now();
      loop.step(q, dq, qt, w, xd, zero, zero, t, tau, clipped, row.data());
      const auto t1 = std::chrono::steady_clock::now();
      if (round > 0) us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
  }
  std::sort(us.begin(), us.end());
  std::printf("C++ ClosedLoop<7>::step kind %d: median %.2f us, p99 %.2f us over %zu steps\n", kind, us[us.size() / 2],
              us[us.size() * 99 / 100], us.size());
  return 0;
}

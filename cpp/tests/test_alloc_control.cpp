// Heap allocations inside ClosedLoop<N>::step: zero across 10,000 steps of each inner loop
// (TIDFL, TPID, TAC; paper pinv and DLS, with null-space damping), for N = 7 and N = Dynamic.
// malloc/calloc/realloc/free and operator new/delete are interposed and counted while
// `counting` is on; a canary allocation inside a counted region must be seen (so the counter is
// shown to work). Exit status 0 on success. Run by tests/compiled/test_native.py.
#include <dlfcn.h>
#include <malloc.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <vector>

#include "dqadmittance/closed_loop.hpp"

#include "alloc_counter.hpp"

namespace {
auto& counting = dqa::testing::alloc_counting;
auto& allocations = dqa::testing::alloc_count;
}  // namespace

namespace {

using namespace dqa;
constexpr int kSteps = 10000;
constexpr int n7 = 7;

/// Synthetic model terms along a smooth joint trajectory: x a unit DQ, J = A (8×6) G(q) (6×7,
/// rank 6, near-singular at times), J̇, M SPD with cond > 1.5, C, g.
template <int N>
void fill_terms(double t, const VecN<N>& q, Terms<N>& T) {
  const int n = static_cast<int>(q.size());
  const double h = 0.2 * std::sin(0.7 * t), c = std::cos(h), s = std::sin(h);
  T.x << c, s * 0.6, s * 0.0, s * 0.8, -0.1 * s, 0.05 * c, 0.2 * c, 0.1 * s;  // P·D = 0 not needed here
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < 8; ++i) {
      const double a = std::sin(1.0 + i + 2.0 * j + q(j)), b = std::cos(0.3 * i * j + q((j + 1) % n));
      T.J(i, j) = (i < 6 ? 1.0 : 0.3) * (a + (j == n - 1 ? 0.02 * std::sin(t) : 0.0) * b);
      T.J_dot(i, j) = 0.1 * b;
    }
  T.J.row(6) = T.J.row(0) + T.J.row(1);  // rank 6
  T.J.row(7) = T.J.row(2) - T.J.row(3);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      T.M(i, j) = 0.05 * std::cos(q(i) - q(j)) / (1.0 + i + j);
      T.C(i, j) = 0.01 * std::sin(q(i) + 2.0 * q(j));
    }
    T.M(i, i) += 2.0 / (1.0 + i);
    T.g(i) = 10.0 * std::sin(q(i));
  }
}

template <int N>
long run(InnerKind kind, bool dls, int n, long& steps_ok) {
  Mat12 ad = Mat12::Identity() * 0.99;
  ad.block<6, 6>(0, 6) = Mat6::Identity() * 0.004;
  Mat12x6 bd = Mat12x6::Zero();
  bd.block<6, 6>(6, 0) = -Mat6::Identity() * 0.003;
  Mat6x12 a_low = Mat6x12::Zero();
  a_low.block<6, 6>(0, 0) = -Mat6::Identity() * 66.7;
  a_low.block<6, 6>(0, 6) = -Mat6::Identity() * 200.0;
  Admittance adm(ad, bd, a_low, Mat6::Identity() / 1.5);
  InnerParams<N> p(n);
  p.kind = kind;
  if (dls) {
    p.pinv.dls_epsilon = 0.5;  // damping active on part of the path
    p.pinv.dls_lambda_max = 0.3;
  }
  p.null_space_damping = 1.0;
  VecN<N> a0 = VecN<N>::Constant(n, 0.05);
  InnerLoop<N> inner(p, a0);
  ClosedLoop<N> loop(adm, inner, VecN<N>::Constant(n, 30.0));
  std::vector<std::int64_t> counts(n, 0);
  loop.set_saturation_counts(counts.data());
  Vec12 y0 = Vec12::Zero();
  y0(2) = 0.3;
  y0(4) = 0.05;
  Vec8 x_c0;
  x_c0 << 1, 0, 0, 0, 0, 0, 0, 0;
  adm.reset(y0, x_c0, 1.0);
  Terms<N> terms(n);
  VecN<N> q(n), dq(n), tau(n);
  std::vector<double> rows(static_cast<size_t>(loop.width()));
  Vec8 x_d = x_c0, zero = Vec8::Zero();
  Vec6 wrench;
  bool clipped = false;
  // prepared outside the counted region; the loop itself is counted
  allocations = 0;
  counting = true;
  for (int k = 0; k < kSteps; ++k) {
    const double t = 0.005 * k;
    for (int i = 0; i < n; ++i) {
      q(i) = 0.3 * std::sin(0.5 * t + i);
      dq(i) = 0.15 * std::cos(0.5 * t + i);
    }
    wrench << std::sin(t), 0.0, -4.3, 0.01, 0.0, 0.02 * std::cos(t);
    fill_terms<N>(t, q, terms);
    const Status st = loop.step(q, dq, q, wrench, x_d, zero, zero, terms, tau, clipped, rows.data());
    if (st == Status::Ok) ++steps_ok;
  }
  counting = false;
  return allocations.load();
}

}  // namespace

int main() {
  // the canary: an allocation in a counted region must be counted
  allocations = 0;
  counting = true;
  void* volatile canary = std::malloc(64);
  int* volatile canary2 = new int(3);
  counting = false;
  std::free(canary);
  delete canary2;
  const long seen = allocations.load();
  std::printf("canary: %ld allocation(s) counted (expected 2)\n", seen);
  if (seen != 2) {
    std::printf("FAIL: the allocation counter does not work\n");
    return 1;
  }
  int failures = 0;
  const char* names[] = {"tidfl", "tpid", "tac"};
  for (int kind = 0; kind < 3; ++kind)
    for (int dls = 0; dls < 2; ++dls) {
      long ok7 = 0, okx = 0;
      const long a7 = run<7>(static_cast<InnerKind>(kind), dls, n7, ok7);
      const long ax = run<Eigen::Dynamic>(static_cast<InnerKind>(kind), dls, n7, okx);
      std::printf("%-5s %-5s N=7: %ld allocations in %d steps (%ld ok); N=Dynamic: %ld allocations (%ld ok)\n",
                  names[kind], dls ? "dls" : "paper", a7, kSteps, ok7, ax, okx);
      if (a7 != 0 || ax != 0 || ok7 != kSteps || okx != kSteps) ++failures;
    }
  std::printf(failures ? "FAIL\n" : "OK: zero allocations\n");
  return failures ? 1 : 0;
}

// Allocation test of the momentum observer (observer.hpp, issue 21): 10,000 samples of
// update() + wrench() (friction model on, a bias taken, the DLS damping active on some steps),
// N = 7 and N = Eigen::Dynamic, must make zero heap allocations; a canary must be counted.
// Exit status 0: pass.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "dqadmittance/observer.hpp"

#include "alloc_counter.hpp"

using dqa::testing::Counted;

template <int N>
static int run(int steps) {
  using namespace dqa;
  const int n = 7;
  ObserverParams p;
  p.Ts = 0.001;
  p.gain = 50.0;
  p.friction_viscous = Eigen::VectorXd::Constant(n, 0.1);
  p.friction_coulomb = Eigen::VectorXd::Constant(n, 0.2);
  p.midpoint = true;
  MomentumObserver<N> obs(n, p);
  MatN<N> M(n, n), C(n, n);
  VecN<N> g(n), dq(n), tau(n);
  Mat6N<N> J(6, n);
  Vec6 w;
  long allocs = 0, damped = 0;
  double checksum = 0.0;
  for (int k = 0; k < steps; ++k) {
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) {
        M(i, j) = (i == j ? 2.0 : 0.1 * std::cos(i + j + 0.001 * k));
        C(i, j) = 0.05 * std::sin(i - j + 0.002 * k);
      }
      g[i] = 3.0 * std::sin(i + 0.001 * k);
      dq[i] = 0.3 * std::sin(0.003 * k + i);
      tau[i] = g[i] + std::cos(0.01 * k);
    }
    const double shrink = (k % 500 < 100) ? 1e-3 : 1.0;  // near-singular rows: the damping acts
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < n; ++j) J(i, j) = (i == 5 ? shrink : 1.0) * ((i == j ? 1.0 : 0.0) + 0.2 * std::sin(1.0 + i * 7 + j + 0.001 * k));
    {
      Counted c;
      if (obs.update(dq, tau, M, C, g) != Status::Ok) return 1;
      if (k == 100) obs.take_bias();
      if (obs.wrench(J, w) > 0.0) ++damped;
      checksum += obs.r().sum() + w.sum();
      allocs += c.made();
    }
  }
  std::printf("N=%s: %d samples, %ld damped, %ld allocations (checksum %.6g)\n", N == Eigen::Dynamic ? "Dynamic" : "7",
              steps, damped, allocs, checksum);
  if (damped == 0 || damped == steps) {
    std::printf("FAIL: the damping was never (or always) active\n");
    return 1;
  }
  return allocs == 0 ? 0 : 1;
}

int main() {
  if (int rc = dqa::testing::counter_canary()) return rc;
  int rc = run<7>(10000);
  rc |= run<Eigen::Dynamic>(10000);
  std::printf(rc == 0 ? "PASS: zero heap allocations in update() and wrench()\n" : "FAIL: heap allocations in a step\n");
  return rc;
}

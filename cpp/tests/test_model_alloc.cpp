// No heap allocation inside dqa::RobotModel<N>::terms(): malloc, calloc, realloc and the aligned
// allocators are interposed in this program (glibc's __libc_* underneath) and counted while a
// flag is up; operator new goes through malloc. Two canaries (one Eigen::MatrixXd in the counted
// window; a pinocchio::Data built inside libpinocchio) must be counted, else the counter is
// broken and the test fails. 10,000 calls per instantiation (N = 7 and Dynamic) are counted.
//
// Usage: test_model_alloc [SPEC_FILE [q_1 … q_n dq_1 … dq_n]]  (spec: core_model.write_spec;
// without one, a synthetic 7-joint arm). With a state, prints the terms there after "values:"
// (x, J and J̇ column-major, M and C row-major, g; %.17g) for the Python test to compare.
// Exit status 0 when every check passes.
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <random>
#include <vector>


#include <pinocchio/multibody.hpp>

#include "dqadmittance/model.hpp"
#include "spec_io.hpp"

#include "alloc_counter.hpp"

namespace {
auto& counting = dqa::testing::alloc_counting;
auto& allocations = dqa::testing::alloc_count;
}  // namespace

namespace {

int failures = 0;
void check(bool ok, const char* what) {
  std::printf("%s: %s\n", ok ? "ok" : "FAIL", what);
  if (!ok) ++failures;
}

volatile double sink = 0.0;

template <int N>
long count_terms(dqa::RobotModel<N>& model, const std::vector<dqa::VecN<N>>& qs, const std::vector<dqa::VecN<N>>& dqs,
                 dqa::Terms<N>& out, bool canary) {
  allocations = 0;
  counting = true;
  for (size_t k = 0; k < qs.size(); ++k) {
    if (model.terms(qs[k], dqs[k], out) != dqa::Status::Ok) ++failures;
    sink = sink + out.M(0, 0) + out.J_dot(7, 0);
  }
  if (canary) {  // an allocation inside the window: must be seen
    Eigen::MatrixXd tmp = out.J.transpose() * out.J;
    sink = sink + tmp.sum();
  }
  counting = false;
  return allocations.load();
}

template <int N>
void run(const dqa::ModelSpec& spec, const char* label) {
  const int n = static_cast<int>(spec.joints.size());
  dqa::RobotModel<N> model(spec);
  dqa::Terms<N> out(n);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-2.5, 2.5);
  std::vector<dqa::VecN<N>> qs(10000, dqa::VecN<N>::Zero(n)), dqs(10000, dqa::VecN<N>::Zero(n));
  for (size_t k = 0; k < qs.size(); ++k)
    for (int i = 0; i < n; ++i) {
      qs[k][i] = u(rng);
      dqs[k][i] = u(rng);
    }
  model.terms(qs[0], dqs[0], out);  // a first call outside the window
  const long in_terms = count_terms(model, qs, dqs, out, false);
  const long with_canary = count_terms(model, qs, dqs, out, true);
  std::printf("%s: terms allocations: %ld over %zu calls; canary caught (%ld allocations)\n", label, in_terms, qs.size(),
              with_canary);
  check(in_terms == 0, "no allocation inside terms()");
  check(with_canary > 0, "the canary allocation is counted");
  // a second canary inside a shared library: a pinocchio::Data built by libpinocchio_default
  allocations = 0;
  counting = true;
  {
    pinocchio::Data data(model.pinocchio_model());
    sink = sink + static_cast<double>(data.oMi.size());
  }
  counting = false;
  const long in_library = allocations.load();
  std::printf("%s: library canary caught (%ld allocations)\n", label, in_library);
  check(in_library > 0, "an allocation inside libpinocchio is counted");
  // kinematics() alone, and the non-finite input
  dqa::VecN<N> bad = qs[2];
  bad[n - 1] = std::nan("");
  allocations = 0;
  counting = true;
  const dqa::Status ks = model.kinematics(qs[1], dqs[1], out.x, out.J, out.J_dot);
  const dqa::Vec8 x_before = out.x;
  const dqa::Status bs = model.terms(bad, dqs[2], out);
  counting = false;
  check(ks == dqa::Status::Ok && allocations.load() == 0, "kinematics(): ok, no allocation");
  check(bs == dqa::Status::BadInput && out.x == x_before, "non-finite q: BadInput, outputs untouched");
  // M symmetric, the armature on its diagonal (Pinocchio's crba fills the upper triangle only)
  model.terms(qs[3], dqs[3], out);
  check((out.M - out.M.transpose()).cwiseAbs().maxCoeff() == 0.0, "M symmetric");
}

void print_values(const dqa::Terms<Eigen::Dynamic>& t) {
  std::printf("values:");
  const int n = static_cast<int>(t.g.size());
  for (int i = 0; i < 8; ++i) std::printf(" %.17g", t.x[i]);
  for (const auto* A : {&t.J, &t.J_dot})
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < 8; ++i) std::printf(" %.17g", (*A)(i, j));
  for (const auto* A : {&t.M, &t.C})
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) std::printf(" %.17g", (*A)(i, j));
  for (int i = 0; i < n; ++i) std::printf(" %.17g", t.g[i]);
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  const dqa::ModelSpec spec = argc > 1 ? dqa::testing::read_spec(argv[1]) : dqa::testing::synthetic_spec();
  const int n = static_cast<int>(spec.joints.size());
  if (n == 7) run<7>(spec, "RobotModel<7>");
  run<Eigen::Dynamic>(spec, "RobotModel<Dynamic>");
  bool threw = false;
  try {
    dqa::ModelSpec wrong = spec;
    wrong.joints.pop_back();
    dqa::RobotModel<7> m(wrong);
  } catch (const std::invalid_argument&) {
    threw = true;
  }
  check(threw || n == 8, "RobotModel<7> refuses another joint count");
  if (argc == 2 + 2 * n) {
    Eigen::VectorXd q(n), dq(n);
    for (int i = 0; i < n; ++i) {
      q[i] = std::strtod(argv[2 + i], nullptr);
      dq[i] = std::strtod(argv[2 + n + i], nullptr);
    }
    dqa::RobotModel<Eigen::Dynamic> model(spec);
    dqa::Terms<Eigen::Dynamic> t(n);
    check(model.terms(q, dq, t) == dqa::Status::Ok, "terms at the given state");
    print_values(t);
  }
  std::printf("%s\n", failures ? "FAILED" : "PASSED");
  return failures ? 1 : 0;
}

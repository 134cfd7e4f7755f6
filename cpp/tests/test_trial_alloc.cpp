// Zero heap allocations in the whole trial loop with the core's real parts (MujocoPlant,
// SensorModel<7>, SensorGuard<7>, BackwardDifference<7>, RobotModel<7>, ClosedLoop<7>,
// JointMonitor<7>) over every step of the trial of INPUT_DIR (tests/sim/test_core_example.py
// writes a 10,000-step one with dqadmittance.sim.core_inputs): malloc, calloc, realloc and the
// aligned allocators are interposed for the whole process (Pinocchio's, MuJoCo's and Eigen's
// allocations included) and armed only around Trial::run(); a canary allocation while armed
// must be counted.
//   test_trial_alloc INPUT_DIR      exit status 0: passed
#define DQA_EXAMPLE_NO_MAIN
#include "../examples/closed_loop_mujoco.cpp"  // run_example(); its headers first (they declare the allocators)

#include <atomic>
#include <cstddef>
#include <cstdio>
#include <cstdlib>

#include "alloc_counter.hpp"

static auto& g_allocs = dqa::testing::alloc_count;
static auto& g_armed = dqa::testing::alloc_counting;

static void arm() {
  g_allocs = 0;
  g_armed = true;
}
static void disarm() { g_armed = false; }

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s INPUT_DIR\n", argv[0]);
    return 2;
  }
  arm();
  void* volatile canary = std::malloc(32);
  disarm();
  std::free(canary);
  if (g_allocs != 1) {
    std::fprintf(stderr, "test_trial_alloc: the canary allocation was not counted (%ld)\n", g_allocs.load());
    return 1;
  }
  RunHooks hooks;
  hooks.before = arm;
  hooks.after = disarm;
  const int rc = run_example(argv[1], hooks);
  if (rc != 0) return rc;
  if (g_allocs != 0) {
    std::fprintf(stderr, "test_trial_alloc: %ld heap allocations inside Trial::run()\n", g_allocs.load());
    return 1;
  }
  std::printf("test_trial_alloc: 0 allocations inside Trial::run(): all passed\n");
  return 0;
}

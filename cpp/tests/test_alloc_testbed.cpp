// Allocation test of the testbed's per-step kernels (issue 12): 10,000 steps of the sensor
// model (read from a MuJoCo model's mjData) + estimator + sensor guard (faults injected, channels
// held) + joint monitor, for N = 7 and N = Eigen::Dynamic, must make zero heap allocations.
// malloc/calloc/realloc/aligned allocators and operator new are interposed and counted while a
// step runs; a canary (one std::vector and one malloc inside a counted region) must be counted,
// or the test itself is broken. Exit status 0: pass.
#include <mujoco/mujoco.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <random>
#include <vector>

#include "dqadmittance/estimator.hpp"
#include "dqadmittance/safety.hpp"
#include "dqadmittance/sensors.hpp"

#include "alloc_counter.hpp"

using dqa::testing::Counted;

// -- a 7-joint arm with the testbed's F/T sensor pair ------------------------------------------
static const char* kXml = R"(
<mujoco>
  <option timestep="0.001" integrator="RK4"/>
  <worldbody>
    <body name="l1"><joint name="j1" type="hinge" axis="0 0 1" range="-2.9 2.9"/><geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.03"/>
    <body name="l2" pos="0 0 0.1"><joint name="j2" type="hinge" axis="0 1 0" range="-2 2"/><geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.03"/>
    <body name="l3" pos="0 0 0.1"><joint name="j3" type="hinge" axis="0 0 1" range="-2.9 2.9"/><geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.03"/>
    <body name="l4" pos="0 0 0.1"><joint name="j4" type="hinge" axis="0 1 0" range="-2 2"/><geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.03"/>
    <body name="l5" pos="0 0 0.1"><joint name="j5" type="hinge" axis="0 0 1" range="-2.9 2.9"/><geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.03"/>
    <body name="l6" pos="0 0 0.1"><joint name="j6" type="hinge" axis="0 1 0" range="-2 2"/><geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.03"/>
    <body name="l7" pos="0 0 0.1"><joint name="j7" type="hinge" axis="0 0 1" range="-2.9 2.9"/><geom type="capsule" fromto="0 0 0 0 0 0.05" size="0.03"/>
    <body name="tool" pos="0 0 0.05"><site name="ft"/><geom type="cylinder" fromto="0 0 0 0 0 0.01" size="0.04" mass="0.1"/>
    </body></body></body></body></body></body></body></body>
  </worldbody>
  <actuator>
    <motor joint="j1"/><motor joint="j2"/><motor joint="j3"/><motor joint="j4"/><motor joint="j5"/><motor joint="j6"/><motor joint="j7"/>
  </actuator>
  <sensor><force name="ft_force" site="ft"/><torque name="ft_torque" site="ft"/></sensor>
</mujoco>)";

template <int N>
static int run(const mjModel* m, mjData* d, int steps) {
  using namespace dqa;
  const int n = 7;
  SensorParams p;
  p.encoder_noise = 2e-6;
  p.encoder_resolution = 1e-5;
  p.tool_weight = Vec3(0.0, 0.0, -0.981);
  p.tool_com_z = 0.005;
  p.ft_bias << 0.05, -0.03, 0.08, 1e-3, -1e-3, 5e-4;
  p.ft_std << 0.06, 0.06, 0.06, 1e-3, 1e-3, 1e-3;
  p.ft_alpha = std::exp(-2.0 * M_PI * 5.0 * 0.005);
  p.site = mj_name2id(m, mjOBJ_SITE, "ft");
  p.force_adr = m->sensor_adr[mj_name2id(m, mjOBJ_SENSOR, "ft_force")];
  p.torque_adr = m->sensor_adr[mj_name2id(m, mjOBJ_SENSOR, "ft_torque")];
  SensorModel<N> sensor(n, p);
  BackwardDifference<N> estimator(n, 0.005, 0.0);
  Eigen::VectorXd q_min(n), q_max(n), qd_max(n);
  for (int i = 0; i < n; ++i) {
    q_min[i] = m->jnt_range[2 * i];
    q_max[i] = m->jnt_range[2 * i + 1];
    qd_max[i] = 2.0;
  }
  JointMonitor<N> monitor(q_min, q_max, qd_max, 5.0, false, 1e-3);
  GuardLimits lim(4, n + 6);
  for (int i = 0; i < n; ++i) lim.col(i) << q_min[i] - 1.0, q_max[i] + 1.0, 10.0 * 2.0 * 0.005, 3e-5;
  for (int i = 0; i < 6; ++i) lim.col(n + i) << -300.0, 300.0, 40.0, 0.6;
  std::vector<FaultWindow> faults;  // every kind, recurring windows are made by many entries
  for (int k0 = 50; k0 < steps; k0 += 400) {
    faults.push_back({FaultKind::FtSpike, k0, k0 + 1, 2, 1000.0});
    faults.push_back({FaultKind::FtDropout, k0 + 100, k0 + 102, -1, 0.0});
    faults.push_back({FaultKind::FtBiasStep, k0 + 150, k0 + 160, 1, 0.5});
    faults.push_back({FaultKind::EncoderGlitch, k0 + 200, k0 + 201, 3, 1.0});
    faults.push_back({FaultKind::EncoderFreeze, k0 + 250, k0 + 253, 5, 0.0});
  }
  SensorGuard<N> guard(n, lim, 4, faults);

  // the standard normal draws of the trial, pre-drawn (as the Python plant draws its blocks)
  const int per = sensor.normals_per_reading();
  std::vector<double> normals(static_cast<size_t>(per) * steps);
  std::mt19937_64 gen(7);
  std::normal_distribution<double> normal;
  for (double& x : normals) x = normal(gen);

  mj_resetData(m, d);
  long allocs = 0, held = 0, failed = 0, bad_state = 0;
  double checksum = 0.0;
  for (int k = 0; k < steps; ++k) {
    for (int i = 0; i < n; ++i) d->ctrl[i] = 2.0 * std::sin(0.01 * k + i);
    mj_forward(m, d);  // sensors of this state (outside the counted region: MuJoCo's own work)
    {
      Counted c;
      sensor.read(d, normals.data() + static_cast<size_t>(per) * k);
      const unsigned bits = guard.read(sensor.q().data(), sensor.wrench().data(), k);
      if (bits & (kEncoderFault | kFtFault)) {
        ++failed;
        guard.reset();  // a real loop stops here; the test goes on to cover more paths
      }
      if (bits & (kEncoderHeld | kFtHeld)) ++held;
      estimator.update(guard.q_out());
      if (monitor.check(d->qpos, d->qvel) != MonitorStatus::Ok) ++bad_state;
      checksum += estimator.dq().sum() + guard.w_out().sum();
      allocs += c.made();
    }
    mj_step(m, d);
  }
  std::printf("N=%s: %d steps, %ld held readings, %ld sensor failures, %ld monitor stops, %ld allocations (checksum %.6g)\n",
              N == Eigen::Dynamic ? "Dynamic" : "7", steps, held, failed, bad_state, allocs, checksum);
  if (held == 0) {
    std::printf("FAIL: no reading was held: the guard's paths were not exercised\n");
    return 1;
  }
  return allocs == 0 ? 0 : 1;
}

int main() {
  // canary: the counter must see what a step would allocate
  if (int rc = dqa::testing::counter_canary()) return rc;
  char err[1000] = "";
  mjSpec* spec = mj_parseXMLString(kXml, nullptr, err, sizeof err);
  if (!spec) {
    std::printf("FAIL: MJCF: %s\n", err);
    return 3;
  }
  mjModel* m = mj_compile(spec, nullptr);
  if (!m) {
    std::printf("FAIL: compile: %s\n", mjs_getError(spec));
    return 3;
  }
  mjData* d = mj_makeData(m);
  const int steps = 10000;
  int rc = run<7>(m, d, steps);
  rc |= run<Eigen::Dynamic>(m, d, steps);
  mj_deleteData(d);
  mj_deleteModel(m);
  mj_deleteSpec(spec);
  std::printf(rc == 0 ? "PASS: zero heap allocations in the per-step calls\n" : "FAIL: heap allocations in a step\n");
  return rc;
}

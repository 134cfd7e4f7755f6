// The trial loop skeleton (trial.hpp) on the real MujocoPlant (plant.hpp) with minimal stand-in
// parts: the order of a step, the stop statuses and stop steps (sensor fault at k, a refused
// control input at k, a monitor stop at k + 1 with row k logged), the held-reading events, a
// trial run in chunks equal to one run in one go, and zero heap allocations inside run()
// (malloc interposed for the whole process, MuJoCo's C allocations included; a canary
// allocation must be counted). Exit status 0: all passed.
#include <dlfcn.h>
#include <malloc.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <unistd.h>
#include <fstream>
#include <string>
#include <vector>

#include "dqadmittance/plant.hpp"
#include "dqadmittance/trial.hpp"

#include "alloc_counter.hpp"

static auto& g_allocs = dqa::testing::alloc_count;
static auto& g_armed = dqa::testing::alloc_counting;

namespace {

int failures = 0;
#define CHECK(cond)                                                         \
  do {                                                                      \
    if (!(cond)) {                                                          \
      std::fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      ++failures;                                                           \
    }                                                                       \
  } while (0)

constexpr int Dyn = Eigen::Dynamic;
using VecX = dqa::VecN<Dyn>;

const char* kXml = R"(<mujoco>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="l1">
      <joint name="j1" type="hinge" axis="0 0 1" damping="0.1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
      <body name="l2" pos="0.3 0 0">
        <joint name="j2" type="hinge" axis="0 0 1" damping="0.1"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
        <body name="tool" pos="0.3 0 0">
          <inertial pos="0 0 0.01" mass="0.2" diaginertia="1e-4 1e-4 1e-4"/>
          <site name="ft"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="j1"/><motor joint="j2"/></actuator>
  <sensor><force site="ft"/><torque site="ft"/></sensor>
</mujoco>)";

struct Sensor {  // q = qpos, w = −force/torque sensor
  VecX q_{VecX::Zero(2)};
  dqa::Vec6 w_ = dqa::Vec6::Zero();
  void read(const mjData* d, const double* normals) {
    for (int i = 0; i < 2; ++i) q_[i] = d->qpos[i] + (normals ? 0.0 * normals[i] : 0.0);
    for (int i = 0; i < 6; ++i) w_[i] = -d->sensordata[i];
  }
  const VecX& q() const { return q_; }
  const dqa::Vec6& wrench() const { return w_; }
};

struct Event {
  int channel = 0;
  double value = 0.0;
  int why = 0;
  int held_before = 0;
};
struct Guard {  // pass-through; holds the encoders at hold_at, fails the F/T at fail_at
  std::int64_t hold_at = -1, fail_at = -1;
  VecX q_out_{VecX::Zero(2)}, good_{VecX::Zero(8)};
  dqa::Vec6 w_out_ = dqa::Vec6::Zero();
  Event ev_[2];
  unsigned read(const double* q, const double* w, std::int64_t k) {
    for (int i = 0; i < 2; ++i) q_out_[i] = q[i];
    for (int i = 0; i < 6; ++i) w_out_[i] = w[i];
    if (k == hold_at) {
      ev_[0] = {1, 9.0, 3, 0};
      return 1;
    }
    if (k == fail_at) {
      ev_[1] = {2, NAN, 1, 3};
      good_[2 + 2] = -4.5;
      return 8 | 1;
    }
    return 0;
  }
  const VecX& q_out() const { return q_out_; }
  const dqa::Vec6& w_out() const { return w_out_; }
  const Event& encoder_event() const { return ev_[0]; }
  const Event& ft_event() const { return ev_[1]; }
  const VecX& good() const { return good_; }
};

struct Estimator {
  bool started = false;
  VecX q_{VecX::Zero(2)}, dq_{VecX::Zero(2)};
  void update(const double* q) {
    for (int i = 0; i < 2; ++i) {
      dq_[i] = started ? (q[i] - q_[i]) / 0.005 : 0.0;
      q_[i] = q[i];
    }
    started = true;
  }
  const VecX& q() const { return q_; }
  const VecX& dq() const { return dq_; }
};

struct Model {
  dqa::Status terms(const VecX& q, const VecX& dq, dqa::Terms<Dyn>& t) {
    t.x.setZero();
    t.x[0] = std::cos(q[0]);
    t.g.setZero();
    return dqa::Status::Ok;
  }
};

struct Control {  // PD to q_goal (+ a kick), row = q, dq, q_true, tau, x_d[0]
  std::int64_t bad_at = -1, kick_at = -1;
  double kick = 0.0;
  std::int64_t k = 0;
  int width() const { return 9; }
  dqa::Status step(const VecX& q, const VecX& dq, const VecX& q_true, const dqa::Vec6& w, const dqa::Vec8& x_d,
                   const dqa::Vec8&, const dqa::Vec8&, const dqa::Terms<Dyn>&, VecX& tau, bool& clipped, double* row) {
    const std::int64_t now = k++;
    if (now == bad_at) return dqa::Status::BadInput;
    for (int i = 0; i < 2; ++i) {
      tau[i] = -20.0 * (q[i] - 0.4) - 2.0 * dq[i] + (now == kick_at ? kick : 0.0);
      clipped = std::abs(tau[i]) > 5.0;
      row[i] = q[i];
      row[2 + i] = dq[i];
      row[4 + i] = q_true[i];
      row[6 + i] = tau[i];
    }
    row[8] = x_d[0];
    return dqa::Status::Ok;
  }
};

struct Monitor {  // 2: a speed beyond 30 rad/s
  int check(const double* q, const double* dq) {
    for (int i = 0; i < 2; ++i)
      if (!std::isfinite(q[i]) || !std::isfinite(dq[i])) return 1;
    for (int i = 0; i < 2; ++i)
      if (std::abs(dq[i]) > 30.0) return 2;
    return 0;
  }
};

using Loop = dqa::Trial<Dyn, dqa::MujocoPlant, Sensor, Guard, Estimator, Model, Control, Monitor>;

struct Run {
  std::vector<double> rows;
  std::vector<double> qpos;
  dqa::TrialStop stop;
  std::int64_t stop_step, n_rows, events;
  int listed;
  long allocs;
};

Run run_trial(mjModel* m, Guard guard, Control control, std::int64_t T, std::int64_t chunk, const double* x_d_table) {
  mjData* d = mj_makeData(m);
  dqa::MujocoPlantConfig cfg;
  cfg.n = 2;
  cfg.substeps = 5;
  cfg.Ts = 0.005;
  cfg.tau_max = {1e4, 1e4};
  cfg.site = mj_name2id(m, mjOBJ_SITE, "ft");
  cfg.tool = mj_name2id(m, mjOBJ_BODY, "tool");
  dqa::PushProfile p;
  p.kind = dqa::PushProfile::Sine;
  p.t = 0.01;
  p.end = 1e9;
  p.freq = 2.0;
  p.fm[1] = 3.0;
  cfg.pushes.push_back(p);
  dqa::MujocoPlant plant(m, d, cfg);
  const double q0[2] = {0.1, -0.2};
  plant.reset(q0);
  plant.measure();
  Sensor sensor;
  sensor.read(d, nullptr);
  Estimator est;
  Model model;
  Monitor mon;
  std::vector<double> rows(T * 9, 0.0), push(T * 6, 0.0), zeros(T * 8, 0.0);
  dqa::TrialBuffers b;
  b.steps = T;
  b.rows = rows.data();
  b.row_width = 9;
  b.push_log = push.data();
  b.x_d_const[0] = 7.0;
  if (x_d_table) {
    b.x_d = x_d_table;
    b.x_d_dot = zeros.data();
    b.x_d_ddot = zeros.data();
  }
  Loop loop(plant, sensor, guard, est, model, control, mon, b);
  loop.start(sensor.q().data(), sensor.wrench().data());
  g_allocs = 0;
  g_armed = true;
  while (!loop.finished()) loop.run(chunk);
  g_armed = false;
  Run r{rows, std::vector<double>(d->qpos, d->qpos + 2), loop.stop(), loop.stop_step(), loop.rows(),
        loop.sensor_events(), loop.listed(), g_allocs.load()};
  CHECK(push[6 * 10 + 1] != 0.0);  // the push was logged
  mj_deleteData(d);
  return r;
}

}  // namespace

int main() {
  const std::string path = "/tmp/dqa_test_trial_loop_" + std::to_string(getpid()) + ".xml";
  { std::ofstream(path) << kXml; }
  char err[1000] = "";
  mjModel* m = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
  std::remove(path.c_str());
  if (!m) {
    std::fprintf(stderr, "mj_loadXML: %s\n", err);
    return 2;
  }
  const std::int64_t T = 300;
  // the canary: an allocation while armed is counted
  g_allocs = 0;
  g_armed = true;
  void* volatile c = std::malloc(64);
  g_armed = false;
  std::free(c);
  CHECK(g_allocs == 1);

  Run whole = run_trial(m, Guard{}, Control{}, T, T, nullptr);
  CHECK(whole.stop == dqa::TrialStop::None && whole.n_rows == T && whole.stop_step == -1);
  CHECK(whole.allocs == 0);
  CHECK(std::abs(whole.qpos[0] - 0.4) < 0.05);  // the PD got there
  CHECK(whole.rows[8] == 7.0);                    // the constant target reached the control step
  Run chunked = run_trial(m, Guard{}, Control{}, T, 7, nullptr);
  CHECK(chunked.rows == whole.rows && chunked.qpos == whole.qpos);  // chunks: the same trial
  CHECK(chunked.allocs == 0);
  // row k's q_true is the true state before step k: row 0's is q0
  CHECK(whole.rows[4] == 0.1 && whole.rows[5] == -0.2);

  std::vector<double> table(T * 8, 0.0);
  for (std::int64_t k = 0; k < T; ++k) table[8 * k] = static_cast<double>(k);
  Run traj = run_trial(m, Guard{}, Control{}, T, T, table.data());
  CHECK(traj.rows[9 * 123 + 8] == 123.0);  // row k got x_d(t_k)

  Guard g;
  g.hold_at = 10;
  g.fail_at = 30;
  Run fault = run_trial(m, g, Control{}, T, 4, nullptr);
  CHECK(fault.stop == dqa::TrialStop::SensorFault && fault.stop_step == 30 && fault.n_rows == 30);
  CHECK(fault.events == 2 && fault.listed == 2);  // the hold at 10, and the encoders held at 30 before the F/T fails (as SensorGuard._handle)
  for (int i = 0; i < 30 * 9; ++i) CHECK(fault.rows[i] == whole.rows[i]);

  Control bad;
  bad.bad_at = 40;
  Run refused = run_trial(m, Guard{}, bad, T, T, nullptr);
  CHECK(refused.stop == dqa::TrialStop::BadInput && refused.stop_step == 40 && refused.n_rows == 40);

  Control kick;
  kick.kick_at = 50;
  kick.kick = 1e4;
  Run fast = run_trial(m, Guard{}, kick, T, T, nullptr);
  CHECK(fast.stop == dqa::TrialStop::SpeedBound && fast.stop_step == 51 && fast.n_rows == 51);

  mj_deleteModel(m);
  if (failures) {
    std::fprintf(stderr, "test_trial_loop: %d failure(s)\n", failures);
    return 1;
  }
  std::printf("test_trial_loop: all passed\n");
  return 0;
}

// closed_loop_mujoco: the admittance closed loop against MuJoCo's C API, no Python.
//
//   closed_loop_mujoco INPUT_DIR
//
// INPUT_DIR holds what a Python command writes (python -m dqadmittance.sim.core_inputs DIR,
// dqadmittance/sim/core_inputs.py): testbed.xml (the MuJoCo testbed's MJCF: arm, tool, F/T
// site, payload body) and trial.txt, one named array per line, "name count v1 v2 ..." (%.17g,
// so every number is exact): the plant's ids and limits, the sensor model, the guard's bounds,
// the monitor's limits, the controller's model (the Pinocchio model as joint placements,
// inertias, armature), the admittance's discretisation and initial state, the inner loop's
// gains and state, the target x_d, q(0), the step count and the table of standard normal
// draws of the sensor noise (the Python plant's seeded stream, so both make the same numbers).
//
// It builds the core's parts (MujocoPlant, SensorModel<7>, SensorGuard<7>, BackwardDifference<7>,
// RobotModel<7>, Admittance, InnerLoop<7>, ClosedLoop<7>, JointMonitor<7>), runs the trial with
// dqa::Trial<7, ...> exactly as dqadmittance.sim.trial.run_trial does, and prints
//   status <TrialStop code> stop_step <k> rows <rows>
//   q_true <7 numbers: the true joint angles of the last log row>
//   x <8 numbers: the effector pose of the last log row>
//   q_final <7 numbers: the true joint angles after the last step>
//   us_per_step <wall µs per control step> rtf <real-time factor>
// Exit status 0 when the trial ran (whatever its outcome), 2 on bad input.
#include <mujoco/mujoco.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "dqadmittance/closed_loop.hpp"
#include "dqadmittance/estimator.hpp"
#include "dqadmittance/model.hpp"
#include "dqadmittance/plant.hpp"
#include "dqadmittance/safety.hpp"
#include "dqadmittance/sensors.hpp"
#include "dqadmittance/trial.hpp"

namespace {

using Table = std::map<std::string, std::vector<double>>;

Table read_table(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  Table t;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::string name;
    long count = 0;
    if (!(s >> name >> count)) continue;
    std::vector<double> v(count);
    for (long i = 0; i < count; ++i) {
      std::string tok;
      s >> tok;
      v[i] = std::strtod(tok.c_str(), nullptr);  // exact for %.17g, also nan/inf
    }
    t[name] = std::move(v);
  }
  return t;
}

const std::vector<double>& get(const Table& t, const std::string& name, size_t count) {
  auto it = t.find(name);
  if (it == t.end()) throw std::runtime_error("trial.txt has no " + name);
  if (count && it->second.size() != count)
    throw std::runtime_error(name + ": " + std::to_string(it->second.size()) + " values, expected " + std::to_string(count));
  return it->second;
}
double num(const Table& t, const std::string& name) { return get(t, name, 1)[0]; }

template <class M>
void fill(M& m, const std::vector<double>& v, size_t at = 0) {  // row-major
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) m(r, c) = v[at + r * m.cols() + c];
}

struct ModelPart {
  dqa::RobotModel<7>& m;
  dqa::Status terms(const dqa::VecN<7>& q, const dqa::VecN<7>& dq, dqa::Terms<7>& t) { return m.terms(q, dq, t); }
};

}  // namespace

/// Hooks around the trial's run() (cpp/tests/test_trial_alloc.cpp counts allocations there).
struct RunHooks {
  void (*before)() = nullptr;
  void (*after)() = nullptr;
};

/// The program: the trial of INPUT_DIR `dir`; returns the exit status.
int run_example(const std::string& dir, RunHooks hooks = {}) {
  try {
    const Table t = read_table(dir + "/trial.txt");
    char err[1000] = "";
    mjModel* m = mj_loadXML((dir + "/testbed.xml").c_str(), nullptr, err, sizeof err);
    if (!m) throw std::runtime_error(std::string("mj_loadXML: ") + err);
    if (mj_version() != mjVERSION_HEADER) throw std::runtime_error("libmujoco differs from the headers");
    m->opt.disableflags |= mjDSBL_SENSOR;  // sensors only in measure() (as the Python plant)
    mjData* d = mj_makeData(m);
    const int n = 7;
    const std::int64_t T = static_cast<std::int64_t>(num(t, "steps"));

    // the plant
    dqa::MujocoPlantConfig pc;
    pc.n = n;
    pc.substeps = static_cast<int>(num(t, "substeps"));
    pc.Ts = num(t, "Ts");
    pc.tau_max = get(t, "tau_max", n);
    pc.site = static_cast<int>(num(t, "site"));
    pc.tool = static_cast<int>(num(t, "tool"));
    const auto& pay = get(t, "payload", 0);  // body geom mass ixx iyy izz k_on k_off, or empty
    if (pay.size() == 8) {
      pc.payload.body = static_cast<int>(pay[0]);
      pc.payload.geom = static_cast<int>(pay[1]);
      pc.payload.mass = pay[2];
      for (int i = 0; i < 3; ++i) pc.payload.inertia[i] = pay[3 + i];
      pc.payload.k_on = static_cast<std::int64_t>(pay[6]);
      pc.payload.k_off = static_cast<std::int64_t>(pay[7]);
    }
    dqa::MujocoPlant plant(m, d, pc);

    // the sensor model, guard, estimator, monitor
    dqa::SensorParams sp;
    sp.encoder_noise = num(t, "encoder_noise");
    sp.encoder_resolution = num(t, "encoder_resolution");
    sp.tool_weight = Eigen::Map<const dqa::Vec3>(get(t, "tool_weight", 3).data());
    sp.tool_com_z = num(t, "tool_com_z");
    sp.ft_bias = Eigen::Map<const dqa::Vec6>(get(t, "ft_bias", 6).data());
    sp.ft_std = Eigen::Map<const dqa::Vec6>(get(t, "ft_std", 6).data());
    sp.ft_alpha = num(t, "ft_alpha");
    sp.site = pc.site;
    sp.force_adr = static_cast<int>(num(t, "force_adr"));
    sp.torque_adr = static_cast<int>(num(t, "torque_adr"));
    dqa::SensorModel<7> sensor(n, sp);
    Eigen::MatrixXd lim(4, n + 6);
    fill(lim, get(t, "guard_limits", 4 * (n + 6)));
    dqa::SensorGuard<7> guard(n, lim, static_cast<int>(num(t, "hold_max")), {});
    dqa::BackwardDifference<7> est(n, pc.Ts, num(t, "estimator_alpha"));
    const auto& qmin = get(t, "q_min", n);
    const auto& qmax = get(t, "q_max", n);
    const auto& qdmax = get(t, "qd_max", n);
    dqa::JointMonitor<7> monitor(Eigen::Map<const Eigen::VectorXd>(qmin.data(), n),
                                 Eigen::Map<const Eigen::VectorXd>(qmax.data(), n),
                                 Eigen::Map<const Eigen::VectorXd>(qdmax.data(), n), num(t, "speed_bound_factor"),
                                 num(t, "speed_reflex") != 0.0, num(t, "limit_margin"));

    // the controller's model
    dqa::ModelSpec spec;
    spec.joints.resize(n);
    const auto& types = get(t, "joint_types", n);
    const auto& axes = get(t, "axes", 3 * n);
    const auto& rot = get(t, "rotations", 9 * n);
    const auto& tr = get(t, "translations", 3 * n);
    const auto& mass = get(t, "masses", n);
    const auto& lev = get(t, "levers", 3 * n);
    const auto& iner = get(t, "inertias", 9 * n);
    const auto& arm = get(t, "armature", n);
    for (int i = 0; i < n; ++i) {
      dqa::JointSpec& j = spec.joints[i];
      j.type = static_cast<dqa::JointType>(static_cast<int>(types[i]));
      j.axis = Eigen::Map<const dqa::Vec3>(axes.data() + 3 * i);
      fill(j.rotation, rot, 9 * i);
      j.translation = Eigen::Map<const dqa::Vec3>(tr.data() + 3 * i);
      j.mass = mass[i];
      j.lever = Eigen::Map<const dqa::Vec3>(lev.data() + 3 * i);
      fill(j.inertia, iner, 9 * i);
      j.armature = arm[i];
    }
    spec.gravity = Eigen::Map<const dqa::Vec3>(get(t, "gravity", 3).data());
    fill(spec.effector_rotation, get(t, "effector_rotation", 9));
    spec.effector_translation = Eigen::Map<const dqa::Vec3>(get(t, "effector_translation", 3).data());
    dqa::RobotModel<7> robot(spec);
    ModelPart model{robot};

    // the admittance and the inner loop
    dqa::Mat12 ad;
    dqa::Mat12x6 bd;
    dqa::Mat6x12 a_low;
    dqa::Mat6 m_inv;
    fill(ad, get(t, "ad", 144));
    fill(bd, get(t, "bd", 72));
    fill(a_low, get(t, "a_low", 72));
    fill(m_inv, get(t, "m_inv", 36));
    dqa::Admittance adm(ad, bd, a_low, m_inv);
    adm.reset(Eigen::Map<const dqa::Vec12>(get(t, "adm_state", 12).data()),
              Eigen::Map<const dqa::Vec8>(get(t, "adm_x_c", 8).data()), num(t, "adm_sign"));
    dqa::InnerParams<7> ip(n);
    ip.kind = static_cast<dqa::InnerKind>(static_cast<int>(num(t, "kind")));
    ip.Ts = pc.Ts;
    ip.kp = Eigen::Map<const dqa::VecN<7>>(get(t, "kp", n).data());
    ip.kd = Eigen::Map<const dqa::VecN<7>>(get(t, "kd", n).data());
    ip.ki = Eigen::Map<const dqa::VecN<7>>(get(t, "ki", n).data());
    ip.integral_limit = Eigen::Map<const dqa::Vec8>(get(t, "integral_limit", 8).data());
    const auto& pinv = get(t, "pinv", 3);
    ip.pinv = dqa::PinvOptions{pinv[0], pinv[1], pinv[2]};
    ip.null_space_damping = num(t, "null_space_damping");
    ip.alpha = num(t, "alpha");
    ip.L = Eigen::Map<const dqa::VecN<7>>(get(t, "L", n).data());
    ip.Lambda = Eigen::Map<const dqa::VecN<7>>(get(t, "Lambda", n).data());
    ip.fig3 = num(t, "fig3") != 0.0;
    ip.conditioning = num(t, "conditioning") != 0.0;
    ip.rate_limit = num(t, "rate_limit");
    ip.clip_to_region = num(t, "clip_to_region") != 0.0;
    dqa::InnerLoop<7> inner(ip, Eigen::Map<const dqa::VecN<7>>(get(t, "a_hat", n).data()));
    dqa::VecN<7> tau_max = Eigen::Map<const dqa::VecN<7>>(pc.tau_max.data());
    dqa::ClosedLoop<7> control(adm, inner, tau_max);
    std::vector<std::int64_t> sat(n, 0);
    control.set_saturation_counts(sat.data());

    // run_trial's start: reset, reading 0 (noise row 0), the guard's first check
    const auto& normals = get(t, "normals", 0);
    const int cols = static_cast<int>(num(t, "normals_cols"));
    if (normals.size() != static_cast<size_t>(T * cols)) throw std::runtime_error("normals: need steps x normals_cols");
    plant.reset(get(t, "q0", n).data());
    plant.measure();
    sensor.read(d, cols ? normals.data() : nullptr);
    if (guard.read(sensor.q().data(), sensor.wrench().data(), 0) & (dqa::kEncoderFault | dqa::kFtFault))
      throw std::runtime_error("the first reading is implausible");
    std::vector<double> rows(static_cast<size_t>(T) * control.width());
    dqa::TrialBuffers b;
    b.steps = T;
    b.rows = rows.data();
    b.row_width = control.width();
    b.normals = normals.data();
    b.normals_cols = cols;
    b.x_d_const = Eigen::Map<const dqa::Vec8>(get(t, "x_d", 8).data());
    dqa::Trial<7, dqa::MujocoPlant, dqa::SensorModel<7>, dqa::SensorGuard<7>, dqa::BackwardDifference<7>, ModelPart,
               dqa::ClosedLoop<7>, dqa::JointMonitor<7>>
        trial(plant, sensor, guard, est, model, control, monitor, b);
    trial.start(guard.q_out().data(), guard.w_out().data());
    const auto t0 = std::chrono::steady_clock::now();
    if (hooks.before) hooks.before();
    trial.run(T);
    if (hooks.after) hooks.after();
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    std::printf("status %d stop_step %lld rows %lld\n", static_cast<int>(trial.stop()),
                static_cast<long long>(trial.stop_step()), static_cast<long long>(trial.rows()));
    const double* last = rows.data() + (trial.rows() ? trial.rows() - 1 : 0) * control.width();  // the last row
    std::printf("q_true");  // of the last row: the true state at its step
    for (int i = 0; i < n; ++i) std::printf(" %.17g", trial.rows() ? last[2 * n + i] : NAN);
    std::printf("\nx");  // of the last row
    for (int i = 0; i < 8; ++i) std::printf(" %.17g", trial.rows() ? last[5 * n + i] : NAN);
    std::printf("\nq_final");  // the true state after the last step
    for (int i = 0; i < n; ++i) std::printf(" %.17g", trial.q_true()[i]);
    const double us = trial.rows() ? 1e6 * wall / static_cast<double>(trial.rows()) : 0.0;
    std::printf("\nus_per_step %.3f rtf %.1f\n", us, us > 0 ? 1e6 * pc.Ts / us : 0.0);
    mj_deleteData(d);
    mj_deleteModel(m);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "closed_loop_mujoco: %s\n", e.what());
    return 2;
  }
  return 0;
}

#ifndef DQA_EXAMPLE_NO_MAIN
int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s INPUT_DIR\n", argv[0]);
    return 2;
  }
  return run_example(argv[1]);
}
#endif

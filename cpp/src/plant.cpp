// The MuJoCo testbed plant (plant.hpp): the same calls and arithmetic as
// dqadmittance.sim.mujoco_plant.MujocoPlant (compiled with fp-contract off: no fused multiply-adds, as NumPy).
#pragma GCC optimize("fp-contract=off")
#include "dqadmittance/plant.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace dqa {

double PushProfile::scale(double time) const {
  // WrenchProfile.scale, operation for operation (Python evaluates left to right)
  const double u = time - t;
  if (u < 0 || time >= end) return 0.0;
  switch (kind) {
    case Step:
      return 1.0;
    case Ramp: {
      const double r = u / rise;
      return 1.0 < r ? 1.0 : r;  // min(u / rise, 1.0)
    }
    case Sine:
      return std::sin(2.0 * M_PI * freq * u);
    default:
      return std::sin(M_PI * u / width);
  }
}

MujocoPlant::MujocoPlant(mjModel* m, mjData* d, MujocoPlantConfig cfg) : m_(m), d_(d), cfg_(std::move(cfg)) {
  if (m_ == nullptr || d_ == nullptr) throw std::invalid_argument("MujocoPlant: null mjModel or mjData");
  if (mj_version() != mjVERSION_HEADER)
    throw std::invalid_argument("MujocoPlant: libmujoco " + std::to_string(mj_version()) + " differs from the headers " +
                                std::to_string(mjVERSION_HEADER) + " the core was built against");
  const int n = cfg_.n;
  if (n < 1 || n > m_->nq || n > m_->nv || n > m_->nu)
    throw std::invalid_argument("MujocoPlant: n = " + std::to_string(n) + " exceeds the model's nq/nv/nu");
  if (static_cast<int>(cfg_.tau_max.size()) != n) throw std::invalid_argument("MujocoPlant: tau_max must have n values");
  for (double v : cfg_.tau_max)
    if (!(v > 0) || !std::isfinite(v)) throw std::invalid_argument("MujocoPlant: tau_max must be positive and finite");
  if (cfg_.substeps < 1) throw std::invalid_argument("MujocoPlant: substeps must be >= 1");
  if (!(cfg_.Ts > 0)) throw std::invalid_argument("MujocoPlant: Ts must be > 0");
  if (cfg_.site < 0 || cfg_.site >= m_->nsite) throw std::invalid_argument("MujocoPlant: bad sensor site id");
  if (cfg_.tool < 0 || cfg_.tool >= m_->nbody) throw std::invalid_argument("MujocoPlant: bad tool body id");
  const PayloadSchedule& p = cfg_.payload;
  if (p.body >= 0 && (p.body >= m_->nbody || p.geom < 0 || p.geom >= m_->ngeom))
    throw std::invalid_argument("MujocoPlant: bad payload body or geom id");
  for (const PushProfile& q : cfg_.pushes)
    if (q.kind < PushProfile::Step || q.kind > PushProfile::Impulse)
      throw std::invalid_argument("MujocoPlant: bad push kind " + std::to_string(q.kind));
}

void MujocoPlant::set_state(std::int64_t steps, int attached, bool forwarded, std::int64_t push_step) {
  steps_ = steps;
  attached_ = attached;
  forwarded_ = forwarded;
  push_step_ = push_step;
}

void MujocoPlant::sync_payload() {
  const PayloadSchedule& p = cfg_.payload;
  if (p.body < 0) return;
  const int want = (p.k_on <= steps_ && steps_ < p.k_off) ? 1 : 0;
  if (want == attached_) return;
  forwarded_ = false;
  m_->body_mass[p.body] = want ? p.mass : 0.0;
  for (int i = 0; i < 3; ++i) m_->body_inertia[3 * p.body + i] = want ? p.inertia[i] : 0.0;
  m_->geom_rgba[4 * p.geom + 3] = want ? 1.0f : 0.0f;
  attached_ = want;
}

void MujocoPlant::apply_pushes() {
  // total_wrench(pushes, t): the base-frame and the effector-frame sums
  const double t = static_cast<double>(steps_) * cfg_.Ts;
  double wb[6] = {0, 0, 0, 0, 0, 0}, we[6] = {0, 0, 0, 0, 0, 0};
  for (const PushProfile& p : cfg_.pushes) {
    const double s = p.scale(t);
    if (s != 0.0) {
      double* w = p.effector ? we : wb;
      for (int i = 0; i < 6; ++i) w[i] += s * p.fm[i];
    }
  }
  mj_kinematics(m_, d_);
  const double* R = d_->site_xmat + 9 * cfg_.site;  // sensor (effector) frame → world
  double rf[3], rm[3];
  mju_mulMatVec3(rf, R, we);
  mju_mulMatVec3(rm, R, we + 3);
  double f[3], tq[3], arm[3];
  for (int i = 0; i < 3; ++i) {
    f[i] = wb[i] + rf[i];
    tq[i] = wb[3 + i] + rm[i];
    arm[i] = d_->site_xpos[3 * cfg_.site + i] - d_->xipos[3 * cfg_.tool + i];
  }
  // np.cross(arm, f): (a1 b2 − a2 b1, a2 b0 − a0 b2, a0 b1 − a1 b0)
  const double c[3] = {arm[1] * f[2] - arm[2] * f[1], arm[2] * f[0] - arm[0] * f[2], arm[0] * f[1] - arm[1] * f[0]};
  double* x = d_->xfrc_applied + 6 * cfg_.tool;
  for (int i = 0; i < 3; ++i) {
    x[i] = f[i];
    x[3 + i] = tq[i] + c[i];
  }
  mju_mulMatTVec3(push_wrench_, R, f);
  mju_mulMatTVec3(push_wrench_ + 3, R, tq);
  push_step_ = steps_;
}

void MujocoPlant::reset(const double* q0, const double* dq0) {
  mj_resetData(m_, d_);
  push_step_ = -1;
  forwarded_ = false;
  for (int i = 0; i < m_->nq; ++i) d_->qpos[i] = q0[i];
  for (int i = 0; i < m_->nv; ++i) d_->qvel[i] = dq0 ? dq0[i] : 0.0;
  steps_ = 0;
  attached_ = -1;
  sync_payload();
  mj_forward(m_, d_);
  for (int i = 0; i < cfg_.n; ++i) {
    const double hi = cfg_.tau_max[i], v = d_->qfrc_bias[i];
    d_->ctrl[i] = v < -hi ? -hi : (v > hi ? hi : v);  // np.clip
  }
}

void MujocoPlant::measure() {
  sync_payload();
  if (!cfg_.pushes.empty()) apply_pushes();
  const int flags = m_->opt.disableflags;
  m_->opt.disableflags = flags & ~static_cast<int>(mjDSBL_SENSOR);
  mj_forward(m_, d_);
  m_->opt.disableflags = flags;
  forwarded_ = true;
}

int MujocoPlant::unstable_warnings() const {
  const int w[3] = {mjWARN_BADQACC, mjWARN_BADQPOS, mjWARN_BADQVEL};
  int bits = 0;
  for (int i = 0; i < 3; ++i)
    if (d_->warning[w[i]].number) bits |= 1 << i;
  return bits;
}

PlantStatus MujocoPlant::apply(const double* tau, double* tau_out) {
  const int n = cfg_.n;
  for (int i = 0; i < n; ++i) {  // clip_finite
    const double v = tau[i];
    if (!std::isfinite(v)) return PlantStatus::NonFiniteTorque;
    const double hi = cfg_.tau_max[i];
    tau_out[i] = v > hi ? hi : (v < -hi ? -hi : v);
  }
  sync_payload();
  if (!cfg_.pushes.empty() && push_step_ != steps_) apply_pushes();  // apply() without measure() first
  for (int i = 0; i < n; ++i) d_->ctrl[i] = tau_out[i];
  int rest = cfg_.substeps;
  if (forwarded_) {
    // mj_step without recomputing what measure()'s mj_forward did for this state
    mj_checkPos(m_, d_);
    mj_checkVel(m_, d_);
    mj_forwardSkip(m_, d_, mjSTAGE_VEL, 1);
    mj_checkAcc(m_, d_);
    switch (m_->opt.integrator) {
      case mjINT_EULER:
        mj_Euler(m_, d_);
        break;
      case mjINT_RK4:
        mj_RungeKutta(m_, d_, 4);
        break;
      default:  // mjINT_IMPLICIT, mjINT_IMPLICITFAST
        mj_implicit(m_, d_);
        break;
    }
    --rest;
  }
  for (int i = 0; i < rest; ++i) mj_step(m_, d_);
  forwarded_ = false;
  ++steps_;
  return unstable_warnings() ? PlantStatus::Unstable : PlantStatus::Ok;
}

}  // namespace dqa

#pragma once
// The MuJoCo testbed plant of the compiled core: what dqadmittance.sim.mujoco_plant.MujocoPlant
// does with MuJoCo in measure() / apply() / true_state() / reset(), on the SAME mjModel/mjData
// (the Python plant's, passed by pointer: mujoco.MjModel._address / MjData._address; the core
// links the libmujoco of the mujoco wheel, checked by mj_version() == mjVERSION_HEADER), with the
// same MuJoCo calls in the same order and the same arithmetic, so that both give bit-identical
// qpos, qvel and sensordata for the same torques (tests/sim/test_core_plant.py):
//
//   measure():  payload schedule; pushes into xfrc_applied of the tool body (mj_kinematics first);
//               mj_forward with the sensors enabled (they are disabled in every other pass).
//               The sensor model (encoders, F/T reading, noise, low-pass) is not here: it reads
//               qpos(), site_xmat(), sensordata() afterwards (the testbed kernels).
//   apply(τ):   τ clipped to ±τ_max (a non-finite τ is refused), payload schedule, pushes if no
//               measure() came first, ctrl = τ held over `substeps` physics steps; the first
//               sub-step reuses measure()'s position and velocity stages (mj_checkPos,
//               mj_checkVel, mj_forwardSkip(mjSTAGE_VEL, 1), mj_checkAcc, the integrator: the
//               operations of mj_step), then mj_step for the rest; MuJoCo's BADQPOS / BADQVEL /
//               BADQACC warning counters report an unstable simulation.
//
// Pushes (dqadmittance.tasks.wrench_profile): each profile's factor s(t) is evaluated here (the
// same expressions as WrenchProfile.scale, libm's sin), summed per frame as total_wrench, and
// applied at the tool body's centre of mass in world coordinates,
//   f = w_b,f + R w_e,f,   τ_com = w_b,m + R w_e,m + (p_site − p_com) × f,
// R the sensor site's rotation (mju_mulMatVec3 / mju_mulMatTVec3, as the Python plant calls them);
// push_wrench() is the applied wrench [Rᵀ f; Rᵀ τ] in the sensor frame [N, N m].
//
// Real-time shape: every buffer is sized in the constructor; measure() and apply() allocate
// nothing and throw nothing (they return a PlantStatus).
#include <mujoco/mujoco.h>

#include <cstdint>
#include <vector>

namespace dqa {

/// One push profile (dqadmittance.tasks.wrench_profile.WrenchProfile), SI units.
struct PushProfile {
  enum Kind : int { Step = 0, Ramp = 1, Sine = 2, Impulse = 3 };
  int kind = Step;
  double t = 0.0;        ///< start [s]
  double end = 0.0;      ///< zero from here on [s] (inf: never); impulse: t + width
  bool effector = false; ///< components in the effector frame (else the base frame)
  double rise = 1.0;     ///< ramp rise time [s]
  double freq = 1.0;     ///< sine frequency [Hz]
  double width = 0.1;    ///< impulse width [s]
  double fm[6] = {0, 0, 0, 0, 0, 0};  ///< [f; m] [N, N m] about the effector origin
  /// WrenchProfile.scale(t): the wrench is scale(t) · [f; m].
  double scale(double time) const;
};

/// The payload's schedule (MujocoPlant._sync_payload): attached for k_on ≤ k < k_off.
struct PayloadSchedule {
  int body = -1;   ///< payload body id (-1: no payload)
  int geom = -1;   ///< its box geom (drawn only while attached)
  double mass = 0.0;
  double inertia[3] = {0, 0, 0};
  std::int64_t k_on = 0, k_off = 0;
};

/// Everything of the testbed the plant needs besides the mjModel (ids and addresses in it).
struct MujocoPlantConfig {
  int n = 7;                    ///< arm joints: qpos[0:n], qvel[0:n], ctrl[0:n]
  int substeps = 5;             ///< physics steps per control period (Ts / timestep)
  double Ts = 0.005;            ///< control period [s]
  std::vector<double> tau_max;  ///< motor limits [N m] (n)
  int site = -1;                ///< the F/T sensor site
  int tool = -1;                ///< the tool body (pushes go into its xfrc_applied)
  PayloadSchedule payload;
  std::vector<PushProfile> pushes;
};

enum class PlantStatus : int {
  Ok = 0,
  NonFiniteTorque = 1,  ///< apply(): τ not finite; nothing applied, the state untouched
  Unstable = 2,         ///< apply(): MuJoCo's BADQPOS / BADQVEL / BADQACC counter is set
};

/// The testbed plant on a borrowed mjModel / mjData (not owned; they must outlive it).
/// The model is written only by the payload schedule (body_mass, body_inertia, geom_rgba)
/// and by measure() flipping mjDSBL_SENSOR for its one forward pass, as the Python plant does.
class MujocoPlant {
 public:
  MujocoPlant(mjModel* m, mjData* d, MujocoPlantConfig cfg);

  /// MujocoPlant.reset(q0, dq0): mj_resetData, qpos/qvel, payload schedule, mj_forward, and
  /// ctrl = clip(qfrc_bias, ±τ_max) (the arm held still until the first apply()).
  void reset(const double* q0, const double* dq0 = nullptr);
  /// The plant's bookkeeping as the Python plant holds it (to continue its trial):
  /// steps done, payload attached (-1: not yet synced, 0, 1), measure()'s forward pass still
  /// current, the step the pushes were last set for (-1: none).
  void set_state(std::int64_t steps, int attached, bool forwarded, std::int64_t push_step);

  /// The MuJoCo part of MujocoPlant.measure() (header). Never fails.
  void measure();
  /// MujocoPlant.apply(tau) (header); tau_out (n) receives the applied (clipped) torque.
  PlantStatus apply(const double* tau, double* tau_out);

  // state and readings (views into mjData, valid until the next measure()/apply())
  const double* qpos() const { return d_->qpos; }
  const double* qvel() const { return d_->qvel; }
  const double* site_xmat() const { return d_->site_xmat + 9 * cfg_.site; }
  const double* sensordata() const { return d_->sensordata; }
  const double* push_wrench() const { return push_wrench_; }
  /// bit i set: warning (mjWARN_BADQACC, mjWARN_BADQPOS, mjWARN_BADQVEL)[i] has fired
  int unstable_warnings() const;

  std::int64_t steps() const { return steps_; }
  double time() const { return static_cast<double>(steps_) * cfg_.Ts; }
  int attached() const { return attached_; }
  bool forwarded() const { return forwarded_; }
  std::int64_t push_step() const { return push_step_; }
  int n() const { return cfg_.n; }
  const MujocoPlantConfig& config() const { return cfg_; }
  mjModel* model() const { return m_; }
  mjData* data() const { return d_; }

 private:
  void sync_payload();
  void apply_pushes();

  mjModel* m_;
  mjData* d_;
  MujocoPlantConfig cfg_;
  std::int64_t steps_ = 0;
  int attached_ = -1;
  bool forwarded_ = false;
  std::int64_t push_step_ = -1;
  double push_wrench_[6] = {0, 0, 0, 0, 0, 0};
};

}  // namespace dqa

#pragma once
// The simulated testbed's sensor model (dqadmittance.sim.mujoco_plant.MujocoPlant.measure):
// encoders (white noise, then quantisation) and the 6-axis F/T sensor read from MuJoCo's
// `force` + `torque` sensor pair at the flange site, with the tool's weight removed, a bias,
// white noise and a first-order low-pass.
//
// Real-time shape: every buffer is sized at construction; read() allocates nothing, throws
// nothing and cannot fail (non-finite readings are passed on: the SensorGuard judges them).
// Noise: the caller passes the standard normal draws of the reading (the Python plant draws
// them from its seeded NumPy Generator in blocks of rows; a C++ loop passes row k of a
// pre-drawn block), so the numbers do not depend on which side runs the model.
// The arithmetic is that of the NumPy/Numba reference, operation for operation (the logs of
// the two are bit-identical; the sources are compiled with fp-contract off).
#include <mujoco/mujoco.h>

#include "dqadmittance/types.hpp"

namespace dqa {

/// The wrench of the environment on the effector in the sensor (flange) frame, the tool's
/// weight removed (MujocoPlant's module docstring):
///   ς = −[f_s; τ_s] − [Rᵀ m_tool g;  c × Rᵀ m_tool g],  c = (0, 0, tool_com_z).
/// site_xmat: the sensor site's rotation (site → world), 9 doubles row-major (MuJoCo's
/// `d->site_xmat + 9 * site`); force, torque: 3 doubles each (`d->sensordata + adr` of the
/// force and torque sensors) [N], [N m]; tool_weight: m_tool g in the world frame [N];
/// tool_com_z: the tool's CoM on the flange z axis [m]. w: out, [f; m] [N, N m].
void ft_wrench(const double* site_xmat, const double* force, const double* torque, const Vec3& tool_weight,
               double tool_com_z, Vec6& w);

/// Constant parameters of SensorModel (TestbedConfig's sensor fields; SI units).
struct SensorParams {
  double encoder_noise = 0.0;       ///< encoder white-noise std σ_e [rad] (0: none), added before quantisation
  double encoder_resolution = 0.0;  ///< encoder quantisation step [rad] (0: none)
  Vec3 tool_weight = Vec3::Zero();  ///< m_tool g in the world frame [N]
  double tool_com_z = 0.0;          ///< the tool's CoM height on the flange z axis [m]
  Vec6 ft_bias = Vec6::Zero();      ///< F/T bias [f; m] [N, N m], sensor frame
  Vec6 ft_std = Vec6::Zero();       ///< F/T white-noise std per channel [N, N m]
  double ft_alpha = 0.0;            ///< F/T low-pass pole exp(−2π f_c Ts) in [0, 1] (0: no filter)
  int site = 0;                     ///< MuJoCo id of the sensor site (for read(const mjData*, ...))
  int force_adr = 0;                ///< sensordata address of the `force` sensor (3 values)
  int torque_adr = 0;               ///< sensordata address of the `torque` sensor (3 values)
};

/// One reading of the encoders and the F/T sensor per control step.
///   q_i = res · rint((qpos_i + σ_e n_i) / res)                        (each step only if σ_e, res > 0)
///   w   = ς + bias + σ ⊙ n_{k..k+5}                                  (ς: ft_wrench; noise if any σ > 0)
///   w   ← α w_{prev} + (1 − α) w                                     (if α > 0, from the second reading)
/// normals: normals_per_reading() standard normal draws, the n encoder ones first (only when
/// σ_e > 0), then the 6 F/T ones (only when some σ > 0); may be null when that count is 0.
/// N: joints (7, or Eigen::Dynamic with n given at construction); the arm's joints are
/// qpos[0..n) (the testbed model has exactly the arm's hinge joints).
template <int N>
class SensorModel {
 public:
  /// Throws std::invalid_argument on n < 1 (or n ≠ N for fixed N), negative noise or
  /// resolution, α outside [0, 1], negative addresses.
  SensorModel(int n, const SensorParams& params);

  int n() const { return n_; }
  const SensorParams& params() const { return p_; }
  /// how many standard normal draws read() consumes (n + 6, n, 6 or 0)
  int normals_per_reading() const { return n_normals_; }

  /// Restart the low-pass: the next reading initialises it (MujocoPlant.reset).
  void reset() { filter_started_ = false; }

  /// One reading from raw arrays: qpos (≥ n), site_xmat (9, row-major), sensordata (MuJoCo's,
  /// indexed by force_adr / torque_adr). Results in q(), wrench(), true_wrench().
  void read(const double* qpos, const double* site_xmat, const double* sensordata, const double* normals);
  /// One reading from MuJoCo's data after mj_forward (sensors evaluated): d->qpos,
  /// d->site_xmat + 9 site, d->sensordata.
  void read(const mjData* d, const double* normals) {
    read(d->qpos, d->site_xmat + 9 * p_.site, d->sensordata, normals);
  }

  const VecN<N>& q() const { return q_; }           ///< encoder reading [rad] (n)
  const Vec6& wrench() const { return w_; }          ///< F/T reading [N, N m], sensor frame
  const Vec6& true_wrench() const { return w_true_; }  ///< noise-free, unfiltered, unbiased ς
  const Vec6& filter_state() const { return w_filt_; }
  bool filter_started() const { return filter_started_; }

 private:
  int n_, n_normals_;
  SensorParams p_;
  bool noisy_ft_;
  bool filter_started_ = false;
  VecN<N> q_;
  Vec6 w_, w_true_, w_filt_;
};

extern template class SensorModel<7>;
extern template class SensorModel<Eigen::Dynamic>;

}  // namespace dqa

#pragma once
// The testbed's safety checks (dqadmittance.sim.safety) and the plant's motor limit:
//  * clip_finite — the plant's own torque limit (MujocoPlant.apply);
//  * JointMonitor — the true joint state after each period (Safety.check): divergence
//    (non-finite state, a speed beyond speed_bound_factor × q̇_max), the optional speed
//    reflex, and the joint-limit / over-speed counters;
//  * SensorGuard — scheduled sensor-fault injection and the plausibility checks of every
//    encoder and F/T channel, holding an implausible channel at its last good value for at
//    most hold_max readings (SensorGuard.read).
// Nothing here allocates or throws after construction: a step returns a code, and the
// information the Python side words its DivergenceError / SafetyStopError / SensorFaultError
// with (the joint, its speed ratio; the channel, its value, why, how long it was held).
// The torque saturation of the control step (Safety.filter) is not here: it is part of the
// control step's core.
#include <cstdint>
#include <vector>

#include "dqadmittance/types.hpp"

namespace dqa {

/// τ clipped to ±τ_max into out (n doubles each, N m). Returns false, with out filled only up
/// to the first non-finite entry, if τ is not finite (the plant refuses it: DivergenceError).
bool clip_finite(int n, const double* tau, const double* tau_max, double* out);

/// What JointMonitor::check found (in this order of precedence).
enum class MonitorStatus : int {
  Ok = 0,
  NonFinite = 1,    ///< q or q̇ not finite: diverged ("non-finite joint state"); nothing counted
  SpeedBound = 2,   ///< |q̇_j| / q̇_max,j > speed_bound_factor: diverged (over-speed counted)
  SpeedReflex = 3,  ///< |q̇_j| > q̇_max,j with the speed reflex on: safety stop (over-speed counted)
};

/// Joint-state monitor of one trial (Safety.check). Counters since reset().
template <int N>
class JointMonitor {
 public:
  /// q_min < q_max [rad], qd_max > 0 [rad/s] (n each); speed_bound_factor > 0; limit_margin
  /// [rad]: "at a joint limit" is within it. Throws std::invalid_argument otherwise.
  JointMonitor(const Eigen::Ref<const Eigen::VectorXd>& q_min, const Eigen::Ref<const Eigen::VectorXd>& q_max,
               const Eigen::Ref<const Eigen::VectorXd>& qd_max, double speed_bound_factor, bool speed_reflex,
               double limit_margin);

  int n() const { return static_cast<int>(q_min_.size()); }
  void reset();
  /// Check the true state q [rad], q̇ [rad/s] (n doubles each). Updates max_speed_ratio,
  /// overspeed_steps (ratio > 1) and, when Ok, limit_steps.
  MonitorStatus check(const double* q, const double* dq);

  double ratio() const { return ratio_; }  ///< last check's max_i |q̇_i| / q̇_max,i (finite joints)
  int joint() const { return joint_; }     ///< its joint (0-based; 0 if all are at rest)
  bool at_limit() const { return at_limit_; }
  std::int64_t overspeed_steps() const { return overspeed_steps_; }
  std::int64_t limit_steps() const { return limit_steps_; }
  double max_speed_ratio() const { return max_speed_ratio_; }
  double speed_bound_factor() const { return factor_; }
  bool speed_reflex() const { return reflex_; }

 private:
  VecN<N> q_min_, q_max_, inv_qd_max_;
  double factor_, margin_;
  bool reflex_;
  double ratio_ = 0.0, max_speed_ratio_ = 0.0;
  int joint_ = 0;
  bool at_limit_ = false;
  std::int64_t overspeed_steps_ = 0, limit_steps_ = 0;
};

/// Kinds of scheduled sensor faults (dqadmittance.sim.safety.SensorFault.kind).
enum class FaultKind : int { FtSpike = 0, FtDropout = 1, FtBiasStep = 2, EncoderGlitch = 3, EncoderFreeze = 4 };

/// One scheduled fault: active for the readings k_start ≤ k < k_end (SensorFault.window);
/// channel: joint 0..n−1 or F/T channel 0..5 (fx fy fz mx my mz), −1: all; magnitude: added
/// [rad, N or N m] (spike, bias step, glitch), unused for a dropout (NaN) or a freeze (held at
/// the value of reading k_start).
struct FaultWindow {
  FaultKind kind = FaultKind::FtSpike;
  std::int64_t k_start = 0, k_end = 0;
  int channel = -1;
  double magnitude = 0.0;
};

/// Bits of SensorGuard::read's result.
enum GuardBits : unsigned {
  kEncoderHeld = 1,   ///< some encoder channel was held at its last good value
  kFtHeld = 2,        ///< some F/T channel was held
  kEncoderFault = 4,  ///< the encoders failed: SensorFaultError (see encoder_event())
  kFtFault = 8,       ///< the F/T sensor failed (see ft_event())
  kInjected = 16,     ///< some scheduled fault was active at this reading
};

/// Why a channel is implausible.
enum class Implausible : int { None = 0, NonFinite = 1, OutOfRange = 2, Jump = 3 };

/// The first implausible channel of one sensor in a reading, or the one that failed it.
struct ChannelEvent {
  int channel = 0;          ///< joint index or F/T channel 0..5
  double value = 0.0;       ///< its reading (faults injected)
  Implausible why = Implausible::None;
  int held_before = 0;      ///< consecutive readings it had been held for
};

/// Per-channel plausibility bounds: 4 × (n + 6), columns the n encoders then fx..mz; rows
/// lower bound, upper bound, change per period, margin [rad; N, N m]. A channel is
/// implausible if non-finite, outside [lower, upper], or (once the sensor has a good value)
/// farther from its last good value than (held + 1) × change + margin.
using GuardLimits = Eigen::Matrix<double, 4, Eigen::Dynamic>;

/// Fault injection and plausibility checks of one trial (SensorGuard.read).
template <int N>
class SensorGuard {
 public:
  static constexpr int C = N == Eigen::Dynamic ? Eigen::Dynamic : N + 6;  ///< channels
  /// n joints; limits 4 × (n + 6) (GuardLimits); hold_max ≥ 0: readings a channel may be held
  /// for; faults: the trial's schedule (copied). Throws std::invalid_argument on bad sizes,
  /// kinds or channels.
  SensorGuard(int n, const Eigen::Ref<const Eigen::MatrixXd>& limits, int hold_max, const std::vector<FaultWindow>& faults);

  int n() const { return n_; }
  int hold_max() const { return hold_max_; }
  /// Forget the good values, hold counts and frozen values (a new trial).
  void reset();
  /// Reading k (the control step): q [rad] (n), w [N, N m] (6). Injects the faults active at
  /// k, checks the encoders then the F/T channels; returns GuardBits (0: passed on unchanged).
  /// The readings passed on (faulted, held) are q_out(), w_out(); on a held or failed sensor
  /// its event is encoder_event() / ft_event() (reset to zeros by each read).
  unsigned read(const double* q, const double* w, std::int64_t k);

  const VecN<N>& q_out() const { return q_out_; }
  const Vec6& w_out() const { return w_out_; }
  const ChannelEvent& encoder_event() const { return event_[0]; }
  const ChannelEvent& ft_event() const { return event_[1]; }
  /// last plausible value per channel (n encoders, then 6 F/T)
  const VecN<C>& good() const { return good_; }
  const GuardLimits& limits() const { return lim_; }

 private:
  template <class Out>
  void check(Out& out, int at, int size, bool& seen, bool& any_held, bool& fault, ChannelEvent& ev);

  int n_, hold_max_;
  GuardLimits lim_;
  std::vector<FaultWindow> faults_;
  Eigen::Matrix<double, Eigen::Dynamic, N> frozen_;  // faults × n
  VecN<C> good_;
  Eigen::Matrix<std::int64_t, C, 1> held_;
  bool seen_q_ = false, seen_w_ = false;
  VecN<N> q_out_;
  Vec6 w_out_;
  ChannelEvent event_[2];
};

extern template class JointMonitor<7>;
extern template class JointMonitor<Eigen::Dynamic>;
extern template class SensorGuard<7>;
extern template class SensorGuard<Eigen::Dynamic>;

}  // namespace dqa

#pragma once
// The whole trial loop of dqadmittance.sim.trial.run_trial in C++ (issue 12, item 3): T control
// steps of period Ts, each
//   k ≥ 1: plant.measure() (MuJoCo part: payload, pushes, forward pass with sensors), the push
//          wrench logged, the sensor model's reading (encoders, F/T; noise row k of a table of
//          standard normal draws), the sensor guard (faults injected, implausible channels held;
//          a failed sensor stops the trial: "sensor_fault" at step k);
//   the estimator (q, q̇ by backward difference), the model terms at (q, q̇), one control step
//   (admittance, inner loop, saturation, log row k; a non-finite input/torque stops the trial:
//   "diverged" at step k, row k not logged), then the plant holds τ over the period (MuJoCo
//   unstable: "diverged" at step k + 1) and the monitor checks the new true state (non-finite or
//   beyond the speed bound: "diverged", the speed reflex: "safety_stop", both at step k + 1;
//   rows 0..k logged). Row k's q_true is the true state at t_k, before the step.
// The statuses, stop steps and counters are those of run_trial's fused loop (tests/sim/
// test_core_trial.py compares whole logs). The reference x_d(t_k), ẋ_d, ẍ_d is a table
// precomputed by the caller (a trajectory) or one constant pose with zero derivatives.
//
// Generic over its parts, held by reference (their state is the trial's: readable between
// run() calls and after the trial). Requirements (the core's own classes satisfy them):
//   Plant      MujocoPlant (plant.hpp): measure(); apply(const double* τ, double* τ_out) →
//              PlantStatus; qpos(), qvel(), push_wrench(), steps(), data() (const mjData*).
//   Sensor     SensorModel<N> (sensors.hpp): read(const mjData*, const double* normals);
//              q() (VecN), wrench() (Vec6).
//   Guard      SensorGuard<N> (safety.hpp): unsigned read(const double* q, const double* w, k)
//              → bits 1 encoder held, 2 F/T held, 4 encoder failed, 8 F/T failed (16 injected);
//              q_out(), w_out(), encoder_event(), ft_event() (.channel, .value, .why,
//              .held_before), good() (n encoders then 6 F/T).
//   Estimator  BackwardDifference<N> (estimator.hpp): update(const double* q); q(), dq().
//   Model      a callable-like object: Status terms(q, q̇, Terms<N>&) (RobotModel<N>, model.hpp).
//   Control    ClosedLoop<N> (closed_loop.hpp): Status step(q, q̇, q_true, wrench, x_d, ẋ_d, ẍ_d,
//              terms, τ_out, clipped, row) writing the log row of width width().
//   Monitor    JointMonitor<N> (safety.hpp): check(const double* q, const double* q̇) → 0 ok,
//              1 non-finite, 2 beyond the speed bound, 3 speed reflex (MonitorStatus); joint().
// Real-time shape: every buffer is the caller's (log rows, tables) or sized at construction;
// run() allocates nothing and throws nothing.
#include <cstdint>
#include <cstring>

#include "dqadmittance/plant.hpp"
#include "dqadmittance/types.hpp"

namespace dqa {

/// Why a trial stopped (None: it ran all its steps, or is still running).
enum class TrialStop : int {
  None = 0,
  SensorFault = 1,    ///< the guard failed a sensor at step k ("sensor_fault")
  BadInput = 2,       ///< the control step refused a non-finite input (Status::BadInput), step k
  BadWrench = 3,      ///< ... a non-finite wrench (Status::BadWrench), step k
  BadTorque = 4,      ///< ... a non-finite / overflowing torque (Status::BadTorque), step k
  PlantTorque = 5,    ///< the plant refused a non-finite torque (PlantStatus::NonFiniteTorque), step k
  PlantUnstable = 6,  ///< MuJoCo's BADQPOS / BADQVEL / BADQACC (PlantStatus::Unstable), step k + 1
  StateNonFinite = 7, ///< the monitor: non-finite true state, step k + 1
  SpeedBound = 8,     ///< the monitor: a speed beyond the divergence bound, step k + 1
  SpeedReflex = 9,    ///< the monitor: the speed reflex ("safety_stop"), step k + 1
};

/// A held reading of one sensor (SensorGuard.first_events of the Python guard).
struct HeldEvent {
  std::int64_t step = 0;
  int sensor = 0;  ///< 0 encoders, 1 F/T
  int channel = 0;
  double value = 0.0;
  int why = 0;     ///< 1 non-finite, 2 out of range, 3 jump
};

/// The caller's buffers and the reference of one trial (all row-major; not owned).
struct TrialBuffers {
  std::int64_t steps = 0;                ///< T
  double* rows = nullptr;                ///< (T, row_width) log rows (Control's layout)
  int row_width = 0;
  double* push_log = nullptr;            ///< (T, 6) the applied push per step, or null; row 0 is the caller's
  const double* normals = nullptr;       ///< (T, normals_cols): row k = the draws of reading k (may be null if 0 cols)
  int normals_cols = 0;
  const double* x_d = nullptr;           ///< (T, 8) x_d(t_k), or null: x_d_const
  const double* x_d_dot = nullptr;       ///< (T, 8) with x_d
  const double* x_d_ddot = nullptr;      ///< (T, 8) with x_d
  Vec8 x_d_const = Vec8::Zero();         ///< the constant target (vec8) when x_d is null
};

template <int N, class Plant, class Sensor, class Guard, class Estimator, class Model, class Control, class Monitor>
class Trial {
 public:
  static constexpr int kMaxListed = 20;  ///< SensorGuard.MAX_LISTED

  Trial(Plant& plant, Sensor& sensor, Guard& guard, Estimator& estimator, Model& model, Control& control,
        Monitor& monitor, const TrialBuffers& buffers)
      : plant_(plant), sensor_(sensor), guard_(guard), estimator_(estimator), model_(model), control_(control),
        monitor_(monitor), buf_(buffers), n_(plant.n()), terms_(plant.n()), q_(plant.n()), dq_(plant.n()), q_meas_(plant.n()), q_true_(plant.n()),
        dq_true_(plant.n()), tau_(plant.n()), tau_out_(plant.n()), stop_q_(plant.n()), stop_dq_(plant.n()),
        stop_tau_(plant.n()) {
    zero_d_.setZero();
    stop_x_.setZero();
    stop_w_.setZero();
  }

  /// Begin at step 0 with the reading the guard passed on for it (q [rad] (n), w (6)), the
  /// true state of the plant as it is now.
  void start(const double* q0, const double* w0) {
    for (int i = 0; i < n_; ++i) q_meas_[i] = q0[i];
    for (int i = 0; i < 6; ++i) w_meas_[i] = w0[i];
    read_true_state();
    k_ = 0;
    rows_ = 0;
    measures_ = 0;
    stop_ = TrialStop::None;
    stop_step_ = -1;
  }

  /// Run at most `max_steps` further steps (fewer if the trial ends); returns how many ran.
  std::int64_t run(std::int64_t max_steps) {
    std::int64_t done = 0;
    while (done < max_steps && !finished()) {
      step();
      ++done;
    }
    return done;
  }

  bool finished() const { return stop_ != TrialStop::None || k_ >= buf_.steps; }
  std::int64_t rows() const { return rows_; }            ///< log rows written (the trial's steps)
  std::int64_t measures() const { return measures_; }    ///< plant readings taken (steps k ≥ 1 begun)
  TrialStop stop() const { return stop_; }
  std::int64_t stop_step() const { return stop_step_; }  ///< -1 while none
  std::int64_t saturated_steps() const { return saturated_steps_; }
  bool last_saturated() const { return last_saturated_; }
  std::int64_t sensor_events() const { return events_; }  ///< held readings (per sensor)
  std::int64_t encoder_held() const { return held_[0]; }
  std::int64_t ft_held() const { return held_[1]; }
  int listed() const { return listed_; }
  const HeldEvent& event(int i) const { return first_[i]; }
  // what the stop step saw (for the wording of the error)
  const VecN<N>& stop_q() const { return stop_q_; }
  const VecN<N>& stop_dq() const { return stop_dq_; }
  const Vec8& stop_x() const { return stop_x_; }
  const Vec6& stop_wrench() const { return stop_w_; }
  const VecN<N>& stop_tau() const { return stop_tau_; }
  int stop_sensor() const { return stop_sensor_; }       ///< SensorFault: 0 encoders, 1 F/T
  double stop_good() const { return stop_good_; }        ///< SensorFault: the channel's last good value
  const VecN<N>& q_true() const { return q_true_; }
  const VecN<N>& dq_true() const { return dq_true_; }

 private:
  void read_true_state() {
    const double* qp = plant_.qpos();
    const double* qv = plant_.qvel();
    for (int i = 0; i < n_; ++i) {
      q_true_[i] = qp[i];
      dq_true_[i] = qv[i];
    }
  }

  void halt(TrialStop why, std::int64_t step) {
    stop_ = why;
    stop_step_ = step;
  }

  // SensorGuard.read's handling of the bits: encoders first, then F/T; a failed sensor stops
  bool guard_events(unsigned bits, std::int64_t k) {
    for (int s = 0; s < 2; ++s) {
      const unsigned held_bit = s == 0 ? 1u : 2u, fault_bit = s == 0 ? 4u : 8u;
      if (!(bits & (held_bit | fault_bit))) continue;
      const auto& ev = s == 0 ? guard_.encoder_event() : guard_.ft_event();
      if (bits & fault_bit) {
        stop_sensor_ = s;
        stop_good_ = guard_.good()[(s == 0 ? 0 : n_) + ev.channel];
        halt(TrialStop::SensorFault, k);
        return false;
      }
      ++events_;
      ++held_[s];
      if (listed_ < kMaxListed) {
        HeldEvent& e = first_[listed_++];
        e.step = k;
        e.sensor = s;
        e.channel = ev.channel;
        e.value = ev.value;
        e.why = static_cast<int>(ev.why);
      }
    }
    return true;
  }

  void step() {
    const std::int64_t k = k_;
    if (k) {
      plant_.measure();
      ++measures_;
      if (buf_.push_log) std::memcpy(buf_.push_log + 6 * k, plant_.push_wrench(), 6 * sizeof(double));
      sensor_.read(plant_.data(), buf_.normals_cols ? buf_.normals + k * buf_.normals_cols : nullptr);
      const unsigned bits = guard_.read(sensor_.q().data(), sensor_.wrench().data(), k);
      if (bits && !guard_events(bits, k)) return;
      q_meas_ = guard_.q_out();
      w_meas_ = guard_.w_out();
    }
    estimator_.update(q_meas_.data());
    q_ = estimator_.q();  // copies: the parts may hold another size type (VecN<Dynamic>)
    dq_ = estimator_.dq();
    const VecN<N>& q = q_;
    const VecN<N>& dq = dq_;
    model_.terms(q, dq, terms_);  // a refused (non-finite) input is the control step's to report
    const Vec8 *xd, *xdd, *xddd;
    if (buf_.x_d) {
      xd_ = Eigen::Map<const Vec8>(buf_.x_d + 8 * k);
      xdd_ = Eigen::Map<const Vec8>(buf_.x_d_dot + 8 * k);
      xddd_ = Eigen::Map<const Vec8>(buf_.x_d_ddot + 8 * k);
      xd = &xd_, xdd = &xdd_, xddd = &xddd_;
    } else {
      xd = &buf_.x_d_const, xdd = &zero_d_, xddd = &zero_d_;
    }
    bool clipped = false;
    const Status s = control_.step(q, dq, q_true_, w_meas_, *xd, *xdd, *xddd, terms_, tau_, clipped,
                                   buf_.rows + k * buf_.row_width);
    if (s != Status::Ok) {
      stop_q_ = q;
      stop_dq_ = dq;
      stop_x_ = terms_.x;
      stop_w_ = w_meas_;
      stop_tau_ = tau_;
      halt(s == Status::BadWrench ? TrialStop::BadWrench : s == Status::BadTorque ? TrialStop::BadTorque
                                                                                    : TrialStop::BadInput,
           k);
      return;
    }
    last_saturated_ = clipped;
    if (clipped) ++saturated_steps_;
    rows_ = k + 1;
    k_ = k + 1;
    const PlantStatus ps = plant_.apply(tau_.data(), tau_out_.data());
    if (ps != PlantStatus::Ok) {
      stop_tau_ = tau_;
      halt(ps == PlantStatus::NonFiniteTorque ? TrialStop::PlantTorque : TrialStop::PlantUnstable, plant_.steps());
      return;
    }
    read_true_state();
    const int ms = static_cast<int>(monitor_.check(q_true_.data(), dq_true_.data()));
    if (ms) halt(ms == 1 ? TrialStop::StateNonFinite : ms == 2 ? TrialStop::SpeedBound : TrialStop::SpeedReflex, k + 1);
  }

  Plant& plant_;
  Sensor& sensor_;
  Guard& guard_;
  Estimator& estimator_;
  Model& model_;
  Control& control_;
  Monitor& monitor_;
  TrialBuffers buf_;
  int n_;
  Terms<N> terms_;
  VecN<N> q_, dq_, q_meas_, q_true_, dq_true_, tau_, tau_out_, stop_q_, stop_dq_, stop_tau_;
  Vec6 w_meas_ = Vec6::Zero(), stop_w_;
  Vec8 xd_, xdd_, xddd_, zero_d_, stop_x_;
  std::int64_t k_ = 0, rows_ = 0, measures_ = 0, stop_step_ = -1;
  TrialStop stop_ = TrialStop::None;
  std::int64_t saturated_steps_ = 0, events_ = 0, held_[2] = {0, 0};
  bool last_saturated_ = false;
  int listed_ = 0;
  HeldEvent first_[kMaxListed];
  int stop_sensor_ = 0;
  double stop_good_ = 0.0;
};

}  // namespace dqa

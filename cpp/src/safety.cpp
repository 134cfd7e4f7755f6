// clip_finite, JointMonitor, SensorGuard (safety.hpp): the reference's arithmetic and order.
#pragma GCC optimize("fp-contract=off")
#include "dqadmittance/safety.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace dqa {

bool clip_finite(int n, const double* tau, const double* tau_max, double* out) {
  for (int i = 0; i < n; ++i) {
    const double v = tau[i];
    if (!std::isfinite(v)) return false;
    const double hi = tau_max[i];
    out[i] = v > hi ? hi : (v < -hi ? -hi : v);
  }
  return true;
}

// -- JointMonitor ---------------------------------------------------------------------------

template <int N>
JointMonitor<N>::JointMonitor(const Eigen::Ref<const Eigen::VectorXd>& q_min, const Eigen::Ref<const Eigen::VectorXd>& q_max,
                              const Eigen::Ref<const Eigen::VectorXd>& qd_max, double speed_bound_factor, bool speed_reflex,
                              double limit_margin)
    : factor_(speed_bound_factor), margin_(limit_margin), reflex_(speed_reflex) {
  const Eigen::Index n = q_min.size();
  if (n < 1 || (N != Eigen::Dynamic && n != N) || q_max.size() != n || qd_max.size() != n)
    throw std::invalid_argument("JointMonitor: q_min, q_max and qd_max must have the same size n (n = N)");
  if (!q_min.allFinite() || !q_max.allFinite() || !(q_min.array() < q_max.array()).all())
    throw std::invalid_argument("JointMonitor: q_min < q_max required (finite)");
  if (!qd_max.allFinite() || !(qd_max.array() > 0.0).all())
    throw std::invalid_argument("JointMonitor: qd_max must be positive and finite");
  if (!(speed_bound_factor > 0.0) || !std::isfinite(speed_bound_factor))
    throw std::invalid_argument("JointMonitor: speed_bound_factor must be > 0 and finite");
  if (!std::isfinite(limit_margin)) throw std::invalid_argument("JointMonitor: limit_margin must be finite");
  q_min_ = q_min;
  q_max_ = q_max;
  inv_qd_max_.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) inv_qd_max_[i] = 1.0 / qd_max[i];
  reset();
}

template <int N>
void JointMonitor<N>::reset() {
  ratio_ = max_speed_ratio_ = 0.0;
  joint_ = 0;
  at_limit_ = false;
  overspeed_steps_ = limit_steps_ = 0;
}

template <int N>
MonitorStatus JointMonitor<N>::check(const double* q, const double* dq) {
  const int n = static_cast<int>(q_min_.size());
  bool finite = true;
  double ratio = 0.0;
  int worst = 0;
  bool at_limit = false;
  for (int i = 0; i < n; ++i) {
    if (!(std::isfinite(q[i]) && std::isfinite(dq[i]))) {
      finite = false;
      continue;
    }
    const double r = std::abs(dq[i]) * inv_qd_max_[i];
    if (r > ratio) {
      ratio = r;
      worst = i;
    }
    if (q[i] <= q_min_[i] + margin_ || q[i] >= q_max_[i] - margin_) at_limit = true;
  }
  ratio_ = ratio;
  joint_ = worst;
  at_limit_ = at_limit;
  if (!finite) return MonitorStatus::NonFinite;
  if (ratio > max_speed_ratio_) max_speed_ratio_ = ratio;
  if (ratio > 1.0) {
    ++overspeed_steps_;
    if (ratio > factor_) return MonitorStatus::SpeedBound;
    if (reflex_) return MonitorStatus::SpeedReflex;
  }
  if (at_limit) ++limit_steps_;
  return MonitorStatus::Ok;
}

// -- SensorGuard ----------------------------------------------------------------------------

template <int N>
SensorGuard<N>::SensorGuard(int n, const Eigen::Ref<const Eigen::MatrixXd>& limits, int hold_max,
                            const std::vector<FaultWindow>& faults)
    : n_(n), hold_max_(hold_max), faults_(faults) {
  if (n < 1 || (N != Eigen::Dynamic && n != N))
    throw std::invalid_argument("SensorGuard: n = " + std::to_string(n) + " joints is not allowed here");
  if (limits.rows() != 4 || limits.cols() != n + 6)
    throw std::invalid_argument("SensorGuard: limits must be 4 x (n + 6), got " + std::to_string(limits.rows()) + " x " +
                                std::to_string(limits.cols()));
  if (hold_max < 0) throw std::invalid_argument("SensorGuard: hold_max must be >= 0");
  for (const FaultWindow& f : faults_) {
    const int kind = static_cast<int>(f.kind);
    if (kind < 0 || kind > 4) throw std::invalid_argument("SensorGuard: unknown fault kind " + std::to_string(kind));
    const int size = (f.kind == FaultKind::EncoderGlitch || f.kind == FaultKind::EncoderFreeze) ? n : 6;
    if (f.channel < -1 || f.channel >= size)
      throw std::invalid_argument("SensorGuard: fault channel " + std::to_string(f.channel) + " out of range");
    if (!std::isfinite(f.magnitude)) throw std::invalid_argument("SensorGuard: fault magnitude must be finite");
  }
  lim_ = limits;
  frozen_.resize(static_cast<Eigen::Index>(faults_.size()), n);
  good_.resize(n + 6);
  held_.resize(n + 6);
  q_out_.resize(n);
  reset();
}

template <int N>
void SensorGuard<N>::reset() {
  frozen_.setZero();
  good_.setZero();
  held_.setZero();
  seen_q_ = seen_w_ = false;
  q_out_.setZero();
  w_out_.setZero();
  event_[0] = event_[1] = ChannelEvent();
}

template <int N>
template <class Out>
void SensorGuard<N>::check(Out& out, int at, int size, bool& seen_flag, bool& any_held, bool& fault, ChannelEvent& ev) {
  const bool seen = seen_flag;
  bool recorded = false;
  any_held = fault = false;
  for (int c = 0; c < size; ++c) {
    const int i = at + c;
    const double v = out[c];
    Implausible why = Implausible::None;
    if (!std::isfinite(v))
      why = Implausible::NonFinite;
    else if (v < lim_(0, i) || v > lim_(1, i))
      why = Implausible::OutOfRange;
    else if (seen && std::abs(v - good_[i]) > static_cast<double>(held_[i] + 1) * lim_(2, i) + lim_(3, i))
      why = Implausible::Jump;
    if (why == Implausible::None) {
      held_[i] = 0;
      good_[i] = v;
      continue;
    }
    const bool stop = !seen || held_[i] >= hold_max_;
    if (!recorded || (stop && !fault)) {  // the first implausible channel, or the one that stops
      ev.channel = c;
      ev.value = v;
      ev.why = why;
      ev.held_before = static_cast<int>(held_[i]);
      recorded = true;
    }
    if (stop) {
      fault = true;
    } else {
      held_[i] += 1;
      out[c] = good_[i];
      any_held = true;
    }
  }
  seen_flag = true;
}

template <int N>
unsigned SensorGuard<N>::read(const double* q, const double* w, std::int64_t k) {
  const int n = n_;
  unsigned code = 0;
  for (int i = 0; i < n; ++i) q_out_[i] = q[i];
  for (int i = 0; i < 6; ++i) w_out_[i] = w[i];
  const Eigen::Index nf = static_cast<Eigen::Index>(faults_.size());
  for (Eigen::Index f = 0; f < nf; ++f) {
    const FaultWindow& fw = faults_[static_cast<std::size_t>(f)];
    if (k < fw.k_start || k >= fw.k_end) continue;
    code |= kInjected;
    const int ch = fw.channel;
    const double mag = fw.magnitude;
    if (fw.kind == FaultKind::EncoderGlitch || fw.kind == FaultKind::EncoderFreeze) {
      const int lo = ch < 0 ? 0 : ch, hi = ch < 0 ? n : ch + 1;
      for (int i = lo; i < hi; ++i) {
        if (fw.kind == FaultKind::EncoderGlitch) {
          q_out_[i] += mag;
        } else {
          if (k == fw.k_start) frozen_(f, i) = q_out_[i];
          q_out_[i] = frozen_(f, i);
        }
      }
    } else {
      const int lo = ch < 0 ? 0 : ch, hi = ch < 0 ? 6 : ch + 1;
      for (int i = lo; i < hi; ++i) {
        if (fw.kind == FaultKind::FtDropout)
          w_out_[i] = std::numeric_limits<double>::quiet_NaN();
        else
          w_out_[i] += mag;
      }
    }
  }
  event_[0] = event_[1] = ChannelEvent();
  bool held = false, fault = false;
  check(q_out_, 0, n, seen_q_, held, fault, event_[0]);
  if (held) code |= kEncoderHeld;
  if (fault) code |= kEncoderFault;
  check(w_out_, n, 6, seen_w_, held, fault, event_[1]);
  if (held) code |= kFtHeld;
  if (fault) code |= kFtFault;
  return code;
}

template class JointMonitor<7>;
template class JointMonitor<Eigen::Dynamic>;
template class SensorGuard<7>;
template class SensorGuard<Eigen::Dynamic>;

}  // namespace dqa

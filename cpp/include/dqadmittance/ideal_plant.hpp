#pragma once
// The ideal plant of the compiled core (dqadmittance.sim.ideal.IdealPlant): the exact model
// M q̈ + C q̇ + g = τ (armature included; Pinocchio's ABA, LOCAL convention as the Python call),
// no friction, no noise, integrated by classic RK4 with `substeps` fixed steps per period,
// torque held over the period (not clipped: the ideal plant has no motor limit), with the
// expressions of the NumPy reference in the same order (h = Ts / substeps):
//   q₂ = q + (0.5 h) q̇,  v₂ = q̇ + (0.5 h) a₁,  q₃ = q + (0.5 h) v₂,  v₃ = q̇ + (0.5 h) a₂,
//   q₄ = q + h v₃,  v₄ = q̇ + h a₃,
//   q ← q + (h/6) (((q̇ + 2 v₂) + 2 v₃) + v₄),  q̇ ← q̇ + (h/6) (((a₁ + 2 a₂) + 2 a₃) + a₄).
// No pushes and no external wrench (those trials stay in Python: the Python plant maps them
// through NumPy's BLAS, whose last bits a C++ loop cannot reproduce). Its sensor (IdealSensor)
// reads q exactly and a zero wrench.
// Real-time shape: buffers sized at construction; apply() allocates nothing and throws nothing.
#include <pinocchio/multibody/fwd.hpp>

#include <cstdint>
#include <memory>

#include "dqadmittance/plant.hpp"
#include "dqadmittance/types.hpp"

namespace dqa {

template <int N>
class IdealPlant {
 public:
  /// model: the plant's Pinocchio model (copied; e.g. RobotModel<N>::pinocchio_model() of the
  /// plant's robot and armature); Ts [s] > 0; substeps ≥ 1. Throws std::invalid_argument.
  IdealPlant(const pinocchio::Model& model, double Ts, int substeps);
  ~IdealPlant();
  IdealPlant(const IdealPlant&) = delete;
  IdealPlant& operator=(const IdealPlant&) = delete;

  /// IdealPlant.reset(q0, dq0) (dq0 null: at rest).
  void reset(const double* q0, const double* dq0 = nullptr);
  /// Continue from a state (steps done, q, q̇), as the Python plant holds it.
  void set_state(std::int64_t steps, const double* q, const double* dq);
  /// Nothing to do: the reading is the state (IdealSensor).
  void measure() {}
  /// Hold τ over one period (RK4, header); tau_out = τ. Always PlantStatus::Ok (a non-finite
  /// τ gives a non-finite state, which the monitor reports, as in Python).
  PlantStatus apply(const double* tau, double* tau_out);

  int n() const { return n_; }
  const double* qpos() const { return q_.data(); }
  const double* qvel() const { return dq_.data(); }
  const double* push_wrench() const { return zero6_; }
  std::int64_t steps() const { return steps_; }
  double time() const { return static_cast<double>(steps_) * Ts_; }
  const IdealPlant& data() const { return *this; }  ///< what its sensor reads

 private:
  const Eigen::VectorXd& acc(const VecN<N>& q, const VecN<N>& v, const VecN<N>& tau);  // Data::ddq

  struct Impl;
  std::unique_ptr<Impl> impl_;
  int n_, substeps_;
  double Ts_, h_;
  std::int64_t steps_ = 0;
  VecN<N> q_, dq_, tau_, q2_, v2_, q3_, v3_, q4_, v4_, a1_, a2_, a3_, a4_;
  double zero6_[6] = {0, 0, 0, 0, 0, 0};
};

/// The ideal plant's sensor: q exactly, a zero wrench (IdealPlant.measure without pushes).
template <int N>
class IdealSensor {
 public:
  explicit IdealSensor(int n) : q_(VecN<N>::Zero(n)) {}
  void read(const IdealPlant<N>& plant, const double* /*normals*/) {
    for (int i = 0; i < plant.n(); ++i) q_[i] = plant.qpos()[i];
  }
  const VecN<N>& q() const { return q_; }
  const Vec6& wrench() const { return w_; }

 private:
  VecN<N> q_;
  Vec6 w_ = Vec6::Zero();
};

extern template class IdealPlant<7>;
extern template class IdealPlant<Eigen::Dynamic>;

}  // namespace dqa

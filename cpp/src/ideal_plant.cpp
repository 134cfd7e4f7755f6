// The ideal plant (ideal_plant.hpp): RK4 on Pinocchio's ABA with the NumPy reference's
// expressions (compiled with fp-contract off: no fused multiply-adds, as NumPy).
#pragma GCC optimize("fp-contract=off")
#include "dqadmittance/ideal_plant.hpp"

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/multibody.hpp>

#include <stdexcept>

namespace dqa {

template <int N>
struct IdealPlant<N>::Impl {
  pinocchio::Model model;
  pinocchio::Data data;
  explicit Impl(const pinocchio::Model& m) : model(m), data(m) {}
};

template <int N>
IdealPlant<N>::IdealPlant(const pinocchio::Model& model, double Ts, int substeps)
    : impl_(std::make_unique<Impl>(model)), n_(model.nv), substeps_(substeps), Ts_(Ts),
      h_(Ts / static_cast<double>(substeps)) {
  if (model.nq != model.nv || n_ < 1) throw std::invalid_argument("IdealPlant: the model must have nq = nv >= 1");
  if (N != Eigen::Dynamic && n_ != N) throw std::invalid_argument("IdealPlant: the model's joint count differs from N");
  if (!(Ts > 0)) throw std::invalid_argument("IdealPlant: Ts must be > 0");
  if (substeps < 1) throw std::invalid_argument("IdealPlant: substeps must be >= 1");
  for (VecN<N>* v : {&q_, &dq_, &tau_, &q2_, &v2_, &q3_, &v3_, &q4_, &v4_, &a1_, &a2_, &a3_, &a4_})
    *v = VecN<N>::Zero(n_);
}

template <int N>
IdealPlant<N>::~IdealPlant() = default;

template <int N>
void IdealPlant<N>::reset(const double* q0, const double* dq0) {
  for (int i = 0; i < n_; ++i) {
    q_[i] = q0[i];
    dq_[i] = dq0 ? dq0[i] : 0.0;
  }
  steps_ = 0;
}

template <int N>
void IdealPlant<N>::set_state(std::int64_t steps, const double* q, const double* dq) {
  reset(q, dq);
  steps_ = steps;
}

template <int N>
const Eigen::VectorXd& IdealPlant<N>::acc(const VecN<N>& q, const VecN<N>& v, const VecN<N>& tau) {
  pinocchio::aba(impl_->model, impl_->data, q, v, tau, pinocchio::Convention::LOCAL);
  return impl_->data.ddq;  // a reference into Data: copied by the caller before the next call
}

template <int N>
PlantStatus IdealPlant<N>::apply(const double* tau, double* tau_out) {
  for (int i = 0; i < n_; ++i) {
    tau_out[i] = tau[i];
    tau_[i] = tau[i] + 0.0;  // Python: tau + (the zero external torque)
  }
  const double h = h_, c = 0.5 * h, s = h / 6.0;
  for (int j = 0; j < substeps_; ++j) {
    a1_ = acc(q_, dq_, tau_);
    q2_ = q_ + c * dq_;
    v2_ = dq_ + c * a1_;
    a2_ = acc(q2_, v2_, tau_);
    q3_ = q_ + c * v2_;
    v3_ = dq_ + c * a2_;
    a3_ = acc(q3_, v3_, tau_);
    q4_ = q_ + h * v3_;
    v4_ = dq_ + h * a3_;
    a4_ = acc(q4_, v4_, tau_);
    q_ = q_ + s * (((dq_ + 2.0 * v2_) + 2.0 * v3_) + v4_);
    dq_ = dq_ + s * (((a1_ + 2.0 * a2_) + 2.0 * a3_) + a4_);
  }
  ++steps_;
  return PlantStatus::Ok;
}

template class IdealPlant<7>;
template class IdealPlant<Eigen::Dynamic>;

}  // namespace dqa

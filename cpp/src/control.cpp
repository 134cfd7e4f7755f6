// The control laws of the core, instantiated for N = 7 (fixed size) and N = Eigen::Dynamic.
#include <cmath>

#include "dqadmittance/closed_loop.hxx"

namespace dqa {

bool saturate(const double* tau, const double* tau_max, int n, double* out, std::int64_t* per_joint, bool& finite) {
  finite = true;
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(tau[i])) finite = false;
  if (!finite) {
    for (int i = 0; i < n; ++i) out[i] = tau[i];
    return false;
  }
  bool any = false;
  for (int i = 0; i < n; ++i) {
    const double v = tau[i], hi = tau_max[i];
    if (v > hi) {
      out[i] = hi;
    } else if (v < -hi) {
      out[i] = -hi;
    } else {
      out[i] = v;
      continue;
    }
    any = true;
    if (per_joint) ++per_joint[i];
  }
  return any;
}

template class PosePinv<7>;
template class PosePinv<Eigen::Dynamic>;
template class InnerLoop<7>;
template class InnerLoop<Eigen::Dynamic>;
template class ClosedLoop<7>;
template class ClosedLoop<Eigen::Dynamic>;

}  // namespace dqa

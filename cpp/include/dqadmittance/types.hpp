#pragma once
// Shared types of the compiled core.
//
// Sizes: N is the number of joints. The built-in arms are instantiated with N = 7 (fixed-size
// Eigen types, no heap); N = Eigen::Dynamic serves any other serial arm (a URDF), with every
// buffer sized once at construction so that step() still does not allocate.
// Frames and units follow the Python reference (dqadmittance.model, dqadmittance.admittance):
// base frame, SI units (rad, rad/s, N, N m), vec8 = (w, x, y, z | w', x', y', z') of a unit dual
// quaternion, wrenches ordered [moment; force] or as stated where used.
#include <Eigen/Core>

namespace dqa {

template <int N>
using VecN = Eigen::Matrix<double, N, 1>;
template <int N>
using MatN = Eigen::Matrix<double, N, N>;
template <int N>
using Mat8N = Eigen::Matrix<double, 8, N>;
using Vec8 = Eigen::Matrix<double, 8, 1>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec4 = Eigen::Matrix<double, 4, 1>;
using Vec3 = Eigen::Matrix<double, 3, 1>;

/// Outcome of a step. Nothing in a step throws: a step reports one of these and leaves the
/// state it documents as untouched.
enum class Status : int {
  Ok = 0,
  BadWrench = 1,   ///< the wrench reading is not finite (nothing updated)
  BadInput = 2,    ///< q, x or an inner loop input is not finite (inner state untouched)
  BadTorque = 3,   ///< a non-finite torque, or one whose squared norm overflows (not applied)
};

/// The model terms of one control step at (q, q̇) (dqadmittance.model.RobotModel.terms):
/// pose x (vec8), pose Jacobian J (8×N) and its time derivative J̇, joint-space inertia M
/// (symmetric, armature included), Coriolis matrix C (C q̇ the Coriolis/centrifugal torque),
/// gravity torque g [N m].
template <int N>
struct Terms {
  Vec8 x;
  Mat8N<N> J, J_dot;
  MatN<N> M, C;
  VecN<N> g;
  explicit Terms(int n = N) : J(8, n), J_dot(8, n), M(n, n), C(n, n), g(n) {}
};

}  // namespace dqa

#pragma once
// The model terms of one control step (dqadmittance.model.RobotModel.terms) in C++: the unit
// DQ pose x of the effector, its 8×N pose Jacobian J and J̇ (Pinocchio's WORLD frame Jacobian
// through the DQ maps of dqadmittance.robots.dq_pinocchio), and the joint-space dynamics M, C,
// g (Pinocchio's crba, computeCoriolisMatrix, computeGeneralizedGravity).
//
// The Pinocchio model is built here from plain data (ModelSpec) that Python exports from its
// pin.Model (dqadmittance.robots.core_model.model_spec): Pinocchio's Python objects cannot be
// passed to nanobind. Same joint types, same order, the exported numbers copied bit for bit,
// so that the C++ and Python models compute the same numbers (tested equal to round-off; the
// dynamics bit-identical, since both run the same explicitly instantiated Pinocchio code).
//
// Frames and units: base frame throughout, SI (rad, rad/s, m, kg, kg m², N m).
// vec8 = (w, x, y, z | w', x', y', z') of x = r + ε ½ p r (dqrobotics' order and sign).
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <pinocchio/multibody/fwd.hpp>  // pinocchio::Model, pinocchio::Data (declarations only)

#include "dqadmittance/types.hpp"

namespace dqa {

/// Joint types of a serial revolute arm (Pinocchio's JointModelRX/RY/RZ/RevoluteUnaligned).
enum class JointType : int { RX = 0, RY = 1, RZ = 2, RevoluteUnaligned = 3 };

/// One joint of the chain and the body it carries, as Pinocchio's model holds them.
struct JointSpec {
  JointType type = JointType::RZ;
  /// Axis in the joint's own frame (RevoluteUnaligned only; unit; ignored for RX/RY/RZ).
  Vec3 axis = Vec3::UnitZ();
  /// Placement of this joint's frame (at q = 0) in the previous joint's frame (the base frame
  /// for the first joint): model.jointPlacements[i] = (rotation, translation [m]).
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Vec3 translation = Vec3::Zero();
  /// Body inertia in the joint frame, Pinocchio's Inertia convention: mass [kg], lever = the
  /// centre of mass [m] in the joint frame, rotational inertia [kg m²] about the centre of
  /// mass (axes of the joint frame), symmetric 3×3 (model.inertias[i]).
  double mass = 0.0;
  Vec3 lever = Vec3::Zero();
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
  /// Reflected rotor inertia [kg m²], added to M's diagonal (model.armature[i]).
  double armature = 0.0;
  std::string name;
};

/// A serial chain of revolute joints (joint i's parent is joint i − 1) and its effector frame,
/// which rides on the last joint.
struct ModelSpec {
  std::vector<JointSpec> joints;
  /// Gravity acceleration in the base frame [m/s²] (model.gravity.linear; angular part zero).
  Vec3 gravity = Vec3(0.0, 0.0, -9.81);
  /// Placement of the effector frame in the last joint's frame (model.frames[fid].placement).
  Eigen::Matrix3d effector_rotation = Eigen::Matrix3d::Identity();
  Vec3 effector_translation = Vec3::Zero();
  std::string name = "arm";
};

/// The model terms of a serial revolute arm with N joints (N = 7: fixed-size Eigen; N =
/// Eigen::Dynamic: any n ≥ 1, sized once at construction). Owns its pinocchio::Model, its
/// pinocchio::Data and every scratch buffer: terms() and kinematics() do not allocate and do
/// not throw. Not thread-safe (one object per thread: the Data is shared by all calls).
///
/// The DQ route (dqadmittance.robots.dq_pinocchio, its module docstring):
///   J = ½ H⁻(x) S J_w,   J̇ = ½ H⁻(ẋ) S J_w + ½ H⁻(x) S J̇_w,   ẋ = J q̇,
/// J_w, J̇_w Pinocchio's frame Jacobian of the effector and its time variation in WORLD
/// (rows [v; ω], v the velocity of the body point at the base origin), S puts ω in rows 1–3
/// and v in rows 5–7. The sign of x is that of the chain product r = c₁ e₁(q₁) ⋯ cₙ eₙ(qₙ) c_f
/// (e_i = cos(q_i/2) + sin(q_i/2) a_i, c the joint and effector placements' rotations as
/// Eigen quaternions): dqrobotics' sign for a DH arm, continuous in q.
template <int N>
class RobotModel {
 public:
  /// Builds the Pinocchio model (addJoint, appendBodyToJoint, addFrame in the spec's order).
  /// Throws std::invalid_argument for an empty chain, N = 7 with another joint count,
  /// non-finite numbers, a non-unit axis, a negative mass or armature.
  explicit RobotModel(const ModelSpec& spec);
  ~RobotModel();
  RobotModel(RobotModel&&) noexcept;  // a moved-from model may only be destroyed or assigned
  RobotModel& operator=(RobotModel&&) noexcept;
  RobotModel(const RobotModel&) = delete;
  RobotModel& operator=(const RobotModel&) = delete;

  /// Number of joints n.
  int n() const { return n_; }

  /// Every term at (q [rad], q̇ [rad/s]), both size n, base frame: out.x = vec8 of the
  /// effector's unit DQ pose (the spec's effector frame, e.g. the flange), out.J (8×n) with
  /// vec8 ẋ = J q̇, out.J_dot (8×n) = dJ/dt along q̇, out.M (n×n, symmetric, armature
  /// included; the paper's eq. 19) [kg m²], out.C (n×n; C q̇ the Coriolis and centrifugal
  /// torque) [N m s], out.g (n) the gravity torque [N m] (M q̈ + C q̇ + g = τ). `out` must be
  /// sized for n (Terms<N>(n)). Bit-identical to dqadmittance's Python route (tested).
  /// Pinocchio calls, in this order on one Data (as dqadmittance.model.RobotModel._raw_terms):
  /// computeJointJacobiansTimeVariation, updateFramePlacement, getFrameJacobian,
  /// getFrameJacobianTimeVariation (WORLD), crba (upper triangle, then symmetrised),
  /// computeCoriolisMatrix, computeGeneralizedGravity.
  /// Returns Status::BadInput (out untouched) if q or q̇ is not finite or of the wrong size.
  Status terms(const Eigen::Ref<const VecN<N>>& q, const Eigen::Ref<const VecN<N>>& dq, Terms<N>& out);

  /// Only x, J, J̇ (the first four Pinocchio calls of terms()); same contract.
  Status kinematics(const Eigen::Ref<const VecN<N>>& q, const Eigen::Ref<const VecN<N>>& dq, Vec8& x, Mat8N<N>& J,
                    Mat8N<N>& J_dot);

  /// The effector frame's WORLD Jacobian J_w (6×n, rows [v; ω]) and its time variation
  /// J̇_w as left by the last terms()/kinematics() call.
  const Eigen::Matrix<double, 6, Eigen::Dynamic>& frame_jacobian() const;
  const Eigen::Matrix<double, 6, Eigen::Dynamic>& frame_jacobian_dot() const;
  /// The spec the model was built from.
  const ModelSpec& spec() const;
  /// The Pinocchio model built from the spec (the effector frame is frame_id()), and the Data
  /// that terms() works in: other algorithms may use it between calls (terms() recomputes
  /// everything it reads; after terms(), data.M holds crba's upper triangle only).
  const pinocchio::Model& pinocchio_model() const;
  pinocchio::Data& pinocchio_data();
  std::size_t frame_id() const;

  struct Impl;  // the Pinocchio model, data and scratch (model.cpp)

 private:
  int n_;
  std::unique_ptr<Impl> impl_;
};

extern template class RobotModel<7>;
extern template class RobotModel<Eigen::Dynamic>;

}  // namespace dqa

// RobotModel<N>: the Pinocchio model built from a ModelSpec, and the per-step model terms
// (model.hpp). The Pinocchio algorithms are the library's explicitly instantiated ones
// (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION, libpinocchio_default): they take
// Eigen::Ref<const VectorXd> configurations and Matrix6x Jacobians, which is what is passed.
#include "dqadmittance/model.hpp"

#include <cmath>
#include <stdexcept>
#include <utility>

#include <Eigen/Geometry>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/multibody/joint.hpp>

namespace dqa {

namespace {

using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using RefConstVec = Eigen::Ref<const Eigen::VectorXd>;

bool finite(const Eigen::Ref<const Eigen::MatrixXd>& a) { return a.allFinite(); }

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}

void check_rotation(const Eigen::Matrix3d& R, const std::string& what) {
  require(finite(R), what + ": rotation must be finite");
  require((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <= 1e-9 && R.determinant() > 0.0,
          what + ": not a rotation matrix (orthonormal, det +1)");
}

void check_spec(const ModelSpec& spec, int N) {
  const int n = static_cast<int>(spec.joints.size());
  require(n >= 1, "the model needs at least one joint");
  require(N == Eigen::Dynamic || n == N,
          "this model type is for " + std::to_string(N) + " joints, got " + std::to_string(n));
  for (int i = 0; i < n; ++i) {
    const JointSpec& j = spec.joints[i];
    const std::string what = "joint " + std::to_string(i + 1) + (j.name.empty() ? "" : " (" + j.name + ")");
    require(j.type == JointType::RX || j.type == JointType::RY || j.type == JointType::RZ ||
                j.type == JointType::RevoluteUnaligned,
            what + ": unknown joint type");
    if (j.type == JointType::RevoluteUnaligned) {
      require(j.axis.allFinite() && std::abs(j.axis.norm() - 1.0) <= 1e-9, what + ": the axis must be a unit vector");
    }
    check_rotation(j.rotation, what + " placement");
    require(j.translation.allFinite(), what + ": placement translation must be finite");
    require(std::isfinite(j.mass) && j.mass >= 0.0, what + ": mass must be finite and >= 0");
    require(j.lever.allFinite() && finite(j.inertia), what + ": centre of mass and inertia must be finite");
    require((j.inertia - j.inertia.transpose()).cwiseAbs().maxCoeff() <= 1e-12 * (1.0 + j.inertia.cwiseAbs().maxCoeff()),
            what + ": the rotational inertia must be symmetric");
    require(std::isfinite(j.armature) && j.armature >= 0.0, what + ": armature must be finite and >= 0");
  }
  require(spec.gravity.allFinite(), "gravity must be finite");
  check_rotation(spec.effector_rotation, "effector placement");
  require(spec.effector_translation.allFinite(), "effector placement translation must be finite");
}

pinocchio::JointModel joint_model(const JointSpec& j) {
  switch (j.type) {
    case JointType::RX:
      return pinocchio::JointModelRX();
    case JointType::RY:
      return pinocchio::JointModelRY();
    case JointType::RZ:
      return pinocchio::JointModelRZ();
    case JointType::RevoluteUnaligned:
    default:
      return pinocchio::JointModelRevoluteUnaligned(j.axis);
  }
}

Vec3 unit_axis(const JointSpec& j) {
  switch (j.type) {
    case JointType::RX:
      return Vec3::UnitX();
    case JointType::RY:
      return Vec3::UnitY();
    case JointType::RZ:
      return Vec3::UnitZ();
    case JointType::RevoluteUnaligned:
    default:
      return j.axis / j.axis.norm();
  }
}

// w x y z of Eigen's quaternion of a rotation matrix (as dq_pinocchio's _quat_wxyz)
Vec4 quat_wxyz(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  return Vec4(q.w(), q.x(), q.y(), q.z());
}

// The Pinocchio model of the spec: the same calls, in the same order, as the Python builders
// (robots/pinocchio_model.py, Pinocchio's URDF parser): addJoint, appendBodyToJoint, then the
// effector frame. The inertia is then set to the exported one exactly: appendBodyToJoint adds
// the body to the joint's (zero) inertia, which rounds the lever (m c / m); the Python model's
// inertia is the result of its own builder, and it is what is copied here.
pinocchio::Model build(const ModelSpec& spec, pinocchio::FrameIndex& frame_id) {
  pinocchio::Model model;
  model.name = spec.name;
  pinocchio::JointIndex parent = 0;
  const int n = static_cast<int>(spec.joints.size());
  Eigen::VectorXd armature(n);
  for (int i = 0; i < n; ++i) {
    const JointSpec& j = spec.joints[i];
    const std::string name = j.name.empty() ? "joint" + std::to_string(i + 1) : j.name;
    const pinocchio::SE3 placement(j.rotation, j.translation);
    const pinocchio::JointIndex id = model.addJoint(parent, joint_model(j), placement, name);
    const pinocchio::Inertia Y(j.mass, j.lever, pinocchio::Symmetric3(j.inertia));
    model.appendBodyToJoint(id, Y, pinocchio::SE3::Identity());
    model.inertias[id] = Y;
    armature[i] = j.armature;
    parent = id;
  }
  frame_id = model.addFrame(pinocchio::Frame("effector", parent, pinocchio::SE3(spec.effector_rotation, spec.effector_translation),
                                             pinocchio::FrameType::OP_FRAME));
  model.armature = armature;
  model.gravity.linear(spec.gravity);
  model.gravity.angular().setZero();
  return model;
}

// out.row(dst + k) += scale · (H⁻4(b[bo:bo+4]) A.rows(src:src+4))_k, vec4(a b) = H⁻4(b) vec4(a);
// the arithmetic in dq_pinocchio's former kernel order (left to right, no fused multiply-add).
template <class B, class MA, class MO>
inline void h4_acc(const B& b, int bo, const MA& A, int src, MO& out, int dst, double scale) {
  const double w = b[bo], x = b[bo + 1], y = b[bo + 2], z = b[bo + 3];
  for (Eigen::Index j = 0; j < A.cols(); ++j) {
    const double a0 = A(src, j), a1 = A(src + 1, j), a2 = A(src + 2, j), a3 = A(src + 3, j);
    out(dst, j) += scale * (w * a0 - x * a1 - y * a2 - z * a3);
    out(dst + 1, j) += scale * (x * a0 + w * a1 + z * a2 - y * a3);
    out(dst + 2, j) += scale * (y * a0 - z * a1 + w * a2 + x * a3);
    out(dst + 3, j) += scale * (z * a0 + y * a1 - x * a2 + w * a3);
  }
}

// out += scale · H⁻8(b) A, H⁻8(P + εD) = [[H⁻4(P), 0], [H⁻4(D), H⁻4(P)]]
template <class B, class MA, class MO>
inline void hminus_apply(const B& b, const MA& A, MO& out, double scale) {
  h4_acc(b, 0, A, 0, out, 0, scale);
  h4_acc(b, 4, A, 0, out, 4, scale);
  h4_acc(b, 0, A, 4, out, 4, scale);
}

}  // namespace

template <int N>
struct RobotModel<N>::Impl {
  ModelSpec spec;
  pinocchio::FrameIndex frame_id = 0;
  pinocchio::Model model;
  pinocchio::Data data;
  Matrix6x Jw, dJw;                        // WORLD frame Jacobian [v; ω] and its time variation
  Eigen::Matrix<double, 3, Eigen::Dynamic> axes;    // unit joint axes (joint frames), 3×n
  Eigen::Matrix<double, 4, Eigen::Dynamic> consts;  // fixed rotations w x y z: joint placements, effector
  Mat8N<N> A, Ad;                          // S J_w, S J̇_w (rows 0 and 4 stay zero)
  Vec8 xdot;

  explicit Impl(const ModelSpec& s)
      : spec(s), model(build(s, frame_id)), data(model), Jw(6, model.nv), dJw(6, model.nv), axes(3, model.nv),
        consts(4, model.nv + 1), A(8, model.nv), Ad(8, model.nv) {
    const int n = model.nv;
    for (int i = 0; i < n; ++i) {
      axes.col(i) = unit_axis(s.joints[i]);
      consts.col(i) = quat_wxyz(s.joints[i].rotation);
    }
    consts.col(n) = quat_wxyz(s.effector_rotation);
    Jw.setZero();
    dJw.setZero();
    A.setZero();
    Ad.setZero();
    xdot.setZero();
  }

  // x, J, J̇ at (q, q̇): inputs checked by the caller
  template <class VQ, class VD>
  void kinematics(const VQ& q, const VD& dq, Vec8& x, Mat8N<N>& J, Mat8N<N>& J_dot) {
    const int n = model.nv;
    const RefConstVec qr(q), vr(dq);
    pinocchio::computeJointJacobiansTimeVariation(model, data, qr, vr);
    const pinocchio::SE3& oMf = pinocchio::updateFramePlacement(model, data, frame_id);
    Jw.setZero();
    pinocchio::getFrameJacobian(model, data, frame_id, pinocchio::WORLD, Jw);
    dJw.setZero();
    pinocchio::getFrameJacobianTimeVariation(model, data, frame_id, pinocchio::WORLD, dJw);

    // r = c_1 e_1 c_2 e_2 ... c_n e_n c_f (Hamilton products, w x y z)
    double rw = consts(0, 0), rx = consts(1, 0), ry = consts(2, 0), rz = consts(3, 0);
    for (int k = 0; k < n; ++k) {
      for (int step = 0; step < 2; ++step) {  // r <- r e_k(q_k), then r <- r c_{k+1}
        double bw, bx, by, bz;
        if (step == 0) {
          const double h = 0.5 * q[k];
          const double c = std::cos(h), s = std::sin(h);
          bw = c;
          bx = s * axes(0, k);
          by = s * axes(1, k);
          bz = s * axes(2, k);
        } else {
          bw = consts(0, k + 1);
          bx = consts(1, k + 1);
          by = consts(2, k + 1);
          bz = consts(3, k + 1);
        }
        const double nw = rw * bw - rx * bx - ry * by - rz * bz;
        const double nx = rw * bx + rx * bw + ry * bz - rz * by;
        const double ny = rw * by - rx * bz + ry * bw + rz * bx;
        const double nz = rw * bz + rx * by - ry * bx + rz * bw;
        rw = nw;
        rx = nx;
        ry = ny;
        rz = nz;
      }
    }
    x[0] = rw;
    x[1] = rx;
    x[2] = ry;
    x[3] = rz;
    // dual part ½ p r, p = (0, p)
    const double px = oMf.translation()[0], py = oMf.translation()[1], pz = oMf.translation()[2];
    x[4] = 0.5 * (-px * rx - py * ry - pz * rz);
    x[5] = 0.5 * (px * rw + py * rz - pz * ry);
    x[6] = 0.5 * (-px * rz + py * rw + pz * rx);
    x[7] = 0.5 * (px * ry - py * rx + pz * rw);
    // S J_w, S J̇_w: ω in rows 1-3, v in rows 5-7
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < 3; ++i) {
        A(1 + i, j) = Jw(3 + i, j);
        A(5 + i, j) = Jw(i, j);
        Ad(1 + i, j) = dJw(3 + i, j);
        Ad(5 + i, j) = dJw(i, j);
      }
    }
    J.setZero();
    hminus_apply(x, A, J, 0.5);
    for (int i = 0; i < 8; ++i) {
      double acc = 0.0;
      for (int j = 0; j < n; ++j) acc += J(i, j) * dq[j];
      xdot[i] = acc;
    }
    J_dot.setZero();
    hminus_apply(xdot, A, J_dot, 0.5);
    hminus_apply(x, Ad, J_dot, 0.5);
  }
};

template <int N>
RobotModel<N>::RobotModel(const ModelSpec& spec) : n_(static_cast<int>(spec.joints.size())) {
  check_spec(spec, N);
  impl_ = std::make_unique<Impl>(spec);
}

template <int N>
RobotModel<N>::~RobotModel() = default;
template <int N>
RobotModel<N>::RobotModel(RobotModel&&) noexcept = default;
template <int N>
RobotModel<N>& RobotModel<N>::operator=(RobotModel&&) noexcept = default;

template <int N>
Status RobotModel<N>::kinematics(const Eigen::Ref<const VecN<N>>& q, const Eigen::Ref<const VecN<N>>& dq, Vec8& x,
                                 Mat8N<N>& J, Mat8N<N>& J_dot) {
  if (q.size() != n_ || dq.size() != n_ || J.cols() != n_ || J_dot.cols() != n_ || !q.allFinite() || !dq.allFinite())
    return Status::BadInput;
  impl_->kinematics(q, dq, x, J, J_dot);
  return Status::Ok;
}

template <int N>
Status RobotModel<N>::terms(const Eigen::Ref<const VecN<N>>& q, const Eigen::Ref<const VecN<N>>& dq, Terms<N>& out) {
  const int n = n_;
  if (q.size() != n || dq.size() != n || out.J.cols() != n || out.J_dot.cols() != n || out.M.rows() != n ||
      out.M.cols() != n || out.C.rows() != n || out.C.cols() != n || out.g.size() != n || !q.allFinite() ||
      !dq.allFinite())
    return Status::BadInput;
  Impl& m = *impl_;
  m.kinematics(q, dq, out.x, out.J, out.J_dot);  // before the dynamics reuse the Data
  const RefConstVec qr(q), vr(dq);
  m.data.M.setZero();
  pinocchio::crba(m.model, m.data, qr, pinocchio::Convention::LOCAL);  // upper triangle
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) out.M(i, j) = i <= j ? m.data.M(i, j) : m.data.M(j, i);
  }
  out.C = pinocchio::computeCoriolisMatrix(m.model, m.data, qr, vr);
  out.g = pinocchio::computeGeneralizedGravity(m.model, m.data, qr);
  return Status::Ok;
}

template <int N>
const Eigen::Matrix<double, 6, Eigen::Dynamic>& RobotModel<N>::frame_jacobian() const {
  return impl_->Jw;
}
template <int N>
const Eigen::Matrix<double, 6, Eigen::Dynamic>& RobotModel<N>::frame_jacobian_dot() const {
  return impl_->dJw;
}
template <int N>
const ModelSpec& RobotModel<N>::spec() const {
  return impl_->spec;
}

template <int N>
const pinocchio::Model& RobotModel<N>::pinocchio_model() const {
  return impl_->model;
}
template <int N>
pinocchio::Data& RobotModel<N>::pinocchio_data() {
  return impl_->data;
}
template <int N>
std::size_t RobotModel<N>::frame_id() const {
  return impl_->frame_id;
}

template class RobotModel<7>;
template class RobotModel<Eigen::Dynamic>;

}  // namespace dqa

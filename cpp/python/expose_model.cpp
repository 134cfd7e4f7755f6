// Bindings of dqa::RobotModel<N> (model.hpp): _core.RobotModel7 (N = 7, fixed-size Eigen) and
// _core.RobotModelX (any n). Built from the arrays dqadmittance.robots.core_model exports from
// a pin.Model. Outputs as NumPy float64 arrays: x (8,), J and J̇ (8, n) column-major (as
// dqrobotics returns them), M and C (n, n) row-major (as Pinocchio's Python bindings return
// them), g (n,).
#include <cstring>
#include <string>
#include <vector>

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "dqadmittance/model.hpp"
#include "expose.hpp"
#include "model_spec.hpp"

namespace nb = nanobind;

namespace dqa::py {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}

void check_shape(const CArray& a, std::initializer_list<size_t> shape, const char* name) {
  bool ok = a.ndim() == shape.size();
  size_t k = 0;
  for (size_t s : shape) ok = ok && a.shape(k++) == s;
  if (!ok) {
    std::string want = "(";
    k = 0;
    for (size_t s : shape) want += (k++ ? ", " : "") + std::to_string(s);
    throw std::invalid_argument(std::string(name) + " must have shape " + want + (shape.size() == 1 ? ",)" : ")"));
  }
}

Eigen::Matrix3d mat3(const double* p) {  // row-major 3×3
  Eigen::Matrix3d R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = p[3 * i + j];
  return R;
}

}  // namespace

ModelSpec spec_from_arrays(const std::vector<int>& types, const CArray& axes, const CArray& rotations,
                           const CArray& translations, const CArray& masses, const CArray& levers,
                           const CArray& inertias, const CArray& armature, const CArray& gravity,
                           const CArray& effector_rotation, const CArray& effector_translation,
                           const std::vector<std::string>& joint_names, const std::string& name) {
  const size_t n = types.size();
  require(n >= 1, "the model needs at least one joint");
  check_shape(axes, {n, 3}, "axes");
  check_shape(rotations, {n, 3, 3}, "rotations");
  check_shape(translations, {n, 3}, "translations");
  check_shape(masses, {n}, "masses");
  check_shape(levers, {n, 3}, "levers");
  check_shape(inertias, {n, 3, 3}, "inertias");
  check_shape(armature, {n}, "armature");
  check_shape(gravity, {3}, "gravity");
  check_shape(effector_rotation, {3, 3}, "effector_rotation");
  check_shape(effector_translation, {3}, "effector_translation");
  require(joint_names.empty() || joint_names.size() == n, "joint_names must be empty or one per joint");
  ModelSpec spec;
  spec.name = name;
  spec.joints.resize(n);
  for (size_t i = 0; i < n; ++i) {
    JointSpec& j = spec.joints[i];
    require(types[i] >= 0 && types[i] <= 3, "joint type must be 0 (RX), 1 (RY), 2 (RZ) or 3 (RevoluteUnaligned)");
    j.type = static_cast<JointType>(types[i]);
    j.axis = Eigen::Map<const Vec3>(axes.data() + 3 * i);
    j.rotation = mat3(rotations.data() + 9 * i);
    j.translation = Eigen::Map<const Vec3>(translations.data() + 3 * i);
    j.mass = masses.data()[i];
    j.lever = Eigen::Map<const Vec3>(levers.data() + 3 * i);
    j.inertia = mat3(inertias.data() + 9 * i);
    j.armature = armature.data()[i];
    if (!joint_names.empty()) j.name = joint_names[i];
  }
  spec.gravity = Eigen::Map<const Vec3>(gravity.data());
  spec.effector_rotation = mat3(effector_rotation.data());
  spec.effector_translation = Eigen::Map<const Vec3>(effector_translation.data());
  return spec;
}

namespace {

// The model plus one Terms buffer (the in-place variant copies out of it into the caller's
// arrays, whatever their strides).
template <int N>
struct Bound {
  RobotModel<N> model;
  Terms<N> out;
  VecN<N> q_tmp, dq_tmp;  // for strided inputs only
  explicit Bound(const ModelSpec& spec)
      : model(spec), out(static_cast<int>(spec.joints.size())), q_tmp(spec.joints.size()), dq_tmp(spec.joints.size()) {}
};

template <int N>
using In = nb::DRef<const Eigen::Matrix<double, N, 1>>;

// q, dq as contiguous vectors (a view when they are, else a copy into the scratch)
template <int N>
Status run_terms(Bound<N>& b, const In<N>& q, const In<N>& dq) {
  const int n = b.model.n();
  require(q.size() == n && dq.size() == n, "q and dq must have shape (" + std::to_string(n) + ",)");
  using CMap = Eigen::Map<const VecN<N>>;
  const bool qc = q.innerStride() == 1, dc = dq.innerStride() == 1;
  if (!qc) b.q_tmp = q;
  if (!dc) b.dq_tmp = dq;
  const CMap qm(qc ? q.data() : b.q_tmp.data(), n), dm(dc ? dq.data() : b.dq_tmp.data(), n);
  return b.model.terms(qm, dm, b.out);
}

template <int N>
Status run_kinematics(Bound<N>& b, const In<N>& q, const In<N>& dq) {
  const int n = b.model.n();
  require(q.size() == n && dq.size() == n, "q and dq must have shape (" + std::to_string(n) + ",)");
  using CMap = Eigen::Map<const VecN<N>>;
  const bool qc = q.innerStride() == 1, dc = dq.innerStride() == 1;
  if (!qc) b.q_tmp = q;
  if (!dc) b.dq_tmp = dq;
  const CMap qm(qc ? q.data() : b.q_tmp.data(), n), dm(dc ? dq.data() : b.dq_tmp.data(), n);
  return b.model.kinematics(qm, dm, b.out.x, b.out.J, b.out.J_dot);
}

using Packed = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

// The packed layout of the outputs in one float64 vector (packed_layout() in Python):
// x (8) | J (8n, column-major) | J̇ (8n, column-major) | M (n², row-major) | C (n², row-major) | g (n).
inline size_t packed_size(int n, bool dynamics) { return 8 + 16 * size_t(n) + (dynamics ? 2 * size_t(n) * n + n : 0); }

template <int N>
void write_packed(const Terms<N>& t, int n, double* p, bool dynamics) {
  using RowMap = Eigen::Map<Eigen::Matrix<double, N, N, Eigen::RowMajor>>;
  Eigen::Map<Vec8> x(p);
  Eigen::Map<Mat8N<N>> J(p + 8, 8, n), J_dot(p + 8 + 8 * n, 8, n);
  x = t.x;
  J = t.J;
  J_dot = t.J_dot;
  if (!dynamics) return;
  double* d = p + 8 + 16 * n;
  RowMap M(d, n, n), C(d + n * n, n, n);
  Eigen::Map<VecN<N>> g(d + 2 * n * n, n);
  M = t.M;
  C = t.C;
  g = t.g;
}

void raise_bad_input() { throw std::invalid_argument("q and dq must be finite (no NaN/Inf)"); }

template <int N>
void bind_model(nb::module_& m, const char* cls, const char* doc) {
  using B = Bound<N>;
  using RowMat = Eigen::Matrix<double, N, N, Eigen::RowMajor>;
  nb::class_<B>(m, cls, doc)
      .def(
          "__init__",
          [](B* self, const std::vector<int>& types, const CArray& axes, const CArray& rotations,
             const CArray& translations, const CArray& masses, const CArray& levers, const CArray& inertias,
             const CArray& armature, const CArray& gravity, const CArray& effector_rotation,
             const CArray& effector_translation, const std::vector<std::string>& joint_names, const std::string& name) {
            new (self) B(spec_from_arrays(types, axes, rotations, translations, masses, levers, inertias, armature, gravity,
                                          effector_rotation, effector_translation, joint_names, name));
          },
          nb::arg("joint_types"), nb::arg("axes"), nb::arg("rotations"), nb::arg("translations"), nb::arg("masses"),
          nb::arg("levers"), nb::arg("inertias"), nb::arg("armature"), nb::arg("gravity"), nb::arg("effector_rotation"),
          nb::arg("effector_translation"), nb::arg("joint_names") = std::vector<std::string>(),
          nb::arg("name") = std::string("arm"),
          "Build the model from a pin.Model's data (dqadmittance.robots.core_model.model_spec): per joint its type "
          "(0 RX, 1 RY, 2 RZ, 3 RevoluteUnaligned), axis (n, 3), placement rotations (n, 3, 3) and translations "
          "(n, 3) [m], body mass (n,) [kg], centre of mass (n, 3) [m] and rotational inertia about it (n, 3, 3) "
          "[kg m²] in the joint frame, armature (n,) [kg m²]; gravity (3,) [m/s²]; the effector frame's "
          "placement in the last joint's frame. ValueError for inconsistent data.")
      .def_prop_ro("n", [](const B& b) { return b.model.n(); }, "number of joints")
      .def(
          "terms",
          [](B& b, const In<N>& q, const In<N>& dq) {
            if (run_terms(b, q, dq) != Status::Ok) raise_bad_input();
            const Terms<N>& t = b.out;
            return nb::make_tuple(Vec8(t.x), Mat8N<N>(t.J), Mat8N<N>(t.J_dot), RowMat(t.M), RowMat(t.C), VecN<N>(t.g));
          },
          nb::arg("q").noconvert(), nb::arg("dq").noconvert(),
          "(x_vec (8,), J (8, n), J_dot (8, n), M (n, n), C (n, n), g (n,)) at (q [rad], dq [rad/s]), float64 "
          "arrays of shape (n,); new arrays. ValueError if q or dq is not finite.")
      .def(
          "terms_into",
          [](B& b, const In<N>& q, const In<N>& dq, nb::DRef<Vec8> x, nb::DRef<Mat8N<N>> J, nb::DRef<Mat8N<N>> J_dot,
             nb::DRef<MatN<N>> M, nb::DRef<MatN<N>> C, nb::DRef<VecN<N>> g) {
            const int n = b.model.n();
            require(J.cols() == n && J_dot.cols() == n && M.rows() == n && M.cols() == n && C.rows() == n &&
                        C.cols() == n && g.size() == n,
                    "output arrays must have shapes (8,), (8, n), (8, n), (n, n), (n, n), (n,)");
            const Status s = run_terms(b, q, dq);
            if (s == Status::Ok) {
              const Terms<N>& t = b.out;
              x = t.x;
              J = t.J;
              J_dot = t.J_dot;
              M = t.M;
              C = t.C;
              g = t.g;
            }
            return static_cast<int>(s);
          },
          nb::arg("q").noconvert(), nb::arg("dq").noconvert(), nb::arg("x").noconvert(), nb::arg("J").noconvert(),
          nb::arg("J_dot").noconvert(), nb::arg("M").noconvert(), nb::arg("C").noconvert(), nb::arg("g").noconvert(),
          "The hot-path form of terms(): writes into caller-provided float64 arrays (any strides) and returns the "
          "status (0 ok; 2 q or dq not finite: the arrays are untouched).")
      .def(
          "terms_packed",
          [](B& b, const In<N>& q, const In<N>& dq, Packed out) {
            const int n = b.model.n();
            require(out.shape(0) == packed_size(n, true), "out must have shape (" + std::to_string(packed_size(n, true)) + ",)");
            const Status s = run_terms(b, q, dq);
            if (s == Status::Ok) write_packed(b.out, n, out.data(), true);
            return static_cast<int>(s);
          },
          nb::arg("q").noconvert(), nb::arg("dq").noconvert(), nb::arg("out").noconvert(),
          "The fastest form of terms() from Python: all six terms into one float64 vector of size 8 + 16 n + "
          "2 n² + n, laid out x | J (column-major) | J̇ (column-major) | M (row-major) | C (row-major) | g "
          "(dqadmittance.robots.core_model.packed_views gives the six arrays on it); returns the status (0 ok; "
          "2 q or dq not finite: out untouched).")
      .def(
          "kinematics_packed",
          [](B& b, const In<N>& q, const In<N>& dq, Packed out) {
            const int n = b.model.n();
            require(out.shape(0) == packed_size(n, false), "out must have shape (" + std::to_string(packed_size(n, false)) + ",)");
            const Status s = run_kinematics(b, q, dq);
            if (s == Status::Ok) write_packed(b.out, n, out.data(), false);
            return static_cast<int>(s);
          },
          nb::arg("q").noconvert(), nb::arg("dq").noconvert(), nb::arg("out").noconvert(),
          "kinematics() into one float64 vector of size 8 + 16 n: x | J | J̇ (column-major); returns the status.")
      .def(
          "kinematics",
          [](B& b, const In<N>& q, const In<N>& dq) {
            if (run_kinematics(b, q, dq) != Status::Ok) raise_bad_input();
            const Terms<N>& t = b.out;
            return nb::make_tuple(Vec8(t.x), Mat8N<N>(t.J), Mat8N<N>(t.J_dot));
          },
          nb::arg("q").noconvert(), nb::arg("dq").noconvert(),
          "(x_vec (8,), J (8, n), J_dot (8, n)) only: the DQ route of dqadmittance.robots.dq_pinocchio.")
      .def(
          "frame_jacobians", [](const B& b) { return nb::make_tuple(b.model.frame_jacobian(), b.model.frame_jacobian_dot()); },
          "(J_w, J̇_w): the effector's WORLD frame Jacobian (6, n), rows [v; ω], and its time variation, as left by "
          "the last terms()/kinematics() call.");
}

}  // namespace

void expose_model(nb::module_& m) {
  bind_model<7>(m, "RobotModel7", "Model terms of a 7-joint serial revolute arm (dqa::RobotModel<7>).");
  bind_model<Eigen::Dynamic>(m, "RobotModelX", "Model terms of an n-joint serial revolute arm (dqa::RobotModel<Dynamic>).");
}

}  // namespace dqa::py

#pragma once
// Test/benchmark helpers: read the text spec written by dqadmittance.robots.core_model.write_spec
// (an exported pin.Model), or make a synthetic 7-joint arm when no file is given.
#include <cmath>
#include <fstream>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

#include "dqadmittance/model.hpp"

namespace dqa::testing {

inline ModelSpec read_spec(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  int n = 0;
  in >> n;
  ModelSpec spec;
  spec.joints.resize(n);
  auto mat = [&](Eigen::Matrix3d& R) {
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) in >> R(i, j);
  };
  auto vec = [&](Vec3& v) { in >> v[0] >> v[1] >> v[2]; };
  for (JointSpec& j : spec.joints) {
    int type = 0;
    in >> type;
    j.type = static_cast<JointType>(type);
    vec(j.axis);
    mat(j.rotation);
    vec(j.translation);
    in >> j.mass;
    vec(j.lever);
    mat(j.inertia);
    in >> j.armature;
  }
  vec(spec.gravity);
  mat(spec.effector_rotation);
  vec(spec.effector_translation);
  if (!in) throw std::runtime_error("malformed spec file " + path);
  return spec;
}

// A 7-joint arm with DH-like placements Rx(±π/2) and offsets (no Python needed).
inline ModelSpec synthetic_spec(int n = 7) {
  ModelSpec spec;
  spec.joints.resize(n);
  for (int i = 0; i < n; ++i) {
    JointSpec& j = spec.joints[i];
    const double a = (i % 2 ? -1.0 : 1.0) * M_PI / 2;
    j.type = i == 3 ? JointType::RevoluteUnaligned : JointType::RZ;
    j.axis = Vec3(0.0, 0.6, 0.8);
    j.rotation = Eigen::AngleAxisd(i ? a : 0.0, Vec3::UnitX()).toRotationMatrix();
    j.translation = Vec3(0.01 * i, 0.0, i ? 0.2 : 0.3);
    j.mass = 2.0 + 0.3 * i;
    j.lever = Vec3(0.01, -0.02, 0.05 + 0.01 * i);
    j.inertia << 0.02, 0.001, 0.0, 0.001, 0.03, 0.002, 0.0, 0.002, 0.01 + 0.001 * i;
    j.armature = 0.1;
  }
  spec.effector_translation = Vec3(0.0, 0.0, 0.078);
  return spec;
}

}  // namespace dqa::testing

#pragma once
// A dqa::ModelSpec from the arrays dqadmittance.robots.core_model.model_spec exports from a
// pin.Model (row-major 3×3 matrices), for every binding that builds a RobotModel (defined in
// expose_model.cpp). Throws std::invalid_argument naming the array whose shape is wrong.
#include <string>
#include <vector>

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include "dqadmittance/model.hpp"

namespace dqa::py {

using CArray = nanobind::ndarray<const double, nanobind::c_contig, nanobind::device::cpu>;

ModelSpec spec_from_arrays(const std::vector<int>& types, const CArray& axes, const CArray& rotations,
                           const CArray& translations, const CArray& masses, const CArray& levers,
                           const CArray& inertias, const CArray& armature, const CArray& gravity,
                           const CArray& effector_rotation, const CArray& effector_translation,
                           const std::vector<std::string>& joint_names, const std::string& name);

}  // namespace dqa::py

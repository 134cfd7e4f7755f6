// dqadmittance._core: the compiled control core's Python module (one file per family,
// registered here).
#include <nanobind/nanobind.h>

#include "dqadmittance/version.hpp"

namespace nb = nanobind;

NB_MODULE(_core, m) {
  m.doc() = "dqadmittance's compiled control core (C++: Pinocchio, Eigen, MuJoCo's C API)";
  m.def("pinocchio_version", &dqa::pinocchio_version, "Pinocchio version the core was built against");
  m.def("mujoco_header_version", &dqa::mujoco_header_version, "mjVERSION_HEADER the core was built against");
  m.def("mujoco_runtime_version", &dqa::mujoco_runtime_version, "mj_version() of the loaded libmujoco");
}

#include "dqadmittance/version.hpp"
#include "expose.hpp"

namespace nb = nanobind;

namespace dqa::py {
void expose_version(nb::module_& m) {
  m.def("pinocchio_version", &dqa::pinocchio_version, "Pinocchio version the core was built against");
  m.def("mujoco_header_version", &dqa::mujoco_header_version, "mjVERSION_HEADER the core was built against");
  m.def("mujoco_runtime_version", &dqa::mujoco_runtime_version, "mj_version() of the loaded libmujoco");
}
}  // namespace dqa::py

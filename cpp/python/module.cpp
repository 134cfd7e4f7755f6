// dqadmittance._core: the compiled control core's Python module. One file per family of
// bindings (expose_*.cpp, declared in expose.hpp), registered here.
#include <nanobind/nanobind.h>

#include "expose.hpp"

NB_MODULE(_core, m) {
  m.doc() = "dqadmittance's compiled control core (C++: Pinocchio, Eigen, MuJoCo's C API)";
  dqa::py::expose_version(m);
  dqa::py::expose_gains(m);
  dqa::py::expose_trial(m);
  dqa::py::expose_control(m);
  dqa::py::expose_testbed(m);
  dqa::py::expose_model(m);
  dqa::py::expose_observer(m);
}

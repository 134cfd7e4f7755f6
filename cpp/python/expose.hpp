#pragma once
// One registration function per family of bindings (expose_*.cpp), called from module.cpp.
#include <nanobind/nanobind.h>

namespace dqa::py {
void expose_version(nanobind::module_& m);
void expose_gains(nanobind::module_& m);
void expose_trial(nanobind::module_& m);
void expose_control(nanobind::module_& m);
void expose_testbed(nanobind::module_& m);
void expose_model(nanobind::module_& m);
void expose_observer(nanobind::module_& m);
}  // namespace dqa::py

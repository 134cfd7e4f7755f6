#pragma once
// Version of the compiled core and of the libraries it was built against.
namespace dqa {
const char* pinocchio_version();
const char* mujoco_header_version();
int mujoco_runtime_version();
}  // namespace dqa

#include "dqadmittance/version.hpp"

#include <mujoco/mujoco.h>
#include <pinocchio/config.hpp>

#define DQA_STR2(x) #x
#define DQA_STR(x) DQA_STR2(x)

namespace dqa {
const char* pinocchio_version() { return PINOCCHIO_VERSION; }
const char* mujoco_header_version() { return DQA_STR(mjVERSION_HEADER); }
int mujoco_runtime_version() { return mj_version(); }
}  // namespace dqa

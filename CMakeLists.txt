# The compiled control core (C++17): model terms (Pinocchio), the admittance step, the three
# inner loops, the estimator, the safety checks and the whole trial loop (MuJoCo's C API),
# and its Python module dqadmittance._core (nanobind).  Built by `pip install .` through
# scikit-build-core; everything it needs comes from registry wheels:
#   Pinocchio headers + libraries: the `pin` wheel  (site-packages/cmeel.prefix)
#   Eigen 3.4 headers:             `cmeel-eigen`    (same prefix)
#   MuJoCo C API + headers:        the `mujoco` wheel (site-packages/mujoco)
cmake_minimum_required(VERSION 3.18...3.30)
project(dqadmittance_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()
option(DQA_BUILD_TESTS "build the C++ tests and the example program (installed into the package's _native/)" ON)
option(DQA_NATIVE_ARCH "compile with -march=native (not portable: local builds only)" OFF)

find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
# where the registry wheels put their C++ parts (the interpreter's site-packages)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import sysconfig, pathlib; print(pathlib.Path(sysconfig.get_paths()['platlib']).as_posix())"
  OUTPUT_VARIABLE DQA_SITE OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import mujoco, pathlib; print(pathlib.Path(mujoco.__file__).parent.as_posix())"
  OUTPUT_VARIABLE DQA_MUJOCO_DIR OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import pinocchio, pathlib; p = pathlib.Path(pinocchio.__file__).resolve(); print(next(a / 'cmeel.prefix' for a in p.parents if (a / 'cmeel.prefix').is_dir()).as_posix())"
  OUTPUT_VARIABLE DQA_CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
find_package(nanobind CONFIG REQUIRED)
# Pinocchio: the wheel's CMake config asks for dependencies whose configs the wheels do not
# ship (urdfdom_headers, OpenMP), so the one library used (pinocchio_default: the algorithms
# explicitly instantiated for double) is declared here with the interface its config gives it.
find_path(DQA_EIGEN_INCLUDE Eigen/Core PATHS "${DQA_CMEEL_PREFIX}/include/eigen3" NO_DEFAULT_PATH REQUIRED)
find_library(DQA_PINOCCHIO_LIB pinocchio_default PATHS "${DQA_CMEEL_PREFIX}/lib" NO_DEFAULT_PATH REQUIRED)
add_library(dqa_pinocchio SHARED IMPORTED)
set_target_properties(dqa_pinocchio PROPERTIES IMPORTED_LOCATION "${DQA_PINOCCHIO_LIB}"
  INTERFACE_INCLUDE_DIRECTORIES "${DQA_CMEEL_PREFIX}/include;${DQA_EIGEN_INCLUDE}"
  INTERFACE_COMPILE_DEFINITIONS "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION;BOOST_MPL_LIMIT_LIST_SIZE=30;BOOST_MPL_LIMIT_VECTOR_SIZE=30;BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS;BOOST_FUSION_INVOKE_MAX_ARITY=12")
message(STATUS "dqadmittance core: Pinocchio ${DQA_PINOCCHIO_LIB}, Eigen ${DQA_EIGEN_INCLUDE}, MuJoCo ${DQA_MUJOCO_DIR}")

# MuJoCo: the wheel ships libmujoco.so.<version> and its headers
file(GLOB DQA_MUJOCO_LIB "${DQA_MUJOCO_DIR}/libmujoco.so*")
list(GET DQA_MUJOCO_LIB 0 DQA_MUJOCO_LIB)
add_library(dqa_mujoco SHARED IMPORTED)
set_target_properties(dqa_mujoco PROPERTIES IMPORTED_LOCATION "${DQA_MUJOCO_LIB}"
  INTERFACE_INCLUDE_DIRECTORIES "${DQA_MUJOCO_DIR}/include")

# the core: a static library of the control code, linked into the module, the tests, the example
file(GLOB DQA_CORE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/*.cpp")
add_library(dqa_core STATIC ${DQA_CORE_SOURCES})
target_include_directories(dqa_core PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/cpp/include")
target_link_libraries(dqa_core PUBLIC dqa_pinocchio dqa_mujoco)
target_compile_definitions(dqa_core PUBLIC EIGEN_MPL2_ONLY)
target_compile_options(dqa_core PUBLIC -O3 -Wall -Wextra -Wno-unused-parameter)
if(DQA_NATIVE_ARCH)
  target_compile_options(dqa_core PUBLIC -march=native)
endif()

# the libraries are found next to the module once installed (site-packages/dqadmittance/):
# the pin wheel's ../cmeel.prefix/lib and the mujoco wheel's ../mujoco
set(DQA_RPATH "$ORIGIN/../cmeel.prefix/lib;$ORIGIN/../mujoco;$ORIGIN/../../cmeel.prefix/lib;$ORIGIN/../../mujoco")

file(GLOB DQA_BINDING_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/python/*.cpp")
nanobind_add_module(_core NB_STATIC ${DQA_BINDING_SOURCES})
target_link_libraries(_core PRIVATE dqa_core)
set_target_properties(_core PROPERTIES INSTALL_RPATH "${DQA_RPATH}")
install(TARGETS _core LIBRARY DESTINATION dqadmittance)

if(DQA_BUILD_TESTS)
  file(GLOB DQA_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/tests/*.cpp"
       "${CMAKE_CURRENT_SOURCE_DIR}/cpp/benchmarks/*.cpp")
  foreach(src ${DQA_TEST_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/cpp/examples/closed_loop_mujoco.cpp)
    if(EXISTS "${src}")
      get_filename_component(name "${src}" NAME_WE)
      add_executable(${name} "${src}")
      target_link_libraries(${name} PRIVATE dqa_core)
      set_target_properties(${name} PROPERTIES INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib;$ORIGIN/../../mujoco")
      install(TARGETS ${name} RUNTIME DESTINATION dqadmittance/_native)
    endif()
  endforeach()
endif()

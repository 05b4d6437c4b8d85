cmake_minimum_required(VERSION 3.25)
project(cdacn VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(CDACN_BUILD_TESTS "Build the GoogleTest suite" ON)
option(CDACN_BUILD_BENCH "Build the Google Benchmark micro-benchmarks" ON)
option(CDACN_BUILD_PYTHON "Build the Python module (import cdacn; docs/python.md)" ON)
# The libraries also go into the Python extension modules, which are shared objects.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# All dependencies are Debian packages installed by scripts/setup.sh.
find_package(Torch REQUIRED)            # libtorch-dev
find_package(CLI11 REQUIRED)            # libcli11-dev
find_package(tomlplusplus REQUIRED)     # libtomlplusplus-dev
find_package(nlohmann_json REQUIRED)    # nlohmann-json3-dev
find_package(PNG REQUIRED)              # libpng-dev
find_package(GIF REQUIRED)              # libgif-dev
find_package(OpenSSL REQUIRED)          # libssl-dev: SHA-256 of checkpoints and models
find_package(Eigen3 3.3 REQUIRED NO_MODULE)  # libeigen3-dev: the fused state learner's matrices
# libdnnl-dev: oneDNN, the one Debian's LibTorch links; the fused learner's convolutions and
# matrix products (its CMake config would also ask for OpenCL, which the CPU engine never uses).
find_library(DNNL_LIBRARY dnnl REQUIRED)
find_path(DNNL_INCLUDE_DIR dnnl.hpp REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)  # libgomp: LibTorch's threads, and these loops'

# -Wno-restrict: GCC 12 false positive in std::string concatenation (GCC bug 105329).
add_compile_options(-Wall -Wextra -Wpedantic -Wno-restrict)

# Two libraries, so code that needs no neural network (environments, rendering, replay)
# builds, links and starts without LibTorch (loading LibTorch delays every test binary's start).
#   cdacn_core:   core/, env/, render/, video/, report/, teach/, and the agent's parts below
#                 (no LibTorch)
#   cdacn_engine: nn/, agent/ (learner, rules), train/, grid/, bench/ (LibTorch)
set(CDACN_CORE_AGENT_SOURCES replay_memory replay_file exploration actor_rule variant)
list(TRANSFORM CDACN_CORE_AGENT_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/src/agent/)
list(TRANSFORM CDACN_CORE_AGENT_SOURCES APPEND .cpp)
file(GLOB CDACN_CORE_SOURCES CONFIGURE_DEPENDS
  src/core/*.cpp src/env/*.cpp src/env/*/*.cpp src/render/*.cpp src/video/*.cpp src/report/*.cpp
  src/teach/*.cpp)
list(APPEND CDACN_CORE_SOURCES ${CDACN_CORE_AGENT_SOURCES})
# metrics.csv's column table: read by the report and the Python envs module, no LibTorch; the
# TensorBoard event file, written from it.
set(CDACN_CORE_TRAIN_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/train/metrics_columns.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/train/tensorboard.cpp)
list(APPEND CDACN_CORE_SOURCES ${CDACN_CORE_TRAIN_SOURCES})
add_library(cdacn_core ${CDACN_CORE_SOURCES})
target_include_directories(cdacn_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(cdacn_core PUBLIC
  nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus PNG::PNG GIF::GIF OpenSSL::Crypto)

file(GLOB CDACN_ENGINE_SOURCES CONFIGURE_DEPENDS src/nn/*.cpp src/agent/*.cpp src/train/*.cpp
  src/grid/*.cpp src/bench/*.cpp)
list(REMOVE_ITEM CDACN_ENGINE_SOURCES ${CDACN_CORE_AGENT_SOURCES} ${CDACN_CORE_TRAIN_SOURCES})
add_library(cdacn_engine ${CDACN_ENGINE_SOURCES})
target_link_libraries(cdacn_engine PUBLIC cdacn_core ${TORCH_LIBRARIES})
target_link_libraries(cdacn_engine PRIVATE Eigen3::Eigen ${DNNL_LIBRARY} ${OpenMP_CXX_LIBRARIES})
target_include_directories(cdacn_engine PRIVATE ${DNNL_INCLUDE_DIR})
# The fused state learner's Eigen kernels, for AVX-512; nn::dense::avx512_available() (compiled
# without these flags) decides at run time whether they may run (src/nn/dense.hpp). No
# contraction: with -mfma GCC would fuse the elementwise loops' a * b + c into FMAs, which
# dense_onednn.cpp's loops do not (Eigen's products call their FMAs explicitly and keep them);
# no errno from sqrt, so Adam's loop vectorises.
set_source_files_properties(src/nn/dense_avx512.cpp PROPERTIES
  COMPILE_OPTIONS "-mavx512f;-mavx512dq;-mavx512vl;-mavx512bw;-mfma;-ffp-contract=off;-fno-math-errno;-Wno-maybe-uninitialized")
# The loops beside oneDNN's primitives: vectorised (sqrt needs no errno; with trapping maths
# GCC keeps leaky ReLU's z * slope behind a branch, since doing it for every lane could raise a
# flag the branch would not; no flag is read, and no value changes) and split by OpenMP (only
# these files: elsewhere -fopenmp would change what LibTorch's headers compile).
set_source_files_properties(src/nn/dense_onednn.cpp src/nn/conv_stack.cpp PROPERTIES
  COMPILE_OPTIONS "-O3;-fno-math-errno;-fno-trapping-math;-fopenmp")
# Reaches every thread of OpenMP's pool with a parallel region (src/nn/openmp_signals.hpp); its
# test makes a pool the same way (neither includes a LibTorch header).
set_source_files_properties(src/nn/openmp_signals.cpp tests/nn/openmp_signals_test.cpp PROPERTIES
  COMPILE_OPTIONS "-fopenmp")

file(GLOB CDACN_CLI_SOURCES CONFIGURE_DEPENDS src/cli/*.cpp)
add_executable(cdacn ${CDACN_CLI_SOURCES})
target_link_libraries(cdacn PRIVATE cdacn_engine CLI11::CLI11)
# `cdacn bench` finds bench/reference.py in the source tree it was built from (one file only, so
# the other objects do not depend on where the tree is: a `pip install .` build reuses them).
set_source_files_properties(src/cli/bench.cpp PROPERTIES
  COMPILE_DEFINITIONS CDACN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

if(CDACN_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(CDACN_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)          # libgtest-dev
  include(GoogleTest)
  # One executable per tests/<name>_test.cpp, so a broken area does not hide the others.
  # tests/ mirrors src/ (tests/<layer>/<name>_test.cpp); tests/support holds the shared helpers.
  file(GLOB CDACN_TEST_SOURCES CONFIGURE_DEPENDS tests/*/*_test.cpp)
  file(GLOB CDACN_STRAY_TESTS CONFIGURE_DEPENDS tests/*_test.cpp)
  if(CDACN_STRAY_TESTS)
    message(FATAL_ERROR "${CDACN_STRAY_TESTS}: a test lives in the tests/ folder of its src/ layer "
      "(tests/<layer>/<name>_test.cpp), or it is not built")
  endif()
  # Tests of the learning system link LibTorch; the others only the core library.
  set(CDACN_TORCH_TESTS slurm_test fused_learner_test conv_stack_test openmp_signals_test bounce_state_test actor_rules_test algorithm_test baselines_test bench_test checkpoint_test grid_test learner_test
    teacher_training_test
    train_test config_strict_test update_backend_test presets_test)
  # Tests that run the real `cdacn` binary.
  set(CDACN_CLI_TESTS slurm_test bench_test checkpoint_test cli_test grid_test output_safety_test report_test
    teach_cli_test train_test cli_errors_test)
  foreach(src ${CDACN_TEST_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests/support)
    if(name IN_LIST CDACN_TORCH_TESTS)
      target_link_libraries(${name} PRIVATE cdacn_engine GTest::gtest GTest::gtest_main)
    else()
      target_link_libraries(${name} PRIVATE cdacn_core GTest::gtest GTest::gtest_main)
    endif()
    target_compile_definitions(${name} PRIVATE
      CDACN_BINARY="$<TARGET_FILE:cdacn>"
      CDACN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
    if(name IN_LIST CDACN_CLI_TESTS)
      add_dependencies(${name} cdacn)  # runs the real binary
    endif()
    if(name STREQUAL "openmp_signals_test")
      target_link_libraries(${name} PRIVATE ${OpenMP_CXX_LIBRARIES})  # its own parallel regions
    endif()
    if(name STREQUAL "slurm_test")
      # One cluster for all its tests: one at a time, so each sees the node's CPUs free.
      gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900 RESOURCE_LOCK slurm_cluster)
    else()
      gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
    endif()
  endforeach()
endif()

if(CDACN_BUILD_BENCH)
  find_package(benchmark REQUIRED)      # libbenchmark-dev
  file(GLOB CDACN_BENCH_SOURCES CONFIGURE_DEPENDS bench/*_bench.cpp)
  add_executable(cdacn_bench ${CDACN_BENCH_SOURCES})
  target_link_libraries(cdacn_bench PRIVATE cdacn_engine benchmark::benchmark benchmark::benchmark_main)
endif()

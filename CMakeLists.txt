cmake_minimum_required(VERSION 3.25)
project(mcafrac VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MCAFRAC_BUILD_TESTS "Build the test suite" ON)
option(MCAFRAC_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(MCAFRAC_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)

add_library(mcafrac_warnings INTERFACE)
target_compile_options(mcafrac_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow)
if(MCAFRAC_SANITIZE)
  target_compile_options(mcafrac_warnings INTERFACE -fsanitize=address,undefined
                         -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(mcafrac_warnings INTERFACE -fsanitize=address,undefined)
endif()

# Core library: geometry, stores, laws, phases, simulation (no I/O dependencies).
add_library(mcafrac_core
  src/core/material.cpp
  src/core/geometry.cpp
  src/core/store.cpp
  src/core/model.cpp
  src/core/boundary.cpp
  src/core/phases.cpp
  src/core/fast_path.cpp
  src/core/simulation.cpp
)
target_include_directories(mcafrac_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(mcafrac_core PUBLIC mcafrac_warnings)
# The time step's fast path (src/core/fast_path.cpp) runs its loops on OpenMP threads; results do
# not depend on the thread count. Release flags only (-O3): no -march (the CI machine may differ)
# and no -ffast-math (IEEE semantics keep the two step paths bit-identical and the NaN checks
# working). -fno-math-errno drops the errno branch around sqrt; it changes no result.
# -ffp-contract=off: no fused multiply-add but the explicit std::fma of step_ops.hpp, so that the
# fast path's AVX2/AVX-512 kernels (selected at run time, fast_path.cpp; they fuse in hardware),
# its SSE2 kernels and the reference loops (libm's fma, correctly rounded too) round alike.
target_compile_options(mcafrac_core PRIVATE -fno-math-errno -ffp-contract=off)
# The fast path's kernels select between computed values instead of branching; -fno-trapping-math
# lets the vectoriser compute both sides of such a select (values are unchanged: no code looks at
# floating-point exception flags).
set_source_files_properties(src/core/fast_path.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
option(MCAFRAC_OPENMP "Run the time step on OpenMP threads" ON)
if(MCAFRAC_OPENMP)
  find_package(OpenMP REQUIRED COMPONENTS CXX)
  target_link_libraries(mcafrac_core PUBLIC OpenMP::OpenMP_CXX)
else()
  target_compile_options(mcafrac_core PRIVATE -Wno-unknown-pragmas)
endif()

# Quasi-static layer (docs/quasi_static.md): the linearised law, its stiffness and the sparse
# SPD solver (SuiteSparse CHOLMOD).
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig REQUIRED)
find_package(BLAS REQUIRED) # dsyrk for the Schur block of the condensation (OpenBLAS, bootstrap)
add_library(mcafrac_static
  src/static/stiffness.cpp
  src/static/solver.cpp
  src/static/sla.cpp
  src/static/incremental.cpp
)
target_link_libraries(mcafrac_static PUBLIC mcafrac_core ${CHOLMOD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY} BLAS::BLAS)
# The solves' kernels (solver.cpp) and the static model's loops (stiffness.cpp) are compiled for
# AVX2 or FMA and for the baseline (target_clones) and must round alike: no contraction of a
# multiply and an add into an FMA (the model's explicit std::fma is the only one).
set_source_files_properties(src/static/solver.cpp src/static/stiffness.cpp PROPERTIES
                            COMPILE_OPTIONS -ffp-contract=off)

# Application library: configuration, outputs, the run driver and the verification cases.
add_library(mcafrac_app
  src/io/config.cpp
  src/io/vtu.cpp
  src/io/output.cpp
  src/io/file.cpp
  src/io/checkpoint.cpp
  src/io/progress.cpp
  src/app/setup.cpp
  src/app/run.cpp
  src/app/signals.cpp
  src/app/run_common.cpp
  src/verify/cases.cpp
  src/verify/patch.cpp
  src/static/sla_run.cpp
)
target_link_libraries(mcafrac_app PUBLIC mcafrac_core mcafrac_static tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)

# Study library: sweeps of runs, fits, corner exponents, report.
add_library(mcafrac_study
  src/study/study.cpp
  src/study/fit.cpp
  src/study/corner.cpp
)
target_link_libraries(mcafrac_study PUBLIC mcafrac_app)

add_executable(mcafrac app/main.cpp)
target_link_libraries(mcafrac PRIVATE mcafrac_study CLI11::CLI11)
target_compile_definitions(mcafrac PRIVATE MCAFRAC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

if(MCAFRAC_BUILD_BENCHMARKS)
  # Step benchmark (docs/performance.md): build/mcafrac-bench --sizes … --threads … --json FILE.
  add_executable(mcafrac_bench bench/bench_main.cpp)
  set_target_properties(mcafrac_bench PROPERTIES OUTPUT_NAME mcafrac-bench)
  target_link_libraries(mcafrac_bench PRIVATE mcafrac_core)
  # Sparse solvers for the quasi-static stiffness (docs/quasi_static.md §4).
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
  add_executable(mcafrac_static_bench bench/static_solvers.cpp)
  set_target_properties(mcafrac_static_bench PROPERTIES OUTPUT_NAME mcafrac-static-bench)
  target_link_libraries(mcafrac_static_bench PRIVATE mcafrac_app Eigen3::Eigen)
endif()

if(MCAFRAC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

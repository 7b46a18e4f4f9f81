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
  target_compile_options(mcafrac_warnings INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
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
  src/core/simulation.cpp
)
target_include_directories(mcafrac_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(mcafrac_core PUBLIC mcafrac_warnings)

# Application library: configuration, outputs, the run driver and the verification cases.
add_library(mcafrac_app
  src/io/config.cpp
  src/io/vtu.cpp
  src/io/output.cpp
  src/io/progress.cpp
  src/app/setup.cpp
  src/app/run.cpp
  src/verify/cases.cpp
  src/verify/patch.cpp
)
target_link_libraries(mcafrac_app PUBLIC mcafrac_core tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)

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


if(MCAFRAC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

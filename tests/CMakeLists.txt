find_package(GTest REQUIRED)
include(GoogleTest)

# mcafrac_test(NAME SOURCE LABEL LIB): one GoogleTest executable, each test registered with ctest.
function(mcafrac_test name source label lib)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${lib} GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    MCAFRAC_FIXTURE_DIR="${PROJECT_SOURCE_DIR}/tests/fixtures"
    MCAFRAC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
endfunction()

# Unit tests: fast, hand-computed values.
mcafrac_test(test_config unit/test_config.cpp unit mcafrac_app)
mcafrac_test(test_criteria unit/test_criteria.cpp unit mcafrac_core)
mcafrac_test(test_geometry unit/test_geometry.cpp unit mcafrac_core)
mcafrac_test(test_pair_law unit/test_pair_law.cpp unit mcafrac_core)
mcafrac_test(test_simulation unit/test_simulation.cpp unit mcafrac_core)

# Verification against theory (the cases of `mcafrac verify`).
mcafrac_test(test_verification verification/test_verification.cpp verification mcafrac_app)

# Regression: the CLI and the output files, driven through the mcafrac executable.
add_test(NAME regression.vtu_output
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/regression/run_vtu_check.sh $<TARGET_FILE:mcafrac>
          ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/regression_vtu)
set_tests_properties(regression.vtu_output PROPERTIES LABELS regression TIMEOUT 60)
foreach(cli_case help no_config unknown_key bad_plane time_step unwritable valid_run
                 verify_list verify_json verify_unknown progress)
  add_test(NAME regression.cli.${cli_case}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/regression/test_cli.sh $<TARGET_FILE:mcafrac>
            ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli/${cli_case} ${cli_case})
  set_tests_properties(regression.cli.${cli_case} PROPERTIES LABELS regression TIMEOUT 60)
endforeach()

# Fracture: analytic break times, scaled threshold, symmetric pull-off, contact friction.
mcafrac_test(test_fracture verification/test_fracture.cpp verification mcafrac_app)

# Golden regression: a small punch pull-off up to crack initiation against stored results.
add_test(NAME regression.golden_small_punch
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/regression/run_golden.sh $<TARGET_FILE:mcafrac>
          ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/regression_golden)
set_tests_properties(regression.golden_small_punch PROPERTIES LABELS regression TIMEOUT 120)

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
# Fast step path vs the reference loops, and 1 vs 2 OpenMP threads (issue 5).
mcafrac_test(test_fast_path unit/test_fast_path.cpp unit mcafrac_core)

# The quasi-static layer: linearised law, stiffness, SPD, static patch (issue 7).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
mcafrac_test(test_stiffness unit/test_stiffness.cpp unit mcafrac_app)
target_link_libraries(test_stiffness PRIVATE Eigen3::Eigen)

# Verification against theory (the cases of `mcafrac verify`).
mcafrac_test(test_verification verification/test_verification.cpp verification mcafrac_app)

# Regression: the CLI and the output files, driven through the mcafrac executable.
add_test(NAME regression.vtu_output
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/regression/run_vtu_check.sh $<TARGET_FILE:mcafrac>
          ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/regression_vtu)
set_tests_properties(regression.vtu_output PROPERTIES LABELS regression TIMEOUT 60)
foreach(cli_case help no_config unknown_key bad_plane time_step unwritable memory valid_run
                 verify_list verify_json verify_unknown progress)
  add_test(NAME regression.cli.${cli_case}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/regression/test_cli.sh $<TARGET_FILE:mcafrac>
            ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli/${cli_case} ${cli_case})
  set_tests_properties(regression.cli.${cli_case} PROPERTIES LABELS regression TIMEOUT 60)
endforeach()

# Fracture: analytic break times, scaled threshold, symmetric pull-off, contact friction.
mcafrac_test(test_fracture verification/test_fracture.cpp verification mcafrac_app)
# Quasi-static vs explicit on a tiny punch (issue 7).
mcafrac_test(test_quasi_static verification/test_quasi_static.cpp verification mcafrac_app)
mcafrac_test(test_condensation verification/test_condensation.cpp verification mcafrac_app)
mcafrac_test(test_incremental verification/test_incremental.cpp verification mcafrac_app)

# Golden regression: a small punch pull-off up to crack initiation against stored results.
add_test(NAME regression.golden_small_punch
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/regression/run_golden.sh $<TARGET_FILE:mcafrac>
          ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/regression_golden)
set_tests_properties(regression.golden_small_punch PROPERTIES LABELS regression TIMEOUT 120)

# Slow checks of the punch pull-off (label `slow`: not in the default suite; run with
# `ctest --test-dir build -L slow`).
foreach(check size_effect loading_rate)
  add_test(NAME slow.punch_${check}
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/slow/punch_series.py $<TARGET_FILE:mcafrac>
            ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/slow_${check} ${check})
  set_tests_properties(slow.punch_${check} PROPERTIES LABELS slow TIMEOUT 3600)
endforeach()

# Study fits (src/study/fit.cpp): power laws of strength vs size, Eq. 9 profile, deviations.
mcafrac_test(test_fit unit/test_fit.cpp unit mcafrac_study)

# Study figures (scripts/study_report.py) on the fixture study tests/fixtures/study.
foreach(report_case full missing_profiles missing_runs bad_column no_inputs not_a_directory)
  add_test(NAME regression.study_report.${report_case}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/regression/test_study_report.sh ${PROJECT_SOURCE_DIR}
            ${CMAKE_CURRENT_BINARY_DIR}/study_report/${report_case} ${report_case})
  set_tests_properties(regression.study_report.${report_case} PROPERTIES LABELS regression
                       TIMEOUT 120)
endforeach()

# Corner exponents (src/study/corner.cpp): Rao's Eqs. 10-11 (frictionless punch) and the bonded
# Williams/Bogy punch corner, checked against closed-form limits (docs/corner.md).
mcafrac_test(test_corner unit/test_corner.cpp unit mcafrac_study)

# `mcafrac study` end to end, with an interrupted and resumed study.
add_test(NAME regression.study_resume
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/regression/test_study.sh $<TARGET_FILE:mcafrac>
          ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/regression_study)
set_tests_properties(regression.study_resume PROPERTIES LABELS regression TIMEOUT 300)
# The quasi-static study's mesh-dependent rerun by exact scaling against running it.
add_test(NAME regression.study_scaled_rerun
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/regression/test_study_scaled.sh $<TARGET_FILE:mcafrac>
          ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/study_scaled)
set_tests_properties(regression.study_scaled_rerun PROPERTIES LABELS regression TIMEOUT 120)

# Checkpoint/resume (issue 6): SIGKILL at seeded random points and resume, SIGTERM/SIGINT, and
# the malformed-checkpoint catalogue; all bit-for-bit against an uninterrupted run.
foreach(checkpoint_case kill sigterm bad)
  add_test(NAME regression.checkpoint.${checkpoint_case}
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/regression/test_checkpoint.py
            $<TARGET_FILE:mcafrac> ${PROJECT_SOURCE_DIR}
            ${CMAKE_CURRENT_BINARY_DIR}/checkpoint/${checkpoint_case} ${checkpoint_case})
  set_tests_properties(regression.checkpoint.${checkpoint_case} PROPERTIES LABELS regression
                       TIMEOUT 600)
endforeach()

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

# Verification against theory (the cases of `mcafrac verify`).
mcafrac_test(test_verification verification/test_verification.cpp verification mcafrac_app)

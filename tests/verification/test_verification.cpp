// Verification against theory (docs/verification.md): every case of src/verify/cases.cpp runs as
// one test; each of its checks must be within its stated tolerance.
#include "verify/cases.hpp"

#include <gtest/gtest.h>

namespace {

class Verification : public ::testing::TestWithParam<std::string> {};

TEST_P(Verification, AllChecksWithinTolerance) {
    const auto result = mcafrac::verify::run_case(GetParam());
    ASSERT_FALSE(result.checks.empty()) << "a case must compare something";
    for (const auto& c : result.checks)
        EXPECT_TRUE(c.passed()) << c.quantity << ": measured " << c.measured << ", expected "
                                << c.expected << ", error " << c.error() << " > tolerance "
                                << c.tolerance << (c.relative ? " (relative)" : " (absolute)");
}

std::vector<std::string> case_names() {
    std::vector<std::string> names;
    for (const auto& c : mcafrac::verify::all_cases())
        names.push_back(c.name);
    return names;
}

std::string test_name(const ::testing::TestParamInfo<std::string>& param) {
    std::string n = param.param;
    for (char& ch : n)
        if (ch == '.')
            ch = '_';
    return n;
}

INSTANTIATE_TEST_SUITE_P(Cases, Verification, ::testing::ValuesIn(case_names()), test_name);

} // namespace

// The verification cases (issue "core", docs/verification.md): each compares a measured figure
// with theory and states its tolerance. The same cases run under ctest and `mcafrac verify`.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace mcafrac::verify {

/// One compared quantity. Passed when |measured − expected| ≤ tolerance·(relative ? |expected| :
/// 1).
struct Check {
    std::string quantity;
    double measured = 0;
    double expected = 0;
    double tolerance = 0;
    bool relative = true;

    double error() const; ///< relative or absolute error, as the tolerance is stated
    bool passed() const;
};

struct CaseResult {
    std::string name;
    std::vector<Check> checks;
    double seconds = 0;
    bool passed() const;
};

struct Case {
    std::string name;        ///< e.g. "patch.uniaxial"
    std::string description; ///< one line: set-up and what is compared
    std::function<CaseResult()> run;
};

/// All cases, in a fixed order.
const std::vector<Case>& all_cases();

/// Runs the case called `name` (throws std::invalid_argument when unknown).
CaseResult run_case(const std::string& name);

} // namespace mcafrac::verify

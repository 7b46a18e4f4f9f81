// The `mcafrac run` driver for run.solver = "quasi_static": sequentially linear breaking
// (static/sla.hpp) with the explicit run's outputs (docs/quasi_static.md §5).
#pragma once

#include "app/run.hpp"
#include "app/setup.hpp"
#include "io/config.hpp"
#include "static/sla.hpp"

namespace mcafrac {

/// The options of the experiment's quasi-static solve: driven row and component, support row,
/// fracture rule (the rest at their defaults; no zone).
qs::SlaOptions sla_options(const Experiment& ex);

/// Runs `cfg` with the quasi-static solver. Exit code and exceptions as run_experiment.
int run_quasi_static(const Config& cfg, const RunOptions& opt);

} // namespace mcafrac

// The `mcafrac run` driver: builds the experiment, steps it, writes the outputs.
#pragma once

#include "io/config.hpp"

#include <string>

namespace mcafrac {

struct RunOptions {
    std::string out_dir;     ///< output directory (created)
    std::string config_name; ///< shown in logs and summary.json
    bool progress = true;    ///< progress display on stderr
    bool force = false;      ///< skip the memory estimate check
};

/// Runs `cfg` to its end. Returns the exit code: 0 on success, 1 on a run failure (numerical
/// blow-up, I/O error during the run). Throws ConfigError — before anything is written — for
/// bad input, including an output directory that cannot be created.
int run_experiment(const Config& cfg, const RunOptions& opt);

} // namespace mcafrac

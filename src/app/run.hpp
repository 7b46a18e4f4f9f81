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
/// SIGINT/SIGTERM stop it at the end of a step: it then writes a checkpoint, summary.json with
/// status "interrupted", and returns 128 + the signal number (130, 143).
/// With run.checkpoint_every / run.checkpoint_interval it also writes checkpoints as it goes.
int run_experiment(const Config& cfg, const RunOptions& opt);

/// Continues the run in `dir` from its checkpoint (docs/robustness.md); opt.out_dir and
/// opt.config_name are taken from the directory and the checkpoint. Same exit codes as
/// run_experiment. Throws CheckpointError (io/checkpoint.hpp) for a missing, damaged or
/// mismatched checkpoint, ConfigError for an unusable directory.
int resume_experiment(const std::string& dir, RunOptions opt);

} // namespace mcafrac

// Pieces shared by the explicit run driver (run.cpp) and the quasi-static one
// (static/sla_run.cpp): the output directory, the CSV layouts and the sample description of
// summary.json, so that both solvers write the same files.
#pragma once

#include "app/run.hpp"
#include "app/setup.hpp"
#include "core/simulation.hpp"
#include "io/vtu.hpp"

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace mcafrac {

/// The component c of a reaction.
double component(const Reaction& r, Component c);

/// Throws ConfigError(option, …) unless a file can be created in `dir`.
void check_writable(const std::string& dir, const std::string& option);

/// Creates `dir` and removes the outputs (and checkpoints) of an earlier run in it
/// (ConfigError naming --out).
void prepare_directory(const std::string& dir);

/// Columns of load.csv and broken_pairs.csv.
std::vector<std::string> load_columns();
std::vector<std::string> broken_pairs_columns();

/// One broken_pairs.csv line for pair p of `sim`, broken at (step, time) with failure index f.
std::string broken_pair_line(const Simulation& sim, long step, double time, std::size_t p,
                             double f);

/// The sample's description in summary.json: elements (per body), rows, pairs, interface pairs.
void describe_sample(nlohmann::ordered_json& j, const Simulation& sim);

/// The configuration with the values actually used (loading velocity and ramp time resolved),
/// so that re-running it reproduces the run exactly.
Config resolved_config(const Config& cfg_in, const Experiment& ex);

/// The start of a run: builds the experiment (ConfigError before anything is written), prepares
/// the output directory, writes config.resolved.toml (the values actually used, so that re-running
/// it reproduces the run) and prints the sample line without its end. Returns the resolved config.
Config begin_run(const Config& cfg_in, const RunOptions& opt, Experiment& ex);

/// What a loading run measured, for summary.json.
struct RunResult {
    double final_displacement = 0; ///< m
    std::string stop_reason;
    double peak = 0, displacement_at_peak = 0; ///< N/m, m
    long broken = 0;
    double first_break_force = 0; ///< N/m (used when broken > 0)
};
/// The result keys of summary.json, from final_displacement_m to threshold_factor.
void describe_result(nlohmann::ordered_json& j, const Experiment& ex, const Config& cfg,
                     const RunResult& r);

/// Writes VTU frame `frame` of `sim` (vtu/elements_NNNNNN.vtu, and vtu/pairs_NNNNNN.vtu when
/// `pairs`) into `dir`, adds it to the series at time `t` (s) and increments `frame`.
void write_frame(const std::string& dir, const Simulation& sim, double t, bool pairs, int& frame,
                 PvdSeries& elements, PvdSeries& pair_series);

/// The stderr line naming the sample at the start of a run.
void print_sample(const std::string& name, const Simulation& sim);

} // namespace mcafrac

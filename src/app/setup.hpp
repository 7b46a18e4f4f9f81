// From a validated Config to a ready-to-run experiment: lattice, model, time step and the
// boundary conditions of the loading mode (docs/model.md §7, §13).
#pragma once

#include "core/simulation.hpp"
#include "io/config.hpp"

#include <limits>
#include <memory>
#include <string>

namespace mcafrac {

/// The experiment: the simulation plus what the driver needs to load it and measure it.
struct Experiment {
    std::unique_ptr<Simulation> sim;
    std::string driven_group;        ///< e.g. "punch.top": moved at the loading velocity
    std::string support_group;       ///< e.g. "half_space.bottom": held
    std::string support_body;        ///< e.g. "half_space": the body whose top row is profiled
    Component driven = Component::y; ///< loaded component (y for tension, x for shear)
    Motion motion;                   ///< the driven row's prescribed motion
    double contact_width = 0;        ///< 2a0 (m): nominal stress = force / contact_width
    double sample_height = 0;        ///< H + h (m)
    double critical_time_step = 0;   ///< Δt_crit (s)
    double end_time = 0;             ///< time at which the driven row reaches max_displacement (s)
    long total_steps = 0;            ///< steps to end_time (capped by run.max_steps)
    double threshold_factor = 1;     ///< (d0/d)^λ applied to every strength (paper Eq. 12)
    double detachment_hold = 0;      ///< time the force must stay below the fraction (s)
};

/// Peak tracking and the detachment test of a loading run: detached once bonds have broken and
/// the driven force has stayed below `fraction` × peak for `hold` seconds.
class LoadMonitor {
public:
    LoadMonitor(double fraction, double hold) : fraction_(fraction), hold_(hold) {}
    /// Feeds the force (N/m) and displacement (m) at time t (s); `broken` = pairs broken so far.
    void update(double t, double force, double displacement, long broken);
    bool detached() const { return detached_; }
    double peak() const { return peak_; }
    double displacement_at_peak() const { return u_peak_; }
    /// Force at the step of the first broken pair (crack initiation); NaN if none broke.
    double first_break_force() const { return first_break_; }

    /// Everything the monitor carries between updates (for checkpoints).
    struct State {
        double peak, u_peak, low_since, first_break;
        bool detached;
    };
    State state() const { return {peak_, u_peak_, low_since_, first_break_, detached_}; }
    void restore(const State& s) {
        peak_ = s.peak, u_peak_ = s.u_peak, low_since_ = s.low_since;
        first_break_ = s.first_break, detached_ = s.detached;
    }

private:
    double fraction_, hold_;
    double peak_ = -1e300, u_peak_ = 0;
    double low_since_ = -1;
    double first_break_ = std::numeric_limits<double>::quiet_NaN();
    bool detached_ = false;
};

/// Builds the experiment. Throws ConfigError (naming the key) for inputs that pass the schema
/// but not the model: a time step above the stable limit, an element size that leaves a body
/// empty, … Nothing is written.
/// With `force`, the memory estimate is not checked.
Experiment build_experiment(const Config& cfg, bool force = false);

/// Elements the sample will hold (from the body areas; within a few rows of the exact count).
double estimated_elements(const Config& cfg);
/// Memory a run of `cfg` needs (bytes): estimated_elements × the estimate per element of its
/// solver (bytes_per_element_estimate, condensed_bytes_per_element_estimate or, with
/// run.zone = "all", quasi_static_bytes_per_element_estimate).
double estimated_memory(const Config& cfg);
/// Upper bound of the memory per element of an explicit run, stores, pairs, lattice and
/// construction temporaries included (bytes). mcafrac-bench measures the steady value
/// (docs/performance.md).
inline constexpr double bytes_per_element_estimate = 1536.0;
/// The same for run.solver = "quasi_static", dominated by the Cholesky factor, whose fill grows
/// like log N: measured peaks 15 kB (d = 1 mm), 17.7 kB (0.5 mm) and 20 kB per element
/// (0.25 mm, still rising when stopped) on the paper's sample (docs/quasi_static.md §7).
inline constexpr double quasi_static_bytes_per_element_estimate = 24576.0;
/// The same with the condensation onto the breaking zone (run.zone = "auto", the default): one
/// supernodal factor, no updatable copy of it; measured 15.5 kB (0.5 mm, peak RSS) and 13 kB per
/// element (0.25 mm).
inline constexpr double condensed_bytes_per_element_estimate = 16384.0;
/// Memory available to this process (MemAvailable of /proc/meminfo, bytes); 0 if unknown.
double available_memory();

/// Loading velocity actually used (m/s): loading.velocity, or strain_rate × sample height.
double loading_velocity(const Config& cfg);

} // namespace mcafrac

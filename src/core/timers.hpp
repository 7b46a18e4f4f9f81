// Wall-clock timer per named phase of the time step.
#pragma once

#include <array>
#include <chrono>
#include <string_view>

namespace mcafrac {

enum class Phase {
    kick_drift,  ///< first half kick, drift, imposed positions
    kinematics,  ///< pair kinematics
    mean_stress, ///< mean-stress predictor
    pair_update, ///< pair stress update (bonded/unbonded, viscous)
    tensors,     ///< element stress tensors
    criteria,    ///< fracture criteria
    forces,      ///< forces and torques
    kick_bc,     ///< second half kick, imposed velocities
    fused,       ///< fast path's sweep: kinematics, mean_stress, pair_update, tensors, forces
                 ///< (and in a step the half kick of kick_bc)
    count
};

constexpr std::array<std::string_view, static_cast<int>(Phase::count)> phase_names{
    "kick_drift", "kinematics", "mean_stress", "pair_update", "tensors",
    "criteria",   "forces",     "kick_bc",     "fused"};

class PhaseTimers {
public:
    using clock = std::chrono::steady_clock;
    /// Starts timing `p`, stopping the phase that was running.
    void start(Phase p) {
        const auto now = clock::now();
        stop_at(now);
        current_ = static_cast<int>(p);
        t0_ = now;
    }
    void stop() { stop_at(clock::now()); }
    double seconds(Phase p) const { return total_[static_cast<int>(p)]; }
    /// Sets the accumulated time of `p` (s), e.g. from a checkpoint.
    void set_seconds(Phase p, double s) { total_[static_cast<int>(p)] = s; }
    double total() const {
        double s = 0;
        for (double t : total_)
            s += t;
        return s;
    }

private:
    void stop_at(clock::time_point now) {
        if (current_ >= 0)
            total_[current_] += std::chrono::duration<double>(now - t0_).count();
        current_ = -1;
    }
    std::array<double, static_cast<int>(Phase::count)> total_{};
    int current_ = -1;
    clock::time_point t0_;
};

} // namespace mcafrac

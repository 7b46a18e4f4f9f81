// The `mcafrac run` driver for run.solver = "quasi_static": sequentially linear breaking
// (static/sla.hpp) with the explicit run's outputs (docs/quasi_static.md §5).
#pragma once

#include "app/run.hpp"
#include "app/setup.hpp"
#include "io/config.hpp"
#include "static/incremental.hpp"
#include "static/sla.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace mcafrac {

namespace qs {

/// The box around the elements of the interface pairs (the contact), and the distance of a point
/// from it (0 inside).
struct ContactBox {
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    explicit ContactBox(const Simulation& sim) {
        for (std::size_t p = 0; p < sim.pr.m; ++p)
            if (sim.pr.interface[p])
                for (const int e : {sim.pr.i[p], sim.pr.j[p]}) {
                    x0 = std::min(x0, sim.el.x_ref[e]);
                    x1 = std::max(x1, sim.el.x_ref[e]);
                    y0 = std::min(y0, sim.el.y_ref[e]);
                    y1 = std::max(y1, sim.el.y_ref[e]);
                }
    }
    double distance(double x, double y) const {
        return std::hypot(std::max({x0 - x, 0.0, x - x1}), std::max({y0 - y, 0.0, y - y1}));
    }
};

/// The inner zone's margins around the contact box, per side (m): left (−x), right (+x), below
/// (−y), above (+y). An element is in the zone when its distances beyond the box, each divided by
/// the margin of its side, have a 2-norm ≤ 1 (with four equal margins: within that distance of
/// the box, as the breaking zone).
struct SideMargins {
    double side[4];
    explicit SideMargins(double all) : side{all, all, all, all} {}
    double largest() const { return std::max({side[0], side[1], side[2], side[3]}); }
    /// Distances beyond the box in x and y (≥ 0) and the indices of their sides.
    static void beyond(const ContactBox& b, double x, double y, double& dx, int& sx, double& dy,
                       int& sy) {
        dx = x < b.x0 ? b.x0 - x : std::max(x - b.x1, 0.0);
        sx = x < b.x0 ? 0 : 1;
        dy = y < b.y0 ? b.y0 - y : std::max(y - b.y1, 0.0);
        sy = y < b.y0 ? 2 : 3;
    }
    bool contains(const ContactBox& b, double x, double y) const {
        double dx, dy;
        int sx, sy;
        beyond(b, x, y, dx, sx, dy, sy);
        return std::hypot(dx / side[sx], dy / side[sy]) <= 1.0;
    }
};

/// The inner zone of run.zone = "auto": the elements of every body within the side margins.
std::vector<std::uint8_t> inner_zone(const Simulation& sim, const SideMargins& mg);

/// The side margins after a pair outside the inner zone was found: only the sides beyond which
/// one of its elements lies grow (the damage runs into the half-space, not into the punch above
/// the contact), each ×factor and at least to that element + two element sizes (×√2 when the
/// element lies beyond two sides, so that it is inside afterwards).
SideMargins grown_sides(const Simulation& sim, SideMargins mg, std::size_t pair, double d,
                        double factor);

} // namespace qs

/// The options of the experiment's quasi-static solve: driven row and component, support row,
/// fracture rule (the rest at their defaults; no zone).
qs::SlaOptions sla_options(const Experiment& ex);
/// The same for the incremental path (run.static_path = "incremental").
qs::IncrementalOptions incremental_options(const Experiment& ex);

/// Runs `cfg` with the quasi-static solver. Exit code and exceptions as run_experiment.
int run_quasi_static(const Config& cfg, const RunOptions& opt);

} // namespace mcafrac

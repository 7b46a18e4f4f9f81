// The incremental quasi-static path (docs/quasi_static.md §3.3) on a tiny punch: the same linear
// problem as the proportional path before the first break, and, along the whole path with
// breaks and friction, the invariants the path must keep without any reference solution:
// equilibrium after every release, no bonded pair above its threshold, Coulomb's inequality on
// every closed face, open faces traction-free.
#include "app/setup.hpp"
#include "static/incremental.hpp"
#include "static/sla.hpp"
#include "static/sla_run.hpp"

#include "tiny_punch.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace mcafrac {
namespace {

TEST(IncrementalPath, SameLinearProblemAsProportionalBeforeTheFirstBreak) {
    for (const auto& [e, mode] : {std::pair{1.0, "tension"}, std::pair{10.0, "shear"}}) {
        const Config cfg = tiny_punch(e, mode);
        Experiment ex = build_experiment(cfg);
        qs::Sla sla(*ex.sim, sla_options(ex));
        sla.solve();
        std::vector<std::size_t> crit;
        const double u_break = 1.0 / sla.critical(crit);
        qs::IncrementalPath path(*ex.sim, incremental_options(ex));
        // Both solve the same K u = b: the proportional solve to 10⁻⁸ of the load, this one to
        // 10⁻¹⁰; 10⁻⁷ leaves a factor 10 for the conditioning of the reaction.
        EXPECT_NEAR(path.initial_stiffness() / sla.force(), 1.0, 1e-7) << mode;
        qs::PathSegment seg;
        while (seg.broken.empty())
            seg = path.advance(1.0);
        // The first break is the first crossing of the same linear criterion values: it agrees
        // to the tie margin (10⁻⁶) and the same pairs break first. Pairs within the tie margin
        // (here the symmetric pairs under the punch) break together, listed by the path in the
        // order it found them, which round-off decides: compared as sets.
        EXPECT_NEAR(path.load() / u_break, 1.0, 2e-6) << mode;
        std::vector<std::size_t> first(seg.broken.begin(), seg.broken.end());
        std::sort(first.begin(), first.end());
        EXPECT_EQ(first, crit) << mode;
        EXPECT_NEAR(path.force() / (u_break * sla.force()), 1.0, 2e-6) << mode;
    }
}

TEST(IncrementalPath, KeepsEquilibriumThresholdsAndCoulombAlongThePath) {
    for (const auto& [e, mode] : {std::pair{1.0, "shear"}, std::pair{1.0, "tension"}}) {
        const Config cfg = tiny_punch(e, mode);
        Experiment ex = build_experiment(cfg);
        const qs::IncrementalOptions io = incremental_options(ex);
        qs::IncrementalPath path(*ex.sim, io);
        const qs::StaticModel& m = path.model();
        const double mu = io.friction;
        long points = 0, breaks = 0, closed = 0, sliding = 0;
        double peak = 0;
        while (path.load() < cfg.run.max_displacement && !path.interface_open()) {
            const qs::PathSegment seg = path.advance(cfg.run.max_displacement);
            breaks += long(seg.broken.size());
            peak = std::max(peak, path.force());
            const qs::LinearState& s = path.state();
            // Contact conditions hold to 2·10⁻⁶ of the largest stress: events within the tie
            // margin (10⁻⁶ along the path) happen together, so a face may change state up to
            // that far before its edge, and a face the cycle guard holds open closes once
            // pressed by 10⁻⁶ of that stress.
            double smax = 0;
            for (std::size_t p = 0; p < m.pairs(); ++p)
                smax = std::max(smax, std::abs(s.sigma[p]) + std::abs(s.tau[p]));
            const double tol = 2e-6 * smax;
            for (std::size_t p = 0; p < m.pairs(); ++p) {
                if (m.bonded(p)) {
                    // Events within the tie margin (10⁻⁶ of the load) happen together, so a pair
                    // may exceed its threshold by that much; more would be a missed crossing. A
                    // point with a residual (a traction dropped by a break or a fragment) may
                    // put pairs above it: they break at once in the release that follows.
                    if ((!io.rule.interface_only || ex.sim->pr.interface[p]) && !path.pending()) {
                        ASSERT_LE(m.failure_index(s, path.tensors(), p, io.rule), 1.0 + 1e-5)
                            << mode << " pair " << p << " at U = " << path.load();
                    }
                    continue;
                }
                switch (m.face(p)) {
                case qs::Face::open:
                    ASSERT_EQ(s.sigma_t[p], 0.0);
                    ASSERT_EQ(s.tau_t[p], 0.0);
                    if (!path.released(p)) { // a fragment's faces open in compression
                        ASSERT_GE(s.sigma[p], -tol) << "open face pressed, pair " << p;
                    }
                    break;
                case qs::Face::stick:
                case qs::Face::slip:
                    ++closed;
                    sliding += m.face(p) == qs::Face::slip;
                    ASSERT_LE(s.sigma_t[p], tol)
                        << "closed face in tension, pair " << p << " (rate violations "
                        << path.counters().rate_violations << ")";
                    ASSERT_LE(std::abs(s.tau_t[p]), mu * std::abs(s.sigma_t[p]) * (1 + 1e-6) + tol)
                        << "Coulomb violated, pair " << p;
                    break;
                }
            }
            if (!path.pending()) {
                // Equilibrium: the free DOFs' internal forces, relative to the peak driven force
                // per driven element. Each direction solve stops at 10⁻¹⁰ of its right-hand side
                // and the path releases residuals above 10⁻⁹ of the load's; 10⁻⁶ leaves room for
                // the accumulation over the path's hundreds of segments.
                std::vector<double> f;
                m.internal_forces(s, f);
                const qs::FreeDofs free(m);
                double worst = 0;
                int worst_dof = -1;
                for (const int g : free.global)
                    if (!path.dof_locked(g) && std::abs(f[std::size_t(g)]) > worst)
                        worst = std::abs(f[std::size_t(g)]), worst_dof = g;
                const double scale = peak / double(io.driven_elements.size());
                // Force balance: the driven row's reaction is the support's (no force may go
                // into a lock; §3.3), to the same 10⁻⁶ of the peak.
                ASSERT_NEAR(path.force(), path.support_force(), 1e-6 * peak)
                    << mode << " at U = " << path.load();
                if (scale > 0) {
                    ASSERT_LE(worst, 1e-6 * scale)
                        << mode << " at U = " << path.load() << ", DOF " << worst_dof
                        << ", unconverged solves " << path.counters().unconverged << ", fragments "
                        << path.counters().fragments;
                }
            }
            ++points;
            ASSERT_LT(points, 200000) << "no end to the path";
        }
        const auto& c = path.counters();
        std::printf("%s: %ld points, %ld breaks, peak %.6g N/m, %ld closed face-points (%ld "
                    "sliding), work %.6g J/m, %ld unconverged solves, %ld fragments released, "
                    "%ld mechanism locks\n",
                    mode, points, breaks, peak, closed, sliding, path.work(), c.unconverged,
                    c.fragments, c.mechanism_locks);
        EXPECT_GT(breaks, 0) << mode;
        if (std::string(mode) == "shear") {
            EXPECT_GT(sliding, 0) << "the shear case must exercise friction";
        }
        EXPECT_GE(path.work(), 0.0);
    }
}

TEST(IncrementalPath, RunWritesTheOutputsOfTheExplicitRun) {
    // `mcafrac run` with run.static_path = "incremental": summary.json's strength is the largest
    // nominal stress of load.csv, its first row is the unloaded state, and the
    // broken pairs are listed once each.
    namespace fs = std::filesystem;
    const fs::path dir = fs::temp_directory_path() / "mcafrac_test_incremental_run";
    fs::remove_all(dir);
    Config cfg = tiny_punch(1.0, "shear");
    cfg.run.solver = "quasi_static";
    cfg.run.static_path = "incremental";
    cfg.output.snapshots = 2;
    const auto j = quasi_static_summary(cfg, dir);
    EXPECT_EQ(j["static_path"], "incremental");
    std::ifstream load(dir / "load.csv");
    std::string line;
    std::getline(load, line); // header
    double fmax = 0;          // largest nominal stress (Pa)
    long rows = 0;
    while (std::getline(load, line)) {
        double v[9];
        ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &v[0], &v[1],
                              &v[2], &v[3], &v[4], &v[5], &v[6], &v[7], &v[8]),
                  9)
            << line;
        EXPECT_TRUE(std::isnan(v[7])) << "elastic energy is not ½FU with friction: " << line;
        if (rows == 0) {
            EXPECT_EQ(v[2], 0.0);
            EXPECT_EQ(v[3], 0.0);
        }
        fmax = std::max(fmax, v[4]);
        ++rows;
    }
    EXPECT_GT(rows, 10);
    // load.csv holds 10 significant digits.
    EXPECT_NEAR(j["strength_Pa"].get<double>() / fmax, 1.0, 1e-9);
    std::ifstream broken(dir / "broken_pairs.csv");
    long lines = -1;
    while (std::getline(broken, line))
        ++lines;
    EXPECT_EQ(lines, j["broken_pairs"].get<long>());
    EXPECT_TRUE(fs::exists(dir / "elements.pvd"));
    EXPECT_TRUE(fs::exists(dir / "config.resolved.toml"));
    fs::remove_all(dir);
}

} // namespace
} // namespace mcafrac

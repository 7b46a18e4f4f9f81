// Cross-validation of the quasi-static solver with the explicit one on a tiny punch
// (docs/quasi_static.md §6): the elastic stiffness and the force at the first break.
#include "app/setup.hpp"
#include "static/sla.hpp"
#include "static/sla_run.hpp"

#include "tiny_punch.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

namespace mcafrac {
namespace {

struct Explicit {
    double slope = 0;       ///< least-squares F/U over the loading before the first break
    double first_break = 0; ///< force at the first break (N/m)
    double mismatch = 0;    ///< largest |F_top − F_bottom|/F_top over that fit
};

double component(const Reaction& r, Component c) {
    return c == Component::x ? r.fx : r.fy;
}

Explicit run_explicit(const Config& cfg) {
    Experiment ex = build_experiment(cfg);
    Simulation& sim = *ex.sim;
    sim.initialize();
    std::vector<double> us, fs, ms;
    Explicit out;
    for (long s = 1; s <= ex.total_steps; ++s) {
        sim.step();
        const double f = component(sim.reaction(ex.driven_group), ex.driven);
        if (sim.broken_pairs() > 0) {
            out.first_break = f;
            break;
        }
        const double u = ex.motion.displacement(sim.time());
        if (sim.time() > 2 * ex.motion.ramp_time && s % 10 == 0) { // after the start-up transient
            const double b = -component(sim.reaction(ex.support_group), ex.driven);
            us.push_back(u);
            fs.push_back(f);
            ms.push_back(std::abs(f - b) / std::abs(f));
        }
    }
    // F = k U + c: the offset absorbs the lag of the wave front behind the driven row.
    const double n = double(us.size());
    double su = 0, sf = 0, suu = 0, suf = 0;
    for (std::size_t k = 0; k < us.size(); ++k) {
        su += us[k], sf += fs[k], suu += us[k] * us[k], suf += us[k] * fs[k];
        out.mismatch = std::max(out.mismatch, ms[k]);
    }
    out.slope = (n * suf - su * sf) / (n * suu - su * su);
    return out;
}

struct Static {
    double stiffness = 0, first_break = 0;
};

Static run_static(const Config& cfg) {
    Experiment ex = build_experiment(cfg);
    qs::Sla sla(*ex.sim, sla_options(ex));
    sla.solve();
    std::vector<std::size_t> crit;
    const double f = sla.critical(crit);
    return {sla.force(), sla.force() / f};
}

TEST(QuasiStatic, MatchesExplicitStiffnessAndFirstBreak) {
    for (const auto& [e, mode] : {std::pair{1.0, "tension"}, std::pair{10.0, "shear"}}) {
        const Config cfg = tiny_punch(e, mode);
        const Explicit x = run_explicit(cfg);
        const Static s = run_static(cfg);
        // The explicit run is quasi-static to within its top/bottom force mismatch; the
        // stiffness and the first-break force may differ by that much (plus 0.2 % for the
        // fit and the step at which the break is detected).
        const double tol = 2 * x.mismatch + 2e-3;
        std::printf("%s e=%g: stiffness explicit %.6g static %.6g (tol %.3g); first break "
                    "explicit %.6g static %.6g\n",
                    mode, e, x.slope, s.stiffness, tol, x.first_break, s.first_break);
        EXPECT_NEAR(x.slope / s.stiffness, 1.0, tol) << mode;
        EXPECT_NEAR(x.first_break / s.first_break, 1.0, tol + 0.01) << mode;
    }
}

} // namespace
} // namespace mcafrac

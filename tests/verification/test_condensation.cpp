// The condensed quasi-static solver (docs/quasi_static.md §4.2) against the uncondensed one: the
// same breaking sequence and the same forces, since the condensation is exact (a Schur
// complement, no approximation); and a zone that is too small is detected, not silently used.
#include "app/setup.hpp"
#include "static/sla.hpp"
#include "static/sla_run.hpp"
#include "tiny_punch.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <vector>

namespace mcafrac {
namespace {

Config small_punch(const std::string& mode, double e, const std::string& run_extra = "",
                   const std::string& fracture_extra = "") {
    char text[900];
    std::snprintf(text, sizeof text,
                  "version = 1\n[geometry]\nelement_size = 1e-3\nhalf_space_width = 0.03\n"
                  "half_space_height = 0.014\npunch_width = 0.008\npunch_height = 0.006\n"
                  "[materials.punch]\nyoungs_modulus = %g\n[loading]\nmode = \"%s\"\n"
                  "strain_rate = 0.3\n[fracture]\ncriterion = \"von_mises\"\n%s"
                  "[run]\nmax_displacement = 1e-4\n%s",
                  200e9 * e, mode.c_str(), fracture_extra.c_str(), run_extra.c_str());
    return parse_config(text);
}

qs::SlaOptions options(const Experiment& ex) {
    qs::SlaOptions o = sla_options(ex);
    // The sample is mirror-symmetric, so pairs tie; both solvers refine to 1e-8, which sets the
    // noise of the failure indices; the default tie margin (1e-6) groups them in both.
    return o;
}

struct History {
    std::vector<std::size_t> broken; ///< pairs in breaking order
    std::vector<double> force;       ///< unit-displacement force after each solve (N/m per m)
    std::vector<double> support;     ///< support reaction after each solve
    std::vector<double> u0;          ///< displacement field of the first solve
    int growths = 0;                 ///< zone growths (calls of `grow`)
};

/// Sequentially linear breaking for `breaks` steps, until the punch has come off (beyond, only the
/// regularisation holds the loose punch, and the solution is its round-off). A ZoneTooSmall is
/// passed to `grow` (which changes the zone; the state is then solved again), or rethrown.
History run(qs::Sla& sla, int breaks,
            const std::function<void(const qs::ZoneTooSmall&)>& grow = nullptr) {
    History h;
    sla.solve();
    h.force.push_back(sla.force());
    h.support.push_back(sla.support_force());
    h.u0 = sla.displacement();
    std::vector<std::size_t> crit;
    for (int k = 0; k < breaks; ++k) {
        double f = 0;
        try {
            f = sla.critical(crit);
        } catch (const qs::ZoneTooSmall& z) {
            if (!grow)
                throw;
            ++h.growths;
            grow(z);
            sla.solve();
            --k;
            continue;
        }
        if (!(f > 0))
            break;
        h.broken.insert(h.broken.end(), crit.begin(), crit.end());
        sla.break_pairs(crit);
        sla.solve();
        h.force.push_back(sla.force());
        h.support.push_back(sla.support_force());
        if (sla.interface_open() || sla.force() < 1e-6 * h.force[0])
            break;
    }
    return h;
}

/// Elements of every body within `margin` of the contact box (an inner zone).
std::vector<std::uint8_t> near_contact(const Experiment& ex, double margin) {
    const Simulation& sim = *ex.sim;
    const double a = 0.5 * ex.contact_width, top = 0.014;
    std::vector<std::uint8_t> z(sim.el.n, 0);
    for (std::size_t e = 0; e < sim.el.n; ++e) {
        const double dx = std::max(std::abs(sim.el.x_ref[e]) - a, 0.0);
        const double dy = std::abs(top - sim.el.y_ref[e]);
        z[e] = std::hypot(dx, dy) <= margin;
    }
    return z;
}

/// Zone = the punch and the half-space within `margin` of the contact box.
std::vector<std::uint8_t> zone_of(const Experiment& ex, double margin) {
    const Simulation& sim = *ex.sim;
    const Lattice& lat = sim.lattice();
    const int punch = lat.body.at(std::size_t(lat.groups.at(ex.driven_group).at(0)));
    const double a = 0.5 * ex.contact_width, top = 0.014;
    std::vector<std::uint8_t> z(sim.el.n, 0);
    for (std::size_t e = 0; e < sim.el.n; ++e) {
        const double dx = std::max(std::abs(sim.el.x_ref[e]) - a, 0.0);
        const double dy = std::max(top - sim.el.y_ref[e], 0.0);
        z[e] = lat.body[e] == punch || std::hypot(dx, dy) <= margin;
    }
    return z;
}

TEST(Condensation, SameBreaksAndForcesAsTheFullSolve) {
    for (const auto& [mode, e] : {std::pair{"tension", 1.0}, std::pair{"tension", 10.0}}) {
        const Config cfg = small_punch(mode, e);
        Experiment full_ex = build_experiment(cfg), zone_ex = build_experiment(cfg);
        qs::Sla full(*full_ex.sim, options(full_ex));
        qs::SlaOptions zo = options(zone_ex);
        zo.zone = zone_of(zone_ex, 3e-3);
        qs::Sla zoned(*zone_ex.sim, zo);
        ASSERT_NE(zoned.condensation(), nullptr);
        ASSERT_LT(zoned.condensed_dofs(), 3 * std::int64_t(zone_ex.sim->el.n) / 2);
        const History a = run(full, 40), b = run(zoned, 40);
        ASSERT_GE(a.broken.size(), 10u) << mode << " e=" << e; // the test must exercise breaks
        // The condensation is exact: the factorisations differ only by their elimination
        // order, so forces agree to a few hundred ulps of the 1e-8 refinement tolerance times
        // the conditioning; 1e-7 relative leaves room for that and would catch any error in
        // the Schur complement (a missing coupling changes the stiffness by O(1) %).
        std::size_t first = 0;
        while (first < std::min(a.broken.size(), b.broken.size()) &&
               a.broken[first] == b.broken[first])
            ++first;
        ASSERT_EQ(a.broken, b.broken)
            << mode << " e=" << e << ": first difference at break " << first << " of "
            << a.broken.size() << "/" << b.broken.size();
        ASSERT_EQ(a.force.size(), b.force.size());
        // Relative to the initial force: the last solve is the detached punch, whose force is
        // the regularisation's (about 1e-9 of the initial one) and meaningless in relative terms.
        for (std::size_t k = 0; k < a.force.size(); ++k) {
            EXPECT_NEAR(b.force[k], a.force[k], 1e-7 * a.force[0]) << mode << " solve " << k;
            EXPECT_NEAR(b.support[k], a.support[k], 1e-7 * a.force[0]) << mode << " solve " << k;
        }
        // The full displacement field (the R part comes from the back substitution).
        const auto& ua = a.u0;
        const auto& ub = b.u0;
        double du = 0, umax = 0;
        for (std::size_t k = 0; k < ua.size(); ++k) {
            du = std::max(du, std::abs(ua[k] - ub[k]));
            umax = std::max(umax, std::abs(ua[k]));
        }
        EXPECT_LT(du, 1e-7 * umax) << mode;
        std::printf("%s e=%g: %zu breaks identical, condensed DOFs %lld of %zu, max |du| %.3g "
                    "of %.3g\n",
                    mode, e, a.broken.size(), (long long)zoned.condensed_dofs(),
                    3 * zone_ex.sim->el.n, du, umax);
    }
}

TEST(Condensation, ZoneWithoutTheCriticalPairIsRejected) {
    const Config cfg = small_punch("tension", 1.0);
    Experiment ex = build_experiment(cfg);
    qs::SlaOptions o = options(ex);
    // Only the upper half of the punch: the pairs at the contact corners, which break first,
    // are outside.
    o.zone.assign(ex.sim->el.n, 0);
    for (std::size_t e = 0; e < ex.sim->el.n; ++e)
        o.zone[e] = ex.sim->el.y_ref[e] > 0.014 + 0.003;
    qs::Sla sla(*ex.sim, o);
    sla.solve();
    std::vector<std::size_t> crit;
    EXPECT_THROW(sla.critical(crit), qs::ZoneTooSmall);
}

// Growing the zone in the middle of a run (what `mcafrac run` does on ZoneTooSmall) condenses
// again at the current faces and continues with the uncondensed sequence.
TEST(Condensation, GrowingTheZoneMidRunKeepsTheSequence) {
    const Config cfg = small_punch("tension", 1.0);
    Experiment full_ex = build_experiment(cfg), zone_ex = build_experiment(cfg);
    qs::Sla full(*full_ex.sim, options(full_ex));
    qs::SlaOptions zo = options(zone_ex);
    zo.zone.assign(zone_ex.sim->el.n, 0);
    for (std::size_t e = 0; e < zone_ex.sim->el.n; ++e) // upper punch: too small from the start
        zo.zone[e] = zone_ex.sim->el.y_ref[e] > 0.014 + 0.003;
    qs::Sla zoned(*zone_ex.sim, zo);
    const History a = run(full, 40);
    int grown = 0; // first the punch and one row, then the whole sample
    const History b = run(zoned, 40, [&](const qs::ZoneTooSmall&) {
        zoned.set_zone(grown++ == 0 ? zone_of(zone_ex, 0.0) : std::vector<std::uint8_t>{});
    });
    const int growths = b.growths;
    EXPECT_GE(growths, 1);
    ASSERT_EQ(a.broken, b.broken) << "after " << growths << " growths";
    for (std::size_t k = 0; k < a.force.size(); ++k)
        EXPECT_NEAR(b.force[k], a.force[k], 1e-7 * a.force[0]) << "solve " << k;
    std::printf("%d growths, %zu breaks identical\n", growths, b.broken.size());
}

// The hold of the cycle guard (docs/quasi_static.md §3.2) saves active-set rounds without moving
// the tension peak: the faces it holds are broken faces behind the crack, not the ligament that
// carries the peak. Peak = max over breaks of F_unit / f_max (the force at each break).
TEST(ContactHold, SavesRoundsAndKeepsTheTensionPeak) {
    long holds = 0;
    for (const double e : {1.0, 10.0}) {
        const Config cfg = small_punch("tension", e);
        double peak[2] = {0, 0};
        long changes[2] = {0, 0};
        std::vector<std::size_t> broken[2];
        for (int variant = 0; variant < 2; ++variant) {
            Experiment ex = build_experiment(cfg);
            qs::SlaOptions o = options(ex);
            o.hold_growth = variant == 0 ? 2.0f : 0.0f; // default, no holds
            qs::Sla sla(*ex.sim, o);
            sla.solve();
            const double f0 = sla.force();
            std::vector<std::size_t> crit;
            for (int k = 0; k < 60; ++k) {
                const double fmax = sla.critical(crit);
                if (!(fmax > 0))
                    break;
                peak[variant] = std::max(peak[variant], sla.force() / fmax);
                if (broken[variant].size() < 10)
                    broken[variant].insert(broken[variant].end(), crit.begin(), crit.end());
                sla.break_pairs(crit);
                sla.solve();
                if (sla.interface_open() || sla.force() < 1e-6 * f0)
                    break;
            }
            changes[variant] = sla.active_set_changes();
            if (variant == 0)
                holds += sla.holds();
        }
        // Same path up to the peak: the first breaks coincide and the peak agrees to the solve
        // accuracy (refinement to 1e-8 of the right-hand side).
        EXPECT_EQ(broken[0], broken[1]) << "e=" << e;
        EXPECT_NEAR(peak[0], peak[1], 1e-7 * peak[1]) << "e=" << e;
        EXPECT_LE(changes[0], changes[1]) << "e=" << e;
        std::printf("e=%g: peak %.9g / %.9g N/m, active-set changes %ld (holds) / %ld\n", e,
                    peak[0], peak[1], changes[0], changes[1]);
    }
    EXPECT_GT(holds, 0); // the sample exercises the hold
}

// Two levels (docs/quasi_static.md §4.3): the zone's problem condensed once more onto an inner
// zone is still exact. The inner zone starts too small and is grown in place (what `mcafrac run`
// does), so both the inner condensation and its growth are checked against the full solve.
TEST(Condensation, InnerZoneGivesTheSameSequence) {
    for (const double e : {1.0, 10.0}) {
        const Config cfg = small_punch("tension", e);
        Experiment full_ex = build_experiment(cfg), zone_ex = build_experiment(cfg);
        qs::Sla full(*full_ex.sim, options(full_ex));
        qs::SlaOptions zo = options(zone_ex);
        zo.zone = zone_of(zone_ex, 3e-3);
        zo.inner_zone = near_contact(zone_ex, 1.1e-3);
        qs::Sla zoned(*zone_ex.sim, zo);
        ASSERT_NE(zoned.inner_condensation(), nullptr);
        ASSERT_LT(zoned.inner_dofs(), zoned.condensed_dofs() / 2);
        const History a = run(full, 40);
        double margin = 1.1e-3;
        const History b = run(zoned, 40, [&](const qs::ZoneTooSmall& z) {
            EXPECT_TRUE(z.inner); // the zone itself is large enough
            margin *= 2;
            zoned.set_inner_zone(near_contact(zone_ex, margin));
        });
        const int growths = b.growths;
        EXPECT_GE(growths, 1) << "e=" << e; // the growth in place is exercised
        ASSERT_GE(a.broken.size(), 10u);
        // Same pairs in each step (a tie group may come out in another order: the two factors
        // eliminate differently, so mirror-image pairs differ in the last bits).
        std::vector<std::size_t> sa = a.broken, sb = b.broken;
        std::sort(sa.begin(), sa.end());
        std::sort(sb.begin(), sb.end());
        ASSERT_EQ(sa, sb) << "e=" << e;
        // Solves: one per break step, plus one after each growth in b; compare the step ends
        // (tolerance as in SameBreaksAndForcesAsTheFullSolve: exact up to elimination order).
        ASSERT_EQ(a.force.size(), b.force.size()) << "e=" << e;
        for (std::size_t k = 0; k < a.force.size(); ++k) {
            EXPECT_NEAR(b.force[k], a.force[k], 1e-7 * a.force[0]) << "e=" << e << " solve " << k;
            EXPECT_NEAR(b.support[k], a.support[k], 1e-7 * a.force[0]) << "solve " << k;
        }
        double du = 0, umax = 0;
        for (std::size_t k = 0; k < a.u0.size(); ++k) {
            du = std::max(du, std::abs(a.u0[k] - b.u0[k]));
            umax = std::max(umax, std::abs(a.u0[k]));
        }
        EXPECT_LT(du, 1e-7 * umax);
        std::printf("e=%g: %zu breaks, inner zone grown %d times, max |du| %.3g of %.3g\n", e,
                    b.broken.size(), growths, du, umax);
    }
}

// Deferred checks (SlaOptions::check_batch, docs/quasi_static.md §4.4): with a zone that is
// large enough the batched checks change nothing (the support reactions arrive with the check);
// with one that is too small the violation is still found, marked late when breaks followed.
TEST(Condensation, DeferredChecksFindWhatImmediateChecksFind) {
    const Config cfg = small_punch("tension", 1.0);
    Experiment ex1 = build_experiment(cfg), ex8 = build_experiment(cfg);
    qs::SlaOptions o1 = options(ex1), o8 = options(ex8);
    o1.zone = zone_of(ex1, 3e-3);
    o8.zone = zone_of(ex8, 3e-3);
    o8.check_batch = 8;
    o1.check_threads = o8.check_threads = 1; // on this thread, whatever OMP_NUM_THREADS says
    qs::Sla s1(*ex1.sim, o1), s8(*ex8.sim, o8);
    EXPECT_FALSE(s8.checks_beside());
    const History a = run(s1, 40);
    const History h8 = run(s8, 40);
    const std::vector<double>& force8 = h8.force;
    const std::vector<std::size_t>& broken8 = h8.broken;
    EXPECT_TRUE(std::isnan(h8.support[0])); // pending
    s8.check();
    const auto supports = s8.take_checked_supports();
    EXPECT_EQ(broken8, a.broken);
    ASSERT_EQ(supports.size(), a.support.size());
    for (std::size_t k = 0; k < supports.size(); ++k) {
        EXPECT_EQ(supports[k].first, long(k + 1));
        // Same factorisations as the immediate checks. With batch 1 the criteria are taken from
        // the full state, whose element tensors sum the faces in another order than the zone's:
        // the load factors, and so the later forces, differ by round-off; the support also by
        // that of the batched back substitution (BLAS-3 instead of BLAS-2), times the
        // conditioning. 1e-9 of the initial force is far above both and far below any real
        // difference (a missed or extra break changes the force by percents).
        EXPECT_NEAR(supports[k].second, a.support[k], 1e-9 * a.force[0]) << "solve " << k;
        EXPECT_NEAR(force8[k], a.force[k], 1e-9 * a.force[0]) << "solve " << k;
    }

    // The checks of a batch on a second thread beside the solves (OMP_NUM_THREADS = 2): each
    // solution's state on the faces it was solved with, as on one thread. Not compared bit for bit:
    // the supernodal factorisations (OpenBLAS kernels whose summation order follows the alignment
    // of CHOLMOD's buffers) differ at round-off from one Sla to the next, even on one thread, and
    // the last solve (the punch off, held by the regularisation only) is pure round-off. 1e-12 of
    // the initial force is a few hundred ulps and far below any real difference.
    {
        const char* saved = std::getenv("OMP_NUM_THREADS");
        const std::string saved_value = saved ? saved : "";
        const int saved_threads = omp_get_max_threads();
        setenv("OMP_NUM_THREADS", "2", 1);
        omp_set_num_threads(2);
        Experiment ex2 = build_experiment(cfg);
        qs::SlaOptions o2 = options(ex2);
        o2.zone = zone_of(ex2, 3e-3);
        o2.check_batch = 8;
        qs::Sla s2(*ex2.sim, o2);
        EXPECT_TRUE(s2.checks_beside());
        const std::vector<std::size_t> broken2 = run(s2, 40).broken;
        s2.check();
        const auto supports2 = s2.take_checked_supports();
        if (saved)
            setenv("OMP_NUM_THREADS", saved_value.c_str(), 1);
        else
            unsetenv("OMP_NUM_THREADS");
        omp_set_num_threads(saved_threads);
        EXPECT_EQ(broken2, broken8);
        ASSERT_EQ(supports2.size(), supports.size());
        for (std::size_t k = 0; k < supports.size(); ++k)
            EXPECT_NEAR(supports2[k].second, supports[k].second, 1e-12 * force8[0])
                << "solve " << k;
    }

    // Only the upper half of the punch: the contact corners, which break first, are outside.
    for (const int batch : {1, 4}) {
        Experiment ex = build_experiment(cfg);
        qs::SlaOptions o = options(ex);
        o.check_batch = batch;
        o.zone.assign(ex.sim->el.n, 0);
        for (std::size_t e = 0; e < ex.sim->el.n; ++e)
            o.zone[e] = ex.sim->el.y_ref[e] > 0.014 + 0.003;
        qs::Sla sla(*ex.sim, o);
        sla.solve();
        int breaks = 0;
        std::vector<std::size_t> crit;
        bool late = false, thrown = false;
        try {
            for (; breaks < 10; ++breaks) {
                if (!(sla.critical(crit) > 0))
                    break;
                sla.break_pairs(crit);
                sla.solve();
            }
            sla.check();
        } catch (const qs::ZoneTooSmall& z) {
            thrown = true;
            late = z.late;
        }
        EXPECT_TRUE(thrown) << "batch " << batch;
        if (batch == 1) {
            EXPECT_EQ(breaks, 0); // at the first critical(), in place
            EXPECT_FALSE(late);
        } else {
            EXPECT_GE(breaks, 1); // breaks were made before the batch was checked
            EXPECT_TRUE(late);
        }
    }
}

// The contact active set judged on a loose solution first (SlaOptions::active_set_tolerance,
// docs/quasi_static.md §3.2), the same GCR iteration then continued to the tight tolerance: the
// same breaks and forces as judging every round on the tight solution, since a state is accepted
// only as a tight solution whose faces ask for no change. Where that state is unique: tension,
// and shear without friction (an SPD contact problem); with Coulomb friction the contact problem
// can have several consistent states (docs/quasi_static.md §3.2), and which one a run finds
// depends on its path, loose rounds or round-off alike.
TEST(Condensation, LooseActiveSetRoundsGiveTheSameSequence) {
    long changes = 0;
    for (const auto& [mode, e] :
         {std::pair{"tension", 1.0}, std::pair{"tension", 10.0}, std::pair{"shear", 1.0}}) {
        const Config cfg =
            small_punch(mode, e, "", std::string(mode) == "shear" ? "friction = 0\n" : "");
        Experiment ea = build_experiment(cfg), eb = build_experiment(cfg);
        qs::SlaOptions oa = options(ea), ob = options(eb);
        oa.active_set_tolerance = 0; // every round on the tight solution
        ASSERT_GT(ob.active_set_tolerance, ob.refinement_tolerance);
        oa.zone = zone_of(ea, 3e-3);
        ob.zone = zone_of(eb, 3e-3);
        qs::Sla a(*ea.sim, oa), b(*eb.sim, ob);
        const History ha = run(a, 60), hb = run(b, 60);
        ASSERT_GE(ha.broken.size(), 5u) << mode << " e=" << e;
        // A tie group may come out in another order (the final iterates differ at round-off).
        std::vector<std::size_t> sa = ha.broken, sb = hb.broken;
        std::sort(sa.begin(), sa.end());
        std::sort(sb.begin(), sb.end());
        EXPECT_EQ(sa, sb) << mode << " e=" << e;
        // Both solutions are refined to 1e-8 of the load; 1e-7 is ten times that.
        ASSERT_EQ(ha.force.size(), hb.force.size()) << mode << " e=" << e;
        for (std::size_t k = 0; k < ha.force.size(); ++k)
            EXPECT_NEAR(hb.force[k], ha.force[k], 1e-7 * ha.force[0]) << mode << " solve " << k;
        changes += b.active_set_changes();
        std::printf("%s e=%g: %zu breaks, %ld contact changes, %ld / %ld solves of the factor\n",
                    mode, e, hb.broken.size(), b.active_set_changes(), b.solver_stats().solves,
                    a.solver_stats().solves);
    }
    EXPECT_GT(changes, 0); // the loose rounds changed faces
}

// Tension (e = 1 and 10, with friction) on the zone and an inner zone that starts at 2 mm and
// doubles when too small, once with each of two option sets: the same pairs break, and the
// forces agree to 1e-7 of the first (both solutions are refined to 1e-8 of the load; 1e-7 is ten
// times that). `tweak(a, b)` sets the options; `after(a, b, e)` checks and reports.
template <class Tweak, class After> void same_sequence_with_inner_zone(Tweak tweak, After after) {
    for (const double e : {1.0, 10.0}) {
        const Config cfg = small_punch("tension", e);
        Experiment ea = build_experiment(cfg), eb = build_experiment(cfg);
        qs::SlaOptions oa = options(ea), ob = options(eb);
        tweak(oa, ob);
        oa.zone = zone_of(ea, 3e-3);
        ob.zone = zone_of(eb, 3e-3);
        oa.inner_zone = near_contact(ea, 2e-3);
        ob.inner_zone = near_contact(eb, 2e-3);
        qs::Sla a(*ea.sim, oa), b(*eb.sim, ob);
        double ma = 2e-3, mb = 2e-3;
        const History ha = run(a, 60,
                               [&](const qs::ZoneTooSmall&z) {
                                   EXPECT_TRUE(z.inner);
                                   a.set_inner_zone(near_contact(ea, ma *= 2));
                               }),
                      hb = run(b, 60, [&](const qs::ZoneTooSmall&z) {
                          EXPECT_TRUE(z.inner);
                          b.set_inner_zone(near_contact(eb, mb *= 2));
                      });
        ASSERT_GE(ha.broken.size(), 5u) << "e=" << e;
        std::vector<std::size_t> sa = ha.broken, sb = hb.broken;
        std::sort(sa.begin(), sa.end());
        std::sort(sb.begin(), sb.end());
        EXPECT_EQ(sa, sb) << "e=" << e;
        ASSERT_EQ(ha.force.size(), hb.force.size()) << "e=" << e;
        for (std::size_t k = 0; k < ha.force.size(); ++k)
            EXPECT_NEAR(hb.force[k], ha.force[k], 1e-7 * ha.force[0])
                << "e=" << e << " solve " << k;
        std::printf("e=%g: %zu breaks; ", e, hb.broken.size());
        after(a, b, e);
    }
}

// The friction iteration's directions solved on the sliding faces' region only (subset solves,
// docs/quasi_static.md §3.2) are the iterates of full solves: the same breaks, and forces equal
// to round-off. With the inner zone, as the runs use it.
TEST(Condensation, SubsetSolvesGiveTheSameSequence) {
    long subset = 0;
    same_sequence_with_inner_zone(
        [](qs::SlaOptions& oa, qs::SlaOptions& ob) {
            oa.subset_solves = false;
            ASSERT_TRUE(ob.subset_solves);
        },
        [&](const qs::Sla& a, const qs::Sla& b, double) {
            EXPECT_EQ(a.solver_stats().subset_solves, 0);
            subset += b.solver_stats().subset_solves;
            std::printf("full solves %ld / %ld, subset solves %ld (mean %.2f of the factor)\n",
                        a.solver_stats().solves, b.solver_stats().solves,
                        b.solver_stats().subset_solves,
                        b.solver_stats().subset_work /
                            double(std::max(1L, b.solver_stats().subset_solves)));
        });
    EXPECT_GT(subset, 0); // faces slid, and their directions were solved on subsets
}

// A linear solve started from the previous solution (warm start, docs/quasi_static.md §3.2)
// converges to the same tolerance as one started from M⁻¹b: the same breaks, and forces equal
// to the tolerance. Each growth of the inner zone is a new numbering: the next solve starts cold.
TEST(Condensation, WarmStartsGiveTheSameSequence) {
    long warm = 0;
    same_sequence_with_inner_zone(
        [](qs::SlaOptions& oa, qs::SlaOptions& ob) {
            oa.warm_start = false;
            ASSERT_TRUE(ob.warm_start);
        },
        [&](const qs::Sla& a, const qs::Sla& b, double e) {
            EXPECT_EQ(a.warm_starts(), 0);
            EXPECT_EQ(b.unconverged_solves(), 0) << "e=" << e;
            warm += b.warm_starts();
            std::printf("%ld warm starts; subset solves %ld cold / %ld warm, full solves %ld / "
                        "%ld\n",
                        b.warm_starts(), a.solver_stats().subset_solves,
                        b.solver_stats().subset_solves, a.solver_stats().solves,
                        b.solver_stats().solves);
        });
    EXPECT_GT(warm, 0); // faces slid, and their solves started warm
}

// A refactorisation because a confirmation saw the factor's error (SlaOptions::refactor_drift,
// docs/quasi_static.md §4) changes only the factor's round-off: the same breaks, and forces
// equal to the tolerance. Both runs refine to 1e-15 of the load, just above this small sample's
// round-off floor (a fresh factor's solve leaves about 1.3e-15), with the time rule off, so that
// the updates' round-off fails confirmations here as it does at 0.125 mm with the default 1e-8;
// the rule is set to fire on every failed confirmation (refactor_drift = 1). Below 1e-15 the
// solves stop converging, and the test would compare round-off.
TEST(Condensation, DriftRefactorisationsGiveTheSameSequence) {
    long drift = 0;
    same_sequence_with_inner_zone(
        [](qs::SlaOptions& oa, qs::SlaOptions& ob) {
            for (qs::SlaOptions* o : {&oa, &ob}) {
                o->refinement_tolerance = 1e-15;
                o->refactor_time_ratio = 1e30;
            }
            oa.refactor_drift = 0;
            ob.refactor_drift = 1; // every failed confirmation
        },
        [&](const qs::Sla& a, const qs::Sla& b, double) {
            EXPECT_EQ(a.drift_refactorizations(), 0);
            drift += b.drift_refactorizations();
            std::printf("%ld drift refactorisations; factorisations %ld / %ld, unconverged "
                        "solves %ld / %ld\n",
                        b.drift_refactorizations(), a.solver_stats().factorizations,
                        b.solver_stats().factorizations, a.unconverged_solves(),
                        b.unconverged_solves());
        });
    EXPECT_GT(drift, 0); // the rule fired
}

// The inner zone's margins per side (docs/quasi_static.md §4.3): with equal margins the zone is
// the rounded box of the breaking zone's rule; a pair found outside grows only the sides it
// lies beyond, and lies inside afterwards.
TEST(Condensation, InnerZoneGrowsOnlyOnTheSidesTheDamageGoes) {
    const Experiment ex = build_experiment(small_punch("tension", 1.0));
    const Simulation& sim = *ex.sim;
    const qs::ContactBox box(sim);
    const double d = 1e-3, m0 = 2e-3;
    const qs::SideMargins m(m0);
    const std::vector<std::uint8_t> z0 = qs::inner_zone(sim, m);
    for (std::size_t e = 0; e < sim.el.n; ++e)
        EXPECT_EQ(z0[e] != 0, box.distance(sim.el.x_ref[e], sim.el.y_ref[e]) <= m0) << e;
    auto mid = [&](std::size_t p, int c) {
        const auto& v = c == 0 ? sim.el.x_ref : sim.el.y_ref;
        return 0.5 * (v[std::size_t(sim.pr.i[p])] + v[std::size_t(sim.pr.j[p])]);
    };
    // The first pair found with its midpoint in the given window (x, y relative to the box).
    auto pair_at = [&](double xlo, double xhi, double ylo, double yhi) {
        for (std::size_t p = 0; p < sim.pr.m; ++p) {
            const double x = mid(p, 0), y = mid(p, 1);
            if (x > xlo && x < xhi && y > ylo && y < yhi)
                return p;
        }
        ADD_FAILURE() << "no pair in the window";
        return std::size_t(0);
    };
    auto inside = [&](const qs::SideMargins& mg, std::size_t p) {
        return mg.contains(box, sim.el.x_ref[std::size_t(sim.pr.i[p])],
                           sim.el.y_ref[std::size_t(sim.pr.i[p])]) &&
               mg.contains(box, sim.el.x_ref[std::size_t(sim.pr.j[p])],
                           sim.el.y_ref[std::size_t(sim.pr.j[p])]);
    };
    // Below the contact's middle, 4 mm down: only "below" grows.
    const std::size_t below = pair_at(-1e-3, 1e-3, box.y0 - m0 - 2.5e-3, box.y0 - m0 - 1.5e-3);
    ASSERT_FALSE(inside(m, below));
    const qs::SideMargins g = qs::grown_sides(sim, m, below, d, 1.5);
    EXPECT_TRUE(inside(g, below));
    EXPECT_EQ(g.side[0], m0);
    EXPECT_EQ(g.side[1], m0);
    EXPECT_GT(g.side[2], 1.5 * m0 - 1e-15);
    EXPECT_EQ(g.side[3], m0);
    const std::vector<std::uint8_t> z1 = qs::inner_zone(sim, g);
    for (std::size_t e = 0; e < sim.el.n; ++e) {
        EXPECT_GE(z1[e], z0[e]) << e; // it only grows
        if (z1[e] && !z0[e]) {        // and only below the contact
            EXPECT_LT(sim.el.y_ref[e], box.y0) << e;
        }
    }
    // Beyond the lower left corner: "left" and "below" grow, and the pair is inside.
    const std::size_t corner =
        pair_at(box.x0 - m0 - 3e-3, box.x0 - m0 - 1e-3, box.y0 - m0 - 3e-3, box.y0 - m0 - 1e-3);
    ASSERT_FALSE(inside(m, corner));
    const qs::SideMargins c = qs::grown_sides(sim, m, corner, d, 1.5);
    EXPECT_TRUE(inside(c, corner));
    EXPECT_GT(c.side[0], m0);
    EXPECT_EQ(c.side[1], m0);
    EXPECT_GT(c.side[2], m0);
    EXPECT_EQ(c.side[3], m0);
}

// The run driver: a zone so small that the deferred check finds a violation after later breaks
// starts the run again with a larger zone, and the result is the uncondensed one. In shear the
// half-space cracks below the contact, outside a zone of the punch and one row; frictionless, so
// that the contact problem has one solution (docs/quasi_static.md §6 on friction in shear).
TEST(Condensation, RunRestartsWhenADeferredCheckFails) {
    namespace fs = std::filesystem;
    const fs::path base = fs::temp_directory_path() / "mcafrac_test_condensation_restart";
    fs::remove_all(base);
    auto summary = [&](const std::string& name, const std::string& run_keys) {
        const Config cfg =
            small_punch("shear", 1.0, "solver = \"quasi_static\"\n" + run_keys, "friction = 0\n");
        return quasi_static_summary(cfg, base / name);
    };
    const auto all = summary("all", "zone = \"all\"\n");
    const auto small =
        summary("small", "zone_margin = 1e-6\nzone_check_batch = 64\nzone_warning = 0\n");
    EXPECT_GE(small["zone"]["restarts"].get<int>(), 1);
    EXPECT_EQ(small["broken_pairs"], all["broken_pairs"]);
    EXPECT_NEAR(small["strength_Pa"].get<double>(), all["strength_Pa"].get<double>(),
                1e-7 * all["strength_Pa"].get<double>());
    std::printf("restarts %d, growths %d, strength %.9g / %.9g Pa\n",
                small["zone"]["restarts"].get<int>(), small["zone"]["growths"].get<int>(),
                small["strength_Pa"].get<double>(), all["strength_Pa"].get<double>());
    // With the early warning (run.zone_warning, the default 0.9) a pair outside the zone near
    // its threshold grows the zone in place: fewer restarts, the same result.
    const auto warned = summary("warned", "zone_margin = 1e-6\nzone_check_batch = 64\n");
    EXPECT_LT(warned["zone"]["restarts"].get<int>(), small["zone"]["restarts"].get<int>());
    EXPECT_GE(warned["zone"]["growths"].get<int>(), 1);
    EXPECT_EQ(warned["broken_pairs"], all["broken_pairs"]);
    EXPECT_NEAR(warned["strength_Pa"].get<double>(), all["strength_Pa"].get<double>(),
                1e-7 * all["strength_Pa"].get<double>());
    std::printf("with the warning: restarts %d, growths %d\n",
                warned["zone"]["restarts"].get<int>(), warned["zone"]["growths"].get<int>());
    fs::remove_all(base);
}

// The run's equilibrium diagnostic (summary.json, docs/quasi_static.md §8): at the peak of the
// tension case the support reaction equals the driven force up to the regularisation's share of
// the load (10⁻¹⁰ of the bond stiffness on every free DOF: 5·10⁻⁷ of the load on the paper's
// sample at 1 mm, less on this one), so well below 10⁻⁵; and it is not zero, since that share is
// taken to ground.
TEST(Condensation, SupportBalancesTheDrivenForceAtThePeak) {
    namespace fs = std::filesystem;
    const fs::path dir = fs::temp_directory_path() / "mcafrac_test_condensation_equilibrium";
    fs::remove_all(dir);
    const auto j =
        quasi_static_summary(small_punch("tension", 1.0, "solver = \"quasi_static\"\n"), dir);
    const double at_peak = j["equilibrium_gap_at_peak_fraction"].get<double>(),
                 largest = j["equilibrium_gap_max_fraction"].get<double>();
    EXPECT_GT(at_peak, 0.0);
    EXPECT_LT(at_peak, 1e-5);
    EXPECT_GE(largest, at_peak);
    std::printf("gap at the peak %.3g, largest %.3g of the peak force\n", at_peak, largest);
    fs::remove_all(dir);
}

// Friction-driven mechanisms (docs/quasi_static.md §3.4). On the paper's sample at 1 mm in
// tension, late in the cascade an element is left on one bond with the opposite face sliding:
// it can roll about the bond without straining anything, and the Coulomb traction of the sliding
// face drives that rolling, which nothing balances. Without the rule only the regularisation
// holds it (4·10⁷ m per metre of load), and the support reaction falls 2 % short of the driven
// force. Invariant (needs no reference): in every state the two differ only by the
// regularisation's share, 10⁻¹⁰ of the bond stiffness on every free DOF, which is 4.5–5·10⁻⁷ of
// the load on this sample while the punch carries load (docs/quasi_static.md §8); 10⁻⁵ leaves
// room for its growth as the sample softens and is 10³ times below the mechanism's gap.
TEST(Condensation, FrictionDrivenMechanismsAreStuck) {
    const Config cfg = load_config(std::string(MCAFRAC_SOURCE_DIR) + "/examples/punch_tension.toml",
                                   {"run.solver=quasi_static"});
    for (const bool rule : {true, false}) {
        Experiment ex = build_experiment(cfg);
        qs::SlaOptions o = options(ex);
        o.stick_mechanisms = rule;
        qs::Sla sla(*ex.sim, o);
        const History h = run(sla, 200);
        ASSERT_GE(h.broken.size(), 40u); // through the cascade
        double worst = 0; // while the punch carries load (the detached one: round-off)
        for (std::size_t k = 0; k < h.force.size(); ++k)
            if (h.force[k] > 1e-2 * h.force[0])
                worst = std::max(worst, std::abs(h.support[k] / h.force[k] - 1));
        std::printf("rule %s: %zu breaks, %ld faces stuck, %ld opened, largest |support/driven - "
                    "1| %.3g\n",
                    rule ? "on" : "off", h.broken.size(), sla.mechanism_sticks(),
                    sla.mechanism_opens(), worst);
        if (rule) {
            EXPECT_GT(sla.mechanism_sticks(), 0);
            EXPECT_EQ(sla.mechanisms_unresolved(), 0);
            EXPECT_LT(worst, 1e-5);
        } else {
            EXPECT_GT(worst, 1e-3); // the case has the mechanism
        }
    }
}

} // namespace
} // namespace mcafrac

// Fracture verification: bond breaking against analytic break times, the mesh-dependent
// threshold, mirror symmetry of a punch pull-off, no tension across broken pairs, and Coulomb
// friction on closed unbonded faces.
#include "app/setup.hpp"
#include "core/criteria.hpp"
#include "core/simulation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <map>

namespace mcafrac {
namespace {

constexpr double d = 1e-3;
constexpr double E = 200e9, nu = 0.3, rho = 7800;

/// Two elements side by side along x, every DOF prescribed: element 0 fixed, element 1 pulled
/// along the pair axis at speed v.
Simulation two_elements(double v, const FractureRule& rule) {
    Lattice lat = build_lattice(block_sample(d, 2 * d, d));
    Model model = Model::make(d, Plane::strain, {{"block", E, nu, rho}}, 0.1, 0.3);
    Simulation sim(lat, model, 0.8 * model.critical_time_step());
    EXPECT_EQ(sim.el.n, 2u);
    for (Component c : {Component::x, Component::y, Component::theta})
        sim.add_boundary({"block.left", c, {}});
    sim.add_boundary({"block.right", Component::x, {v, 0.0}});
    sim.add_boundary({"block.right", Component::y, {}});
    sim.add_boundary({"block.right", Component::theta, {}});
    sim.set_fracture(rule);
    return sim;
}

/// Analytic break time of the isolated pair under von Mises with threshold Y (plane strain).
/// Isolated pair, equal elements: occupancy 1/3 each, f_free = 5/3, so (docs/model.md §5)
/// σ = (2G u/d)·[1 + λ/(6G + 5λ)]; each element's tensor is σ̄ = (σ/3) n⊗n with σzz = ν σ/3,
/// so σ_eq = (σ/3)√(1 − ν + ν²). Break when σ_eq = Y.
double analytic_break_time(double Y, double v) {
    const double G = E / (2 * (1 + nu)), lam = E * nu / ((1 + nu) * (1 - 2 * nu));
    const double sigma_star = 3 * Y / std::sqrt(1 - nu + nu * nu);
    const double u_star = sigma_star * d / (2 * G * (1 + lam / (6 * G + 5 * lam)));
    return u_star / v;
}

long break_step(Simulation& sim, long max_steps) {
    sim.initialize();
    for (long s = 1; s <= max_steps; ++s) {
        sim.step();
        if (sim.broken_pairs() > 0)
            return s;
    }
    return -1;
}

TEST(Fracture, SingleBondBreaksAtAnalyticTime) {
    const double Y = 200e6, v = 0.05;
    FractureRule rule;
    rule.params = {CriterionKind::von_mises, Y, 0.0, false};
    Simulation sim = two_elements(v, rule);
    const double t_star = analytic_break_time(Y, v);
    const long s = break_step(sim, 10 * static_cast<long>(t_star / sim.time_step()));
    ASSERT_GT(s, 0);
    // The criterion is checked once per step, so the break is seen at the first step at or after
    // t*: t* ≤ s·Δt < t* + Δt (half a step of slack for round-off in the accumulated stress).
    EXPECT_GE(s * sim.time_step(), t_star - 0.5 * sim.time_step());
    EXPECT_LT(s * sim.time_step(), t_star + 1.5 * sim.time_step());
    EXPECT_EQ(sim.pr.bonded[0], 0);
}

TEST(Fracture, ScaledThresholdBreaksAtScaledLoad) {
    // Y(d) = Y0 (d0/d)^λ with d0 = 2d, λ = 0.4: the threshold rises by 2^0.4, and since the pair
    // stress grows linearly in time the break time scales by the same factor.
    const double Y0 = 200e6, v = 0.05, lambda = 0.4;
    const double factor = size_factor(d, 2 * d, lambda);
    ASSERT_NEAR(factor, std::pow(2.0, 0.4), 1e-15);
    FractureRule rule;
    rule.params = scaled({CriterionKind::von_mises, Y0, 0.0, false}, factor);
    Simulation sim = two_elements(v, rule);
    const double t_star = analytic_break_time(Y0 * factor, v);
    const long s = break_step(sim, 10 * static_cast<long>(t_star / sim.time_step()));
    ASSERT_GT(s, 0);
    EXPECT_GE(s * sim.time_step(), t_star - 0.5 * sim.time_step());
    EXPECT_LT(s * sim.time_step(), t_star + 1.5 * sim.time_step());
    // And not at the unscaled load: t*(Y0) is 2^0.4 ≈ 1.32 times earlier, many steps away.
    EXPECT_GT(s * sim.time_step(), 1.2 * analytic_break_time(Y0, v));
}

/// A small punch sample in tension with a von Mises threshold (quick to run).
Config small_punch(const std::string& tensor) {
    Config c;
    c.geometry.sample = "punch";
    c.geometry.element_size = 2e-3;
    c.geometry.half_space_width = 0.06;
    c.geometry.half_space_height = 0.05;
    c.geometry.punch_width = 0.02;
    c.geometry.punch_height = 0.02;
    for (const char* name : {"punch", "half_space"})
        c.materials[name] = {name, E, nu, rho};
    c.fracture.criterion = "von_mises";
    c.fracture.threshold = 200e6;
    c.fracture.pair_tensor = tensor;
    c.run.max_displacement = 2e-4;
    return c;
}

class PunchPullOff : public ::testing::TestWithParam<std::string> {};

TEST_P(PunchPullOff, BreaksSymmetricallyAndDetachesWithoutTension) {
    const Config cfg = small_punch(GetParam());
    Experiment ex = build_experiment(cfg);
    Simulation& sim = *ex.sim;
    // Mirror partner of every pair: the pair joining the mirror images of its two elements.
    std::map<std::pair<long, long>, int> by_site;
    for (std::size_t e = 0; e < sim.el.n; ++e)
        by_site[{std::lround(sim.el.x_ref[e] / (0.25 * cfg.geometry.element_size)),
                 std::lround(sim.el.y_ref[e] / (0.25 * cfg.geometry.element_size))}] = int(e);
    auto mirror = [&](int e) {
        return by_site.at({-std::lround(sim.el.x_ref[e] / (0.25 * cfg.geometry.element_size)),
                           std::lround(sim.el.y_ref[e] / (0.25 * cfg.geometry.element_size))});
    };
    std::map<std::pair<int, int>, int> pair_index;
    for (std::size_t p = 0; p < sim.pr.m; ++p)
        pair_index[{sim.pr.i[p], sim.pr.j[p]}] = int(p);
    std::vector<long> broke_at(sim.pr.m, -1);

    LoadMonitor monitor(cfg.run.detachment_fraction, ex.detachment_hold);
    sim.initialize();
    long peak_step = 0;
    for (long s = 1; s <= ex.total_steps && !monitor.detached(); ++s) {
        sim.step();
        for (const auto& b : sim.last_breaks())
            broke_at[b.pair] = s;
        const double force = sim.reaction(ex.driven_group).fy;
        if (force > monitor.peak())
            peak_step = s;
        monitor.update(sim.time(), force, ex.motion.displacement(sim.time()), sim.broken_pairs());
    }
    ASSERT_GT(sim.broken_pairs(), 0);
    ASSERT_TRUE(monitor.detached()) << "the punch must come off within max_displacement";

    // Mirror symmetry up to the peak. Mirror pairs see the same stresses up to round-off (their
    // sums run in different orders, ~1e-16 relative), so the first breaks coincide or differ by
    // one step; after that, discrete events (an unbonded face that opens one step earlier on one
    // side) can amplify the difference. Bound: 5 steps ≈ 0.6 µs, i.e. 4e-4 of the time to the
    // peak (measured worst case: 2 steps).
    int checked = 0;
    long worst = 0;
    for (std::size_t p = 0; p < sim.pr.m; ++p) {
        if (broke_at[p] < 0 || broke_at[p] > peak_step)
            continue;
        const int mi = mirror(sim.pr.i[p]), mj = mirror(sim.pr.j[p]);
        const int q = pair_index.at({std::min(mi, mj), std::max(mi, mj)});
        ASSERT_GE(broke_at[q], 0) << "pair " << p << " broke at step " << broke_at[p]
                                  << " but its mirror image never did";
        EXPECT_LE(std::abs(broke_at[q] - broke_at[p]), 5) << "pair " << p;
        worst = std::max(worst, std::abs(broke_at[q] - broke_at[p]));
        ++checked;
    }
    EXPECT_GT(checked, 0);
    std::printf("mirror check: %d pairs broken before the peak, worst step difference %ld\n",
                checked, worst);

    // After detachment: no broken pair transmits a tensile normal force (elastic + viscous), and
    // the driven row carries almost no force (below the detachment fraction of the peak).
    double tensile = 0;
    for (std::size_t p = 0; p < sim.pr.m; ++p)
        if (!sim.pr.bonded[p] && sim.pr.active(p)) {
            tensile = std::max(tensile, sim.pr.sigma[p] + sim.pr.sigma_v[p]);
        }
    EXPECT_LE(tensile, 0.0);
    const double force = sim.reaction(ex.driven_group).fy;
    EXPECT_LT(std::abs(force), cfg.run.detachment_fraction * monitor.peak());
}

INSTANTIATE_TEST_SUITE_P(PairTensor, PunchPullOff, ::testing::Values("mean", "face"));

TEST(Fracture, ClosedUnbondedFaceTransmitsCompressionAndCoulombFriction) {
    // Two elements, pre-broken pair, pressed together along the axis and then slid sideways:
    // the face carries σ < 0, the shear grows elastically and then stays at μ|σ| (slip).
    Lattice lat = build_lattice(block_sample(d, 2 * d, d));
    const double mu = 0.3;
    Model model = Model::make(d, Plane::strain, {{"block", E, nu, rho}}, 0.0, mu);
    Simulation sim(lat, model, 0.8 * model.critical_time_step());
    sim.pr.bonded[0] = 0;
    const int a = sim.pr.i[0], b = sim.pr.j[0];
    sim.initialize();
    const double x0 = sim.el.x[b], y0 = sim.el.y[b];
    // Press by 1e-6 m (strain 1e-3) in 100 increments, then slide by 2e-6 m in 200 increments.
    for (int k = 1; k <= 300; ++k) {
        const double press = 1e-6 * std::min(k, 100) / 100.0;
        const double slide = k > 100 ? 2e-6 * (k - 100) / 200.0 : 0.0;
        sim.el.x[b] = x0 - press;
        sim.el.y[b] = y0 + slide;
        sim.compute_forces();
        if (k == 100) {
            EXPECT_LT(sim.pr.sigma[0], 0.0);
        }
    }
    ASSERT_TRUE(sim.pr.active(0));
    const double sigma = sim.pr.sigma[0], tau = sim.pr.tau[0];
    EXPECT_LT(sigma, 0.0);
    // Elastic shear of the slide alone would be 2G·2e-6/d ≈ 3e8 Pa ≫ μ|σ|: the face slips.
    EXPECT_NEAR(std::abs(tau), mu * std::abs(sigma), 1e-12 * std::abs(sigma));
    // The forces on the two elements are the face tractions times S, equal and opposite.
    const double S = model.S;
    const double fn = std::hypot(sim.el.fx[a], sim.el.fy[a]);
    EXPECT_NEAR(fn, S * std::hypot(sigma, tau), 1e-9 * fn);
    EXPECT_NEAR(sim.el.fx[a] + sim.el.fx[b], 0.0, 1e-9 * fn);
    EXPECT_NEAR(sim.el.fy[a] + sim.el.fy[b], 0.0, 1e-9 * fn);
}

} // namespace
} // namespace mcafrac

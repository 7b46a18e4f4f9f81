// Tests of the Simulation (src/core/simulation.hpp, phases.cpp): the face stress of an isolated
// two-element pair stretched kinematically, derived by hand through the mean-stress predictor
// with the free-face correction, equal and opposite forces, reactions, the static residual,
// blow-up detection, clearing boundary conditions, and bit-identical serial runs.
#include "core/simulation.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

namespace mcafrac {
namespace {

constexpr double d = 2e-3; // element size (m)

Material steel() {
    return {"steel", 200e9, 0.3, 7800.0};
}

/// One row of exactly two elements at (d/2, d/2) and (3d/2, d/2): a 2d × d block (row 1 would
/// be at y = d/2 + (√3/2)d > d).
Simulation two_elements(double damping_ratio) {
    Lattice lat = build_lattice(block_sample(d, 2 * d, d));
    Model model = Model::make(d, Plane::strain, {steel()}, damping_ratio, 0.3);
    const double dt = 0.5 * model.critical_time_step();
    return Simulation(std::move(lat), std::move(model), dt);
}

void expect_rel(double a, double b, double tol = 1e-12) {
    EXPECT_NEAR(a, b, tol * std::abs(b)) << "a = " << a << ", b = " << b;
}

/// Moves element e of a horizontal two-element pair by `shift` along x and returns the pair
/// elongation Δr actually realised in double arithmetic. Positions are ~1e-3 m, so x + 1e-8
/// rounds by ~4e-19 m, i.e. ~4e-11 relative to the shift: the hand values are computed from this
/// realised Δr (the code's r_new − r: |x₁ − x₀| is exact through sqrt(dx²) and the subtraction of
/// two close distances is exact), not from the nominal shift, so that 1e-12 relative holds.
double stretch(Simulation& sim, int e, double shift) {
    const double r0 = sim.pr.r[0];
    sim.el.x[e] += shift;
    const double dr = (sim.el.x[1] - sim.el.x[0]) - r0;
    EXPECT_NEAR(dr, e == 1 ? shift : -shift, 1e-9 * shift);
    return dr;
}

TEST(TwoElements, LayoutIsOnePairAlongX) {
    const Simulation sim = two_elements(0.1);
    ASSERT_EQ(sim.el.n, 2u);
    ASSERT_EQ(sim.pr.m, 1u);
    EXPECT_EQ(sim.pr.i[0], 0);
    EXPECT_EQ(sim.pr.j[0], 1);
    EXPECT_NEAR(sim.pr.r[0], d, 1e-12 * d);
    EXPECT_DOUBLE_EQ(sim.pr.nx[0], 1.0);
    EXPECT_DOUBLE_EQ(sim.pr.ny[0], 0.0);
    EXPECT_EQ(sim.pr.bonded[0], 1);
    EXPECT_EQ(sim.pr.interface[0], 0);
    EXPECT_DOUBLE_EQ(sim.pr.qi[0], 0.5 * sim.pr.r[0]);
    // m = ρV, J = m d²/8.
    const double m = 7800.0 * 0.5 * std::sqrt(3.0) * d * d;
    expect_rel(sim.el.mass[0], m);
    expect_rel(sim.el.inertia[1], m * d * d / 8);
}

TEST(TwoElements, StretchedPairFaceStressByHand) {
    // Hand derivation (phases.cpp, pair_law.hpp), element 1 moved by δ along +x, state at rest:
    //  phase 2: Δr = δ, Δφ = 0, Δl = 0.
    //  phase 3 (MS-PRED): c = R/(2G) = d/(4G); Δσ⁰ = δ/(2c) = 2Gδ/d; m_old = 0 (ϑ = 0), so
    //    X = 0 − 0 + Δσ⁰. Each element sums w·X/(2G) over its one face: δ/(3d), occupancy
    //    o = w = 1/3, f_free = 2 − 1/3 = 5/3, ϑ = (δ/(3d))/(1 + (5/3)λ/(2G)), a = λϑ.
    //  phase 4: Δσ = (δ + c a + c a)/(2c) = 2Gδ/d + a
    //           = (2Gδ/d)·[1 + λ/(6G + 5λ)].
    //    For ν = 0.3 (plane strain) λ = 1.5 G, so the bracket is 1 + 1.5/13.5 = 10/9.
    //    Viscous part σ_v = η Δr/(Δt d), η = ζ·√6 d √(ρG).
    //    Lever arm q_i = d/2 + c(Δσ − a) = d/2 + δ/2.
    //  phase 5: σ̄_xx = w σ = σ/3 for both, σ̄_yy = σ̄_xy = 0, σzz = ν σ̄_xx.
    //  phase 7: F_0 = +S(σ + σ_v) x̂ (pulled towards 1), F_1 = −F_0, no torque (τ = 0).
    const double zeta = 0.1;
    Simulation sim = two_elements(zeta);
    const MaterialConstants& mc = sim.model().constants[0];
    const double G = mc.G, lam = mc.lambda_eff;
    const double delta = stretch(sim, 1, 1e-8);
    sim.compute_forces();

    const double sigma_hand = 2 * G * delta / d * (1 + lam / (6 * G + 5 * lam));
    expect_rel(sim.pr.sigma[0], sigma_hand);
    expect_rel(sim.pr.sigma[0], 2 * G * delta / d * 10.0 / 9.0);
    EXPECT_EQ(sim.pr.tau[0], 0.0);
    const double theta_v = (delta / (3 * d)) / (1 + 5.0 / 3.0 * lam / (2 * G));
    expect_rel(sim.el.vol[0], theta_v);
    expect_rel(sim.el.vol[1], theta_v);
    EXPECT_NEAR(sim.el.occupancy[0], 1.0 / 3.0, 1e-15);
    const double eta = zeta * std::sqrt(6.0) * d * std::sqrt(7800.0 * G);
    const double sigma_v = eta * delta / (sim.time_step() * d);
    expect_rel(sim.pr.sigma_v[0], sigma_v);
    // 1e-12·d absolute: q_i ~ d, the increment δ/2 = 5e-9 is exact to rounding.
    EXPECT_NEAR(sim.pr.qi[0], 0.5 * d + 0.5 * delta, 1e-12 * d);
    expect_rel(sim.el.sxx[0], sigma_hand / 3);
    expect_rel(sim.el.szz[1], 0.3 * sigma_hand / 3);
    EXPECT_EQ(sim.el.syy[0], 0.0);

    const double S = d / std::sqrt(3.0);
    expect_rel(sim.el.fx[0], S * (sigma_hand + sigma_v));
    // Equal and opposite, no torque, no y force.
    EXPECT_EQ(sim.el.fx[1], -sim.el.fx[0]);
    EXPECT_EQ(sim.el.fy[0], 0.0);
    EXPECT_EQ(sim.el.fy[1], 0.0);
    EXPECT_EQ(sim.el.torque[0], 0.0);
    EXPECT_EQ(sim.el.torque[1], 0.0);

    // A second force evaluation with no motion keeps σ (total-form MS-PRED: Δϑ = 0, a = 0) and
    // drops the viscous part.
    sim.compute_forces();
    expect_rel(sim.pr.sigma[0], sigma_hand);
    EXPECT_EQ(sim.pr.sigma_v[0], 0.0);
    expect_rel(sim.el.fx[0], S * sigma_hand);
    // Δϑ is zero up to rounding of ϑ ~ 1e-6: |a| ≤ 1e-12·σ.
    EXPECT_NEAR(sim.el.a[0], 0.0, 1e-12 * sigma_hand);
}

TEST(TwoElements, CompressedPairIsSymmetric) {
    // Pushing element 0 by +δ towards element 1 gives the opposite stress (linear law).
    Simulation sim = two_elements(0.0);
    const MaterialConstants& mc = sim.model().constants[0];
    const double dr = stretch(sim, 0, 1e-8); // Δr = −δ
    sim.compute_forces();
    expect_rel(sim.pr.sigma[0], 2 * mc.G * dr / d * 10.0 / 9.0);
    EXPECT_LT(sim.pr.sigma[0], 0.0);
    EXPECT_EQ(sim.pr.sigma_v[0], 0.0); // ζ = 0
    EXPECT_LT(sim.el.fx[0], 0.0);      // pushed back
    EXPECT_EQ(sim.el.fx[1], -sim.el.fx[0]);
}

TEST(TwoElements, TwoMaterialsSpringsInSeries) {
    // Two bodies of one element each, materials 0 (steel) and 1 (soft). The same derivation with
    // c_k = R/(2G_k): Δσ⁰ = δ/(c_0 + c_1), ϑ_k = (w Δσ⁰/(2G_k))/(1 + (5/3)λ_k/(2G_k)),
    // a_k = λ_k ϑ_k, Δσ = (δ + c_0 a_0 + c_1 a_1)/(c_0 + c_1).
    LatticeSpec spec;
    spec.element_size = d;
    spec.origin = {0.5 * d, 0.5 * d};
    spec.bodies.push_back({"a", 0, {0.0, d, 0.0, d}});
    spec.bodies.push_back({"b", 1, {d, 2 * d, 0.0, d}});
    const Material soft{"soft", 50e9, 0.2, 2000.0};
    Model model = Model::make(d, Plane::stress, {steel(), soft}, 0.0, 0.3);
    const double dt = 0.5 * model.critical_time_step();
    Simulation sim(build_lattice(spec), std::move(model), dt);
    ASSERT_EQ(sim.el.n, 2u);
    ASSERT_EQ(sim.pr.m, 1u);
    EXPECT_EQ(sim.pr.interface[0], 1);
    const double R = 0.5 * d, w = 1.0 / 3.0;
    const double delta = stretch(sim, 1, 1e-8);
    sim.compute_forces();

    const MaterialConstants& m0 = sim.model().constants[0];
    const MaterialConstants& m1 = sim.model().constants[1];
    const double c0 = R / (2 * m0.G), c1 = R / (2 * m1.G);
    const double s0 = delta / (c0 + c1);
    const double th0 = (w * s0 / (2 * m0.G)) / (1 + 5.0 / 3.0 * m0.lambda_eff / (2 * m0.G));
    const double th1 = (w * s0 / (2 * m1.G)) / (1 + 5.0 / 3.0 * m1.lambda_eff / (2 * m1.G));
    const double a0 = m0.lambda_eff * th0, a1 = m1.lambda_eff * th1;
    const double sigma = (delta + c0 * a0 + c1 * a1) / (c0 + c1);
    expect_rel(sim.pr.sigma[0], sigma);
    // Each element's lever arm grows by c_k(σ − a_k); together they take up δ.
    const double dq0 = c0 * (sigma - a0), dq1 = c1 * (sigma - a1);
    EXPECT_NEAR(dq0 + dq1, delta, 1e-12 * delta);
    EXPECT_NEAR(sim.pr.qi[0], R + dq0, 1e-12 * d);
    EXPECT_NEAR(sim.pr.r[0] - sim.pr.qi[0], R + dq1, 1e-12 * d);
    // Plane stress: σzz = 0.
    EXPECT_EQ(sim.el.szz[0], 0.0);
    EXPECT_EQ(sim.el.fx[1], -sim.el.fx[0]);
    expect_rel(sim.el.fx[0], d / std::sqrt(3.0) * sigma);
}

TEST(Simulation, ReactionIsMinusTheSumOfForces) {
    Lattice lat = build_lattice(block_sample(1e-3, 8e-3, 8e-3));
    Model model = Model::make(1e-3, Plane::strain, {steel()}, 0.1, 0.3);
    const double dt = 0.8 * model.critical_time_step();
    Simulation sim(std::move(lat), std::move(model), dt);
    sim.add_boundary({"block.top", Component::y, {0.5, 10 * dt}});
    sim.add_boundary({"block.bottom", Component::y, {}});
    sim.initialize();
    for (int s = 0; s < 40; ++s)
        sim.step();
    for (const char* g : {"block.top", "block.bottom", "block.left", "all"}) {
        double fx = 0, fy = 0, m = 0;
        for (int e : sim.lattice().groups.at(g)) {
            fx += sim.el.fx[e];
            fy += sim.el.fy[e];
            m += sim.el.torque[e];
        }
        const Reaction r = sim.reaction(g);
        EXPECT_EQ(r.fx, -fx) << g;
        EXPECT_EQ(r.fy, -fy) << g;
        EXPECT_EQ(r.torque, -m) << g;
    }
    // The pulled row is held back by the sample: its reaction (the force the platen exerts)
    // points up, and internal forces cancel over the whole sample. 1e-9·|F_top| absolute: the sum
    // of ~300 pair forces of mixed sign cancels to rounding.
    const Reaction top = sim.reaction("block.top");
    EXPECT_GT(top.fy, 0.0);
    EXPECT_NEAR(sim.reaction("all").fy, 0.0, 1e-9 * top.fy);
    EXPECT_NEAR(sim.reaction("all").fx, 0.0, 1e-9 * top.fy);
    EXPECT_THROW(sim.reaction("no_such_group"), std::invalid_argument);
}

TEST(Simulation, ResidualForceIgnoresPrescribedComponents) {
    Simulation sim = two_elements(0.1);
    sim.el.fx = {3.0, -100.0};
    sim.el.fy = {-7.0, 50.0};
    EXPECT_EQ(sim.residual_force(), 100.0);
    sim.add_boundary({"block.right", Component::x, {}}); // element 1, x
    EXPECT_EQ(sim.el.prescribed[1], dof_x);
    EXPECT_EQ(sim.residual_force(), 50.0);
    sim.add_boundary({"block.right", Component::y, {}});
    EXPECT_EQ(sim.residual_force(), 7.0);
    // A prescribed rotation does not hide force components.
    sim.add_boundary({"block.left", Component::theta, {}});
    EXPECT_EQ(sim.el.prescribed[0], dof_theta);
    EXPECT_EQ(sim.residual_force(), 7.0);
    sim.add_boundary({"block.left", Component::y, {}});
    EXPECT_EQ(sim.residual_force(), 3.0);
    EXPECT_THROW(sim.add_boundary({"nowhere", Component::x, {}}), std::invalid_argument);
}

TEST(Simulation, FindBlowUp) {
    Simulation sim = two_elements(0.1);
    const double limit = 10.0;
    EXPECT_EQ(sim.find_blow_up(limit), -1);
    sim.el.x[1] = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(sim.find_blow_up(limit), 1);
    sim.el.x[1] = 1.5 * d;
    EXPECT_EQ(sim.find_blow_up(limit), -1);
    sim.el.y[0] = std::numeric_limits<double>::infinity();
    EXPECT_EQ(sim.find_blow_up(limit), 0);
    sim.el.y[0] = 0.5 * d;
    sim.el.theta[1] = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(sim.find_blow_up(limit), 1);
    sim.el.theta[1] = 0.0;
    // Speed: |v| = √(8² + 8²) = 11.3 > 10 although each component is below the limit.
    sim.el.vx[1] = 8.0;
    sim.el.vy[1] = -8.0;
    EXPECT_EQ(sim.find_blow_up(limit), 1);
    sim.el.vy[1] = 5.0; // |v| = 9.43
    EXPECT_EQ(sim.find_blow_up(limit), -1);
    sim.el.vx[0] = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(sim.find_blow_up(limit), 0);
    sim.el.vx[0] = 0.0;
    // The first offending element is reported.
    sim.el.vx[0] = 20.0;
    sim.el.vx[1] = 30.0;
    EXPECT_EQ(sim.find_blow_up(limit), 0);
}

TEST(Simulation, ClearBoundariesClearsFlagsAndConstraints) {
    Simulation sim = two_elements(0.1);
    sim.add_boundary({"block.right", Component::x, {}});
    sim.add_boundary({"block.right", Component::theta, {}});
    sim.add_boundary({"block.left", Component::y, {}});
    EXPECT_EQ(sim.el.prescribed[1], dof_x | dof_theta);
    EXPECT_EQ(sim.el.prescribed[0], dof_y);
    sim.clear_boundaries();
    EXPECT_EQ(sim.el.prescribed[0], 0);
    EXPECT_EQ(sim.el.prescribed[1], 0);
    // The constraint no longer acts: a free drift of element 1 is not reset by a step.
    sim.initialize();
    sim.el.vx[0] = sim.el.vx[1] = 1e-3; // rigid translation: no pair force
    const double x0 = sim.el.x[1];
    sim.step();
    EXPECT_NEAR(sim.el.x[1] - x0, 1e-3 * sim.time_step(), 1e-9 * 1e-3 * sim.time_step());
    // With the fixed-x constraint still in place it would be held.
    Simulation held = two_elements(0.1);
    held.add_boundary({"block.right", Component::x, {}});
    held.initialize();
    held.el.vx[0] = held.el.vx[1] = 1e-3;
    const double x1 = held.el.x[1];
    held.step();
    EXPECT_EQ(held.el.x[1], x1);
}

/// A 12 × 12 mm block pulled at its top with fracture on, stepped `steps` times.
Simulation pulled_block(int steps) {
    const double dd = 1e-3;
    Lattice lat = build_lattice(block_sample(dd, 12e-3, 12e-3));
    lat.groups["pin"] = {lat.groups.at("block.bottom").front()};
    Model model = Model::make(dd, Plane::strain, {steel()}, 0.1, 0.3);
    const double dt = 0.8 * model.critical_time_step();
    Simulation sim(std::move(lat), std::move(model), dt);
    FractureRule rule;
    rule.params.kind = CriterionKind::max_normal;
    rule.params.tensile_strength = 150e6;
    sim.set_fracture(rule);
    sim.add_boundary({"block.top", Component::y, {1.0, 100 * dt}});
    sim.add_boundary({"block.top", Component::theta, {}});
    sim.add_boundary({"block.bottom", Component::y, {}});
    sim.add_boundary({"pin", Component::x, {}});
    sim.initialize();
    for (int s = 0; s < steps; ++s)
        sim.step();
    return sim;
}

TEST(Simulation, SerialRunsAreBitIdentical) {
    const Simulation a = pulled_block(500);
    const Simulation b = pulled_block(500);
    ASSERT_EQ(a.el.n, b.el.n);
    EXPECT_EQ(a.steps(), 500);
    EXPECT_EQ(a.time(), b.time());
    EXPECT_GT(a.broken_pairs(), 0); // the run exercises the contact path too
    EXPECT_EQ(a.broken_pairs(), b.broken_pairs());
    std::size_t differ = 0;
    for (std::size_t e = 0; e < a.el.n; ++e) {
        differ +=
            std::bit_cast<std::uint64_t>(a.el.x[e]) != std::bit_cast<std::uint64_t>(b.el.x[e]);
        differ +=
            std::bit_cast<std::uint64_t>(a.el.y[e]) != std::bit_cast<std::uint64_t>(b.el.y[e]);
        differ += std::bit_cast<std::uint64_t>(a.el.theta[e]) !=
                  std::bit_cast<std::uint64_t>(b.el.theta[e]);
    }
    EXPECT_EQ(differ, 0u);
    // The run did something: the top row moved.
    const int top = a.lattice().groups.at("block.top").front();
    EXPECT_GT(a.el.y[top] - a.el.y_ref[top], 1e-6);
}

} // namespace
} // namespace mcafrac

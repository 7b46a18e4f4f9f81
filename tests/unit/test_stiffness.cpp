// The linearised static model (src/static/): the same law as the explicit step, a symmetric
// positive definite stiffness, the moduli of a static patch (docs/quasi_static.md §1–§2).
#include "app/setup.hpp"
#include "static/sla.hpp"
#include "static/solver.hpp"
#include "static/stiffness.hpp"
#include "verify/patch.hpp"

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace mcafrac {
namespace {

/// A small punch sample with two materials (punch E = e·E_h), undamped, as the run builds it.
Experiment small_punch(double e, const std::string& mode = "tension", double friction = 0.3) {
    char text[640];
    std::snprintf(
        text, sizeof text,
        "version = 1\n[geometry]\nelement_size = 1e-3\nhalf_space_width = 0.012\n"
        "half_space_height = 0.006\npunch_width = 0.004\npunch_height = 0.003\n"
        "[materials.punch]\nyoungs_modulus = %g\n[model]\ndamping_ratio = 0.0\n"
        "[loading]\nmode = \"%s\"\n[fracture]\ncriterion = \"von_mises\"\nfriction = %g\n",
        200e9 * e, mode.c_str(), friction);
    return build_experiment(parse_config(text));
}

double max_abs(const std::vector<double>& v) {
    double m = 0;
    for (const double x : v)
        m = std::max(m, std::abs(x));
    return m;
}

std::vector<double> random_field(std::size_t n, double scale, unsigned seed) {
    std::mt19937 gen(seed);
    std::uniform_real_distribution<double> dist(-1.0, 1.0);
    std::vector<double> u(3 * n);
    for (std::size_t e = 0; e < n; ++e) {
        u[3 * e] = scale * dist(gen);
        u[3 * e + 1] = scale * dist(gen);
        u[3 * e + 2] = scale * dist(gen) * 2.0 / 1e-3; // rotations of the same order
    }
    return u;
}

/// Unbonds every fifth pair of the sample (those near the interface included).
void unbond_some(Simulation& sim) {
    for (std::size_t p = 0; p < sim.pr.m; p += 5)
        sim.pr.bonded[p] = 0;
}

// (a) K·u equals minus the explicit code's force for a tiny displacement, to O(u) relative:
// bonded samples, and samples with every fifth pair unbonded whose faces are all open (an
// expansion), all closed and sticking (a compression, μ large) or all closed and sliding
// (a compression, μ = 0: the explicit law's τ* is clipped to 0, the static model's slip face).
TEST(Stiffness, SameLawAsExplicitStep) {
    enum Cut { none, open, stick, slip };
    for (const double e : {0.2, 10.0})
        for (const Cut cut : {none, open, stick, slip}) {
            Experiment ex = small_punch(e, "tension", cut == slip ? 0.0 : 1e6);
            Simulation& sim = *ex.sim;
            if (cut != none)
                unbond_some(sim);
            const double d = sim.model().d;
            auto u = random_field(sim.el.n, 1e-8 * d, 7);
            const double eps = cut == open ? 1e-7 : (cut == none ? 0.0 : -1e-7);
            for (std::size_t k = 0; k < sim.el.n; ++k) {
                u[3 * k] += eps * sim.el.x_ref[k];
                u[3 * k + 1] += eps * sim.el.y_ref[k];
                sim.el.x[k] = sim.el.x_ref[k] + u[3 * k];
                sim.el.y[k] = sim.el.y_ref[k] + u[3 * k + 1];
                sim.el.theta[k] = u[3 * k + 2];
            }
            qs::StaticModel model(sim);
            sim.compute_forces();
            sim.update_fields(); // the Experiment's steps do not store σ̄ (setup.cpp)
            const qs::Face want =
                cut == stick ? qs::Face::stick : (cut == slip ? qs::Face::slip : qs::Face::open);
            for (std::size_t p = 0; p < sim.pr.m; ++p)
                if (!sim.pr.bonded[p]) {
                    ASSERT_EQ(sim.pr.sigma[p] < 0, cut != open) << p;
                    model.set_face(p, want);
                }
            std::vector<double> ku;
            model.apply(u, ku);
            std::vector<double> diff(ku.size());
            for (std::size_t k = 0; k < sim.el.n; ++k) {
                diff[3 * k] = ku[3 * k] + sim.el.fx[k];
                diff[3 * k + 1] = ku[3 * k + 1] + sim.el.fy[k];
                // Force and torque/R on one scale.
                diff[3 * k + 2] = (ku[3 * k + 2] + sim.el.torque[k]) / (0.5 * d);
                ku[3 * k + 2] /= 0.5 * d;
            }
            EXPECT_LT(max_abs(diff), 1e-6 * max_abs(ku)) << "e = " << e << ", cut = " << cut;
            std::printf("e = %g, cut %d: |f + Ku|/|Ku| = %.3g\n", e, int(cut),
                        max_abs(diff) / max_abs(ku));
            // The same element tensors as the explicit tensors phase (criteria input).
            qs::LinearState s;
            model.evaluate(u, s);
            std::vector<Stress> t;
            model.element_tensors(s, t);
            double worst = 0, scale = 0;
            for (std::size_t k = 0; k < sim.el.n; ++k) {
                const Stress x{sim.el.sxx[k], sim.el.syy[k], sim.el.sxy[k], sim.el.szz[k]};
                for (const auto& [a, b] : {std::pair{t[k].xx, x.xx}, std::pair{t[k].yy, x.yy},
                                           std::pair{t[k].xy, x.xy}, std::pair{t[k].zz, x.zz}}) {
                    worst = std::max(worst, std::abs(a - b));
                    scale = std::max(scale, std::abs(b));
                }
            }
            EXPECT_LT(worst, 1e-5 * scale) << "e = " << e << ", cut = " << cut;
        }
}

// The assembled matrix equals the matrix-free operator, and the operator is symmetric.
TEST(Stiffness, AssembledSymmetricAndMatchesOperator) {
    Experiment ex = small_punch(10.0, "tension", 0.0); // μ = 0: sliding faces carry no friction
    unbond_some(*ex.sim);
    qs::StaticModel model(*ex.sim);
    for (std::size_t p = 0; p < model.pairs(); p += 15)
        if (!model.bonded(p))
            model.set_face(p, qs::Face::slip);
    qs::FreeDofs f(model);
    const qs::SparseUpper a = qs::assemble(model, f, 0.0);
    const auto v = random_field(model.elements(), 1.0, 3),
               w = random_field(model.elements(), 1.0, 4);
    std::vector<double> vf(model.dofs(), 0.0), wf(model.dofs(), 0.0);
    for (std::int64_t k = 0; k < f.size(); ++k) {
        vf[f.global[k]] = v[f.global[k]];
        wf[f.global[k]] = w[f.global[k]];
    }
    std::vector<double> kv, kw;
    model.apply(vf, kv);
    model.apply(wf, kw);
    double vkw = 0, wkv = 0, scale = 0;
    for (std::size_t k = 0; k < model.dofs(); ++k) {
        vkw += vf[k] * kw[k];
        wkv += wf[k] * kv[k];
        scale += std::abs(vf[k] * kw[k]);
    }
    EXPECT_LT(std::abs(vkw - wkv), 1e-12 * scale);
    // CSC (upper) times v against the operator on the free DOFs.
    std::vector<double> y(f.size(), 0.0);
    for (std::int64_t c = 0; c < a.n; ++c)
        for (std::int64_t q = a.col_ptr[c]; q < a.col_ptr[c + 1]; ++q) {
            const std::int64_t r = a.row[q];
            y[r] += a.val[q] * vf[f.global[c]];
            if (r != c)
                y[c] += a.val[q] * vf[f.global[r]];
        }
    double err = 0, ref = 0;
    for (std::int64_t k = 0; k < f.size(); ++k) {
        err = std::max(err, std::abs(y[k] - kv[f.global[k]]));
        ref = std::max(ref, std::abs(kv[f.global[k]]));
    }
    EXPECT_LT(err, 1e-12 * ref);
}

// (b') With friction the operator is the assembled symmetric K plus the Coulomb part, and that
// part needs the stresses only around the sliding faces (the split the quasi-static GCR uses:
// A p = M p + F p, docs/quasi_static.md §3.2). Exact up to the round-off of the sums.
TEST(Stiffness, OperatorIsSymmetricPartPlusLocalFriction) {
    Experiment ex = small_punch(10.0, "tension", 0.3);
    unbond_some(*ex.sim);
    qs::StaticModel model(*ex.sim);
    std::vector<int> slip;
    std::vector<std::uint8_t> core(model.elements(), 0);
    for (std::size_t p = 0; p < model.pairs(); p += 15)
        if (!model.bonded(p)) {
            model.set_face(p, qs::Face::slip);
            model.set_slip_sign(p, slip.size() % 2 ? -1 : 1);
            slip.push_back(int(p));
            core[model.pair_i(p)] = core[model.pair_j(p)] = 1;
        }
    ASSERT_GT(slip.size(), 4u);
    qs::FreeDofs f(model);
    const qs::SparseUpper a = qs::assemble(model, f, 0.0);
    const auto v = random_field(model.elements(), 1.0, 5);
    std::vector<double> vf(model.dofs(), 0.0);
    for (std::int64_t k = 0; k < f.size(); ++k)
        vf[f.global[k]] = v[f.global[k]];
    std::vector<double> kv;
    model.apply(vf, kv);
    std::vector<double> y(f.size(), 0.0);
    std::vector<double> x(f.size());
    for (std::int64_t k = 0; k < f.size(); ++k)
        x[k] = vf[f.global[k]];
    qs::multiply_upper(a, x, y);
    // The friction part from a state evaluated on the region of the sliding faces only.
    qs::LinearState local;
    model.evaluate(std::vector<double>(model.dofs(), 0.0), local); // sizes the state
    const qs::Region region = model.make_region(core);
    model.evaluate(vf, local, &region);
    std::vector<double> fr(model.dofs(), 0.0);
    model.add_friction(local, slip, [&](int dof, double value) { fr[dof] += value; });
    double err = 0, ref = 0, fric = 0;
    for (std::int64_t k = 0; k < f.size(); ++k) {
        err = std::max(err, std::abs(y[k] + fr[f.global[k]] - kv[f.global[k]]));
        ref = std::max(ref, std::abs(kv[f.global[k]]));
        fric = std::max(fric, std::abs(fr[f.global[k]]));
    }
    EXPECT_GT(fric, 1e-6 * ref); // the friction part is there
    EXPECT_LT(err, 1e-12 * ref);
    // Without the friction part the symmetric K alone misses it.
    double miss = 0;
    for (std::int64_t k = 0; k < f.size(); ++k)
        miss = std::max(miss, std::abs(y[k] - kv[f.global[k]]));
    EXPECT_GT(miss, 1e3 * err);
}

// (c) K_ff is positive definite: Cholesky succeeds without regularisation, and the smallest
// eigenvalue of a tiny sample is positive.
TEST(Stiffness, PositiveDefiniteWithPrescribedDofsRemoved) {
    for (const std::string mode : {"tension", "shear"}) {
        Experiment ex = small_punch(0.2, mode);
        // Hold the support row in x as well, so that no rigid mode is left in tension.
        if (mode == "tension")
            for (const int e : ex.sim->lattice().groups.at("half_space.bottom"))
                ex.sim->el.prescribed[e] |= dof_x;
        qs::StaticModel model(*ex.sim);
        qs::FreeDofs f(model);
        const qs::SparseUpper a = qs::assemble(model, f, 0.0);
        qs::CholmodSolver solver;
        EXPECT_NO_THROW(solver.factorize(a)) << mode;
        // In the units of (u_x, u_y, Rθ), so that all eigenvalues are stiffnesses (N/m²).
        Eigen::MatrixXd k = Eigen::MatrixXd::Zero(a.n, a.n);
        const double R = model.model().R;
        auto scale = [&](std::int64_t q) { return f.global[q] % 3 == 2 ? 1.0 / R : 1.0; };
        for (std::int64_t c = 0; c < a.n; ++c)
            for (std::int64_t q = a.col_ptr[c]; q < a.col_ptr[c + 1]; ++q)
                k(a.row[q], c) = k(c, a.row[q]) = a.val[q] * scale(c) * scale(a.row[q]);
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(k);
        const double lo = eig.eigenvalues().minCoeff(), hi = eig.eigenvalues().maxCoeff();
        EXPECT_GT(lo, 1e-4 * hi) << mode << ": " << lo << " / " << hi;
    }
}

// (d) A static uniaxial patch gives the input E and ν (as the explicit patch test of
// src/verify/cases.cpp, shared note §14 a).
TEST(Stiffness, StaticUniaxialPatch) {
    constexpr double E = 200e9, nu = 0.3, d = 1e-3;
    Lattice lat = build_lattice(block_sample(d, 40 * d, 40 * 0.5 * std::sqrt(3.0) * d));
    Model model = Model::make(d, Plane::strain, {{"block", E, nu, 7800}}, 0.0, 0.3);
    Simulation sim(lat, model, 1e-9);
    sim.add_boundary({"block.bottom", Component::y, {}});
    sim.add_boundary({"block.top", Component::y, {}});
    qs::SlaOptions opt;
    opt.driven = Component::y;
    opt.driven_elements = sim.lattice().groups.at("block.top");
    opt.support_elements = sim.lattice().groups.at("block.bottom");
    qs::Sla sla(sim, opt);
    sla.solve();
    double ymin = 1e300, ymax = -1e300;
    for (std::size_t e = 0; e < sim.el.n; ++e) {
        ymin = std::min(ymin, sim.el.y_ref[e]);
        ymax = std::max(ymax, sim.el.y_ref[e]);
    }
    qs::write_state(sla, 1e-4 * (ymax - ymin), sim);
    const auto region = verify::central_region(sim, sim.lattice().groups.at("all"), 0.25, 0.75);
    const verify::Moduli m = verify::invert_hooke(
        verify::mean_stress(sim, region), verify::fitted_strain(sim, region), Plane::strain);
    EXPECT_NEAR(m.E / E, 1.0, 1e-3);
    EXPECT_NEAR(m.nu, nu, 1e-3);
    // Top and bottom reactions balance.
    EXPECT_NEAR(sla.force(), sla.support_force(),
                1e-6 * std::abs(sla.force())); // the regularisation
}

// The region-restricted evaluation used by the condensed solver equals the full one on its core
// elements, for any u and face states (the region holds every pair and element the core's forces
// and tensors depend on); exactly, since the same operations run in the same order per entry.
TEST(Stiffness, RegionEvaluationIsExactOnItsCore) {
    Experiment ex = small_punch(10.0, "tension", 0.3);
    Simulation& sim = *ex.sim;
    unbond_some(sim);
    qs::StaticModel model(sim);
    for (std::size_t p = 0; p < model.pairs(); p += 7)
        if (!model.bonded(p))
            model.set_face(p, p % 2 ? qs::Face::slip : qs::Face::stick);
    std::vector<std::uint8_t> core(model.elements(), 0);
    for (std::size_t e = 0; e < model.elements(); e += 3) // a scattered core: boundaries everywhere
        core[e] = sim.el.y_ref[e] > 0.004;
    const qs::Region region = model.make_region(core);
    ASSERT_GT(region.core.size(), 5u);
    ASSERT_LT(region.kin_pairs.size(), model.pairs());
    qs::LinearState full, part;
    std::vector<double> kf, kr(model.dofs(), 0.0);
    std::vector<Stress> tf, tr(model.elements());
    auto u = random_field(model.elements(), 1e-9, 11);
    model.evaluate(u, part); // sizes the work state; its values are then overwritten
    for (int round = 0; round < 2; ++round) { // twice: no state may leak between calls
        u = random_field(model.elements(), 1e-9, 12 + round);
        model.apply(u, kf);
        model.apply(u, kr, part, region);
        model.evaluate(u, full);
        model.element_tensors(full, tf);
        model.element_tensors(part, tr, &region);
        for (const int e : region.core) {
            for (int c = 0; c < 3; ++c)
                EXPECT_EQ(kr[3 * e + c], kf[3 * e + c]) << "element " << e;
            EXPECT_EQ(tr[e].xx, tf[e].xx);
            EXPECT_EQ(tr[e].yy, tf[e].yy);
            EXPECT_EQ(tr[e].xy, tf[e].xy);
            EXPECT_EQ(tr[e].zz, tf[e].zz);
        }
        for (const int p : region.pairs) {
            EXPECT_EQ(part.sigma[p], full.sigma[p]);
            EXPECT_EQ(part.tau_t[p], full.tau_t[p]);
        }
    }
}

// (e) The solves with the updatable factor (ours, by supernodes and runs of rows:
// CholmodSolver::solve) agree with CHOLMOD's supernodal solve, before and after rank-one
// updates; and a solve on a subset
// (solve_subset) is the full solve on that subset, bit for bit: it does the same operations on
// the set's reach in the same order, and every other column only adds exact zeros.
TEST(Stiffness, OwnSolvesMatchCholmodAndSubsetSolvesAreExact) {
    Experiment ex = small_punch(1.0);
    qs::StaticModel model(*ex.sim);
    qs::FreeDofs f(model);
    const qs::SparseUpper a = qs::assemble(model, f, 0.0);
    qs::CholmodSolver ours; // updatable: the LDLᵀ of the sequential solver
    ASSERT_NO_THROW(ours.factorize(a));
    ASSERT_TRUE(ours.can_solve_subset());
    const std::size_t n = std::size_t(a.n);
    std::mt19937 gen(11);
    std::uniform_real_distribution<double> dist(-1.0, 1.0);
    std::vector<double> b(n);
    for (double& v : b)
        v = dist(gen);
    // The relative residual of a backward-stable solve is a small multiple of ε·cond(K)
    // (cond ≈ 1e5 in these units for this sample); 1e-9 leaves a wide margin above that and is
    // far below any wrong answer (O(1)).
    auto residual = [&](const qs::SparseUpper& m, const std::vector<double>& x) {
        std::vector<double> kx;
        qs::multiply_upper(m, x, kx);
        double r = 0, bn = 0;
        for (std::size_t k = 0; k < n; ++k) {
            r += (kx[k] - b[k]) * (kx[k] - b[k]);
            bn += b[k] * b[k];
        }
        return std::sqrt(r / bn);
    };
    auto check = [&](const qs::SparseUpper& m, const char* when) {
        qs::SolverOptions so;
        so.updatable = false; // CHOLMOD's own (supernodal) solve
        qs::CholmodSolver ref(so);
        ref.factorize(m);
        ASSERT_FALSE(ref.can_solve_subset());
        std::vector<double> x, xr;
        ours.solve(b, x);
        ref.solve(b, xr);
        EXPECT_LT(residual(m, x), 1e-9) << when;
        EXPECT_LT(residual(m, xr), 1e-9) << when;
        double diff = 0;
        for (std::size_t k = 0; k < n; ++k)
            diff = std::max(diff, std::abs(x[k] - xr[k]));
        EXPECT_LT(diff, 1e-9 * max_abs(xr)) << when;
        // A subset: the DOFs of a few elements near the interface, and its right-hand side.
        std::vector<std::int64_t> set;
        std::vector<double> bs(n, 0.0);
        for (std::size_t e = 0; e < model.elements(); e += 9)
            for (int c = 0; c < 3; ++c)
                if (const std::int64_t k = f.index[3 * e + c]; k >= 0) {
                    set.push_back(k);
                    bs[std::size_t(k)] = b[std::size_t(k)];
                }
        ASSERT_GT(set.size(), 10u);
        std::vector<double> xs, xf;
        ours.solve_subset(bs, set, xs);
        ours.solve(bs, xf);
        for (const std::int64_t k : set)
            EXPECT_EQ(xs[std::size_t(k)], xf[std::size_t(k)]) << when << ", DOF " << k;
        EXPECT_LT(ours.stats().subset_work / double(ours.stats().subset_solves), 1.0);
    };
    check(a, "after the factorisation");
    // Break every eleventh pair of the half-space, twelve of them (scattered: no piece comes
    // loose, which would leave K singular): the factor is updated (its pattern stays that of the
    // intact lattice), and the matrix of the new faces is assembled afresh for the reference.
    std::vector<qs::RankOne> old_terms, new_terms;
    qs::RankOne t[8];
    int broken = 0;
    const Lattice& lat = ex.sim->lattice();
    const int half_space = lat.body.at(std::size_t(lat.groups.at(ex.support_group).at(0)));
    for (std::size_t p = 0; p < model.pairs() && broken < 12; p += 11) {
        if (!model.bonded(p) || lat.body[std::size_t(model.pair_i(p))] != half_space ||
            lat.body[std::size_t(model.pair_j(p))] != half_space)
            continue;
        auto collect = [&](std::vector<qs::RankOne>& out) {
            for (int k = 0, m = model.pair_terms(p, t); k < m; ++k)
                out.push_back(t[k]);
            for (const int e : {model.pair_i(p), model.pair_j(p)})
                for (int k = 0, m = model.element_terms(e, t); k < m; ++k)
                    out.push_back(t[k]);
        };
        old_terms.clear();
        new_terms.clear();
        collect(old_terms);
        model.unbond(p, qs::Face::open);
        collect(new_terms);
        ours.modify(new_terms, old_terms, f);
        ++broken;
    }
    ASSERT_EQ(broken, 12);
    check(qs::assemble(model, f, 0.0), "after rank-one updates");
    // Twelve more in one call, as the sequential solver applies a round's face changes: more
    // terms than one pass over L takes, in both directions.
    old_terms.clear();
    new_terms.clear();
    for (std::size_t p = 5; p < model.pairs() && broken < 24; p += 11) {
        if (!model.bonded(p) || lat.body[std::size_t(model.pair_i(p))] != half_space ||
            lat.body[std::size_t(model.pair_j(p))] != half_space)
            continue;
        for (auto* out : {&old_terms, &new_terms}) {
            if (out == &new_terms)
                model.unbond(p, qs::Face::open);
            for (int k = 0, m = model.pair_terms(p, t); k < m; ++k)
                out->push_back(t[k]);
            for (const int e : {model.pair_i(p), model.pair_j(p)})
                for (int k = 0, m = model.element_terms(e, t); k < m; ++k)
                    out->push_back(t[k]);
        }
        ++broken;
    }
    ASSERT_EQ(broken, 24);
    ASSERT_GT(old_terms.size(), 16u);
    ours.modify(new_terms, old_terms, f);
    check(qs::assemble(model, f, 0.0), "after rank-one updates in one call");
}

// (f) A downdate that would leave the matrix indefinite is refused (CholmodSolver::modify
// throws; the sequential solver then factorises afresh), and a new factorisation is sound.
TEST(Stiffness, DowndateThatLosesDefinitenessThrows) {
    Experiment ex = small_punch(1.0);
    qs::StaticModel model(*ex.sim);
    qs::FreeDofs f(model);
    const qs::SparseUpper a = qs::assemble(model, f, 0.0);
    qs::CholmodSolver s;
    s.factorize(a);
    // Remove twice a diagonal entry's stiffness from its DOF: K − 2 K_ii e eᵀ has
    // eᵀ (K − 2 K_ii e eᵀ) e = −K_ii < 0.
    int dof = -1;
    for (int g = 0; g < int(model.dofs()) && dof < 0; ++g)
        if (f.index[std::size_t(g)] >= 0)
            dof = g;
    ASSERT_GE(dof, 0);
    const std::int64_t k = f.index[std::size_t(dof)];
    double kii = 0;
    for (std::int64_t q = a.col_ptr[k]; q < a.col_ptr[k + 1]; ++q)
        if (a.row[q] == k)
            kii = a.val[q];
    ASSERT_GT(kii, 0.0);
    qs::RankOne t;
    t.coef = 2 * kii;
    t.add(dof, 1.0);
    EXPECT_THROW(s.modify({}, {t}, f), std::runtime_error);
    s.factorize(a);
    std::vector<double> b(std::size_t(a.n), 1.0), x, kx;
    s.solve(b, x);
    qs::multiply_upper(a, x, kx);
    double r = 0;
    for (std::size_t q = 0; q < b.size(); ++q)
        r = std::max(r, std::abs(kx[q] - b[q]));
    EXPECT_LT(r, 1e-6); // |b| = 1 per entry; a sound factor leaves round-off (cond·ε ≈ 1e-11)
}

// SymmetricProduct (the operator's product with S − K_TT, docs/quasi_static.md §4.2): on a
// condensation's correction it finds Γ × Γ as its dense block, with nothing left sparse (the
// correction is exactly zero elsewhere: those rows of S are K's), and multiplies to round-off of
// multiply_upper; without a dense block (a lattice's K, or a threshold above Γ) it is
// multiply_upper, bit for bit.
TEST(Stiffness, SymmetricProductOfASchurCorrection) {
    Experiment ex = small_punch(1.0);
    qs::StaticModel model(*ex.sim);
    qs::FreeDofs f(model);
    const qs::SparseUpper a = qs::assemble(model, f, 0.0);
    const auto& xr = ex.sim->el.x_ref;
    const auto [lo, hi] = std::minmax_element(xr.begin(), xr.end());
    std::vector<std::uint8_t> in_t(std::size_t(a.n), 0);
    std::vector<std::int64_t> tmap(std::size_t(a.n), -1);
    std::int64_t nt = 0;
    for (std::int64_t k = 0; k < a.n; ++k) {
        const double x = xr[std::size_t(f.global[std::size_t(k)] / 3)];
        if (x > *lo + (*hi - *lo) / 3 && x < *hi - (*hi - *lo) / 3) {
            in_t[std::size_t(k)] = 1;
            tmap[std::size_t(k)] = nt++;
        }
    }
    qs::Condensation c(a, in_t, std::vector<double>(std::size_t(a.n), 0.0));
    const qs::SparseUpper d0 = qs::add_upper(c.schur(), 1.0, qs::restrict_upper(a, tmap, nt), -1.0);
    ASSERT_GT(c.gamma_size(), 8);
    const qs::SymmetricProduct dense(d0, 8); // every Γ row has |Γ| > 8 nonzeros
    EXPECT_EQ(std::int64_t(dense.dense_indices().size()), c.gamma_size());
    EXPECT_EQ(dense.sparse_nonzeros(), 0);
    std::mt19937 gen(5);
    std::uniform_real_distribution<double> dist(-1.0, 1.0);
    std::vector<double> x(static_cast<std::size_t>(nt));
    for (double& v : x)
        v = dist(gen);
    std::vector<double> y, y_ref, bound, ax(x.size());
    dense.multiply(x, y);
    qs::multiply_upper(d0, x, y_ref);
    qs::SparseUpper abs_d0 = d0;
    for (double& v : abs_d0.val)
        v = std::abs(v);
    for (std::size_t k = 0; k < x.size(); ++k)
        ax[k] = std::abs(x[k]);
    qs::multiply_upper(abs_d0, ax, bound);
    // Two summation orders of the same |Γ| products: each differs from the exact sum by at most
    // |Γ| ε Σ|a_ij x_j| (the standard bound for recursive summation), so by twice that at most.
    const double eps = std::numeric_limits<double>::epsilon();
    ASSERT_EQ(y.size(), y_ref.size());
    double ymax = 0;
    for (std::size_t k = 0; k < y.size(); ++k) {
        EXPECT_LE(std::abs(y[k] - y_ref[k]), 2.0 * double(c.gamma_size()) * eps * bound[k]) << k;
        ymax = std::max(ymax, std::abs(y_ref[k]));
    }
    EXPECT_GT(ymax, 0.0);
    // No dense block: the sparse product itself (a threshold above |Γ|; the lattice's own K,
    // whose rows exceed a threshold of 8 but span a block far from half full).
    for (const auto& [m, min] :
         {std::pair{&d0, qs::SymmetricProduct::kDenseMin}, std::pair{&a, 8L}}) {
        const qs::SymmetricProduct sparse(*m, min);
        EXPECT_TRUE(sparse.dense_indices().empty());
        std::vector<double> xm(std::size_t(m->n)), ys, ym;
        for (double& v : xm)
            v = dist(gen);
        sparse.multiply(xm, ys);
        qs::multiply_upper(*m, xm, ym);
        EXPECT_EQ(ys, ym);
    }
}

} // namespace
} // namespace mcafrac

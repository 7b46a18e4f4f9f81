// Tests of the fast step path (src/core/fast_path.cpp) against the reference loops
// (src/core/phases.cpp), and of its independence of the number of OpenMP threads.
//
// The fast path gathers each element's sums over its incident pairs in ascending pair order,
// which is the order in which the reference loops scatter them, and both paths call the same
// arithmetic (step_ops.hpp): the sums are not reordered, so the two paths are expected to be
// bit-identical. The agreement test asserts the bound (1e-12 relative to the largest
// value of each field) and the bit-identity test the stronger property; if a future change
// reorders a sum on purpose, the first must still hold and the second must be revisited.
#include "core/simulation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace mcafrac {
namespace {

const Material steel{"steel", 200e9, 0.3, 7800.0};
const Material stiff{"stiff", 400e9, 0.25, 7800.0};

/// A small punch sample (paper Fig. 1, two materials) pulled off with a low von Mises threshold,
/// so that bonds break and unbonded faces open and close during the run.
Simulation punch(double d, double width, double height, StepPath path) {
    Lattice lat = build_lattice(punch_sample(d, width, height, 0.4 * width, 0.3 * height));
    lat.groups["pin"] = {lat.groups.at("half_space.bottom").front()};
    Model model = Model::make(d, Plane::strain, {steel, stiff}, 0.1, 0.3);
    const double dt = 0.8 * model.critical_time_step();
    Simulation sim(std::move(lat), std::move(model), dt);
    sim.set_step_path(path);
    FractureRule rule;
    rule.params.kind = CriterionKind::von_mises;
    rule.params.tensile_strength = 250e6;
    sim.set_fracture(rule);
    sim.add_boundary({"punch.top", Component::y, {2.0, 200 * dt}});
    sim.add_boundary({"punch.top", Component::theta, {}});
    sim.add_boundary({"half_space.bottom", Component::y, {}});
    sim.add_boundary({"pin", Component::x, {}});
    return sim;
}

/// A periodic box with a smooth initial velocity field (no boundaries, no fracture).
Simulation periodic_box(StepPath path) {
    const double d = 1e-3;
    Lattice lat = build_lattice(periodic_block(d, 12, 10, true, true));
    Model model = Model::make(d, Plane::stress, {steel}, 0.05, 0.3);
    Simulation sim(std::move(lat), std::move(model), 0.8 * model.critical_time_step());
    sim.set_step_path(path);
    for (std::size_t e = 0; e < sim.el.n; ++e) {
        const double X = sim.el.x_ref[e] / (12 * d), Y = sim.el.y_ref[e] / (10 * 0.866e-3);
        sim.el.vx[e] = 0.5 * std::sin(2 * M_PI * Y);
        sim.el.vy[e] = 0.3 * std::cos(2 * M_PI * X);
        sim.el.omega[e] = 20.0 * std::sin(2 * M_PI * (X + Y));
    }
    return sim;
}

void run(Simulation& sim, int steps) {
    sim.initialize();
    for (int s = 0; s < steps; ++s)
        sim.step();
}

/// The fields compared between two runs; with `work`, also the step's work values that the fast
/// path stores only when Simulation::record_work() is on.
std::vector<std::pair<std::string, const std::vector<double>*>> fields(const Simulation& s,
                                                                       bool work = true) {
    std::vector<std::pair<std::string, const std::vector<double>*>> f{
        {"x", &s.el.x},         {"y", &s.el.y},
        {"theta", &s.el.theta}, {"vx", &s.el.vx},
        {"vy", &s.el.vy},       {"omega", &s.el.omega},
        {"fx", &s.el.fx},       {"torque", &s.el.torque},
        {"sxx", &s.el.sxx},     {"vol", &s.el.vol},
        {"sigma", &s.pr.sigma}, {"tau", &s.pr.tau},
        {"qi", &s.pr.qi},       {"r", &s.pr.r}};
    if (work)
        f.push_back({"sigma_v", &s.pr.sigma_v});
    return f;
}

/// max |a − b| / max |b| over one field.
double relative_difference(const std::vector<double>& a, const std::vector<double>& b) {
    double diff = 0, scale = 0;
    for (std::size_t k = 0; k < a.size(); ++k) {
        diff = std::max(diff, std::abs(a[k] - b[k]));
        scale = std::max(scale, std::abs(b[k]));
    }
    return scale > 0 ? diff / scale : diff;
}

std::size_t differing_bits(const std::vector<double>& a, const std::vector<double>& b) {
    std::size_t n = 0;
    for (std::size_t k = 0; k < a.size(); ++k)
        n += std::bit_cast<std::uint64_t>(a[k]) != std::bit_cast<std::uint64_t>(b[k]);
    return n;
}

void expect_agree(const Simulation& fast, const Simulation& ref) {
    ASSERT_EQ(fast.el.n, ref.el.n);
    ASSERT_EQ(fast.pr.m, ref.pr.m);
    EXPECT_EQ(fast.broken_pairs(), ref.broken_pairs());
    EXPECT_EQ(fast.pr.bonded, ref.pr.bonded);
    const auto ff = fields(fast), fr = fields(ref);
    for (std::size_t f = 0; f < ff.size(); ++f)
        EXPECT_LE(relative_difference(*ff[f].second, *fr[f].second), 1e-12) << ff[f].first;
}

/// Bit-identical fields; the work values only when both runs recorded them.
void expect_bit_identical(const Simulation& a, const Simulation& b) {
    ASSERT_EQ(a.el.n, b.el.n);
    EXPECT_EQ(a.broken_pairs(), b.broken_pairs());
    EXPECT_EQ(a.pr.bonded, b.pr.bonded);
    const bool work = a.record_work() && b.record_work();
    const auto fa = fields(a, work), fb = fields(b, work);
    for (std::size_t f = 0; f < fa.size(); ++f)
        EXPECT_EQ(differing_bits(*fa[f].second, *fb[f].second), 0u) << fa[f].first;
    EXPECT_EQ(differing_bits(a.el.occupancy, b.el.occupancy), 0u);
    EXPECT_EQ(differing_bits(a.el.szz, b.el.szz), 0u);
}

TEST(FastPath, IsTheDefault) {
    const Simulation sim = periodic_box(StepPath::fast);
    EXPECT_EQ(sim.step_path(), StepPath::fast);
    EXPECT_GT(sim.memory_bytes(), sim.el.n * 22 * sizeof(double));
}

class PunchRun : public ::testing::Test {
protected:
    // d = 1 mm, a 30 × 15 mm half-space: 450 + 59 elements, 3000 steps with about 20 breaks.
    static void SetUpTestSuite() {
        fast_ = new Simulation(punch(1e-3, 30e-3, 15e-3, StepPath::fast));
        ref_ = new Simulation(punch(1e-3, 30e-3, 15e-3, StepPath::reference));
        run(*fast_, 3000);
        run(*ref_, 3000);
    }
    static void TearDownTestSuite() {
        delete fast_;
        delete ref_;
    }
    static Simulation* fast_;
    static Simulation* ref_;
};
Simulation* PunchRun::fast_ = nullptr;
Simulation* PunchRun::ref_ = nullptr;

TEST_F(PunchRun, BondsBreakAndContactsForm) {
    EXPECT_GT(ref_->broken_pairs(), 5);
    EXPECT_LT(ref_->broken_pairs(), static_cast<long>(ref_->pr.m) / 2);
    EXPECT_EQ(ref_->steps(), 3000);
}

TEST_F(PunchRun, FastAgreesWithReference) {
    expect_agree(*fast_, *ref_);
}

TEST_F(PunchRun, FastIsBitIdenticalToReference) {
    expect_bit_identical(*fast_, *ref_);
}

TEST_F(PunchRun, FastRecordsTheWorkValuesOfTheReference) {
    // Simulation::record_work() is on by default: the fast path then stores the step's work
    // values that it otherwise keeps in its block work arrays, as the reference loops do.
    ASSERT_TRUE(fast_->record_work());
    const std::vector<std::pair<std::string, const std::vector<double>*>> fast{
        {"tau_v", &fast_->pr.tau_v},
        {"dr", &fast_->pr.dr},
        {"dl", &fast_->pr.dl},
        {"dvol", &fast_->el.dvol},
        {"a", &fast_->el.a}};
    const std::vector<const std::vector<double>*> ref{&ref_->pr.tau_v, &ref_->pr.dr, &ref_->pr.dl,
                                                      &ref_->el.dvol, &ref_->el.a};
    for (std::size_t f = 0; f < fast.size(); ++f)
        EXPECT_EQ(differing_bits(*fast[f].second, *ref[f]), 0u) << fast[f].first;
}

TEST(FastPath, NotRecordingTheWorkValuesChangesNothingElse) {
    // set_record_work(false), as `mcafrac run` does: the state is bit for bit the same, and the
    // work arrays of the stores are left alone, fused or phase by phase.
    for (const bool fused : {true, false}) {
        Simulation on = punch(1e-3, 30e-3, 15e-3, StepPath::fast);
        Simulation off = punch(1e-3, 30e-3, 15e-3, StepPath::fast);
        on.set_fused(fused);
        off.set_fused(fused);
        off.set_record_work(false);
        run(on, 1500);
        run(off, 1500);
        EXPECT_GT(off.broken_pairs(), 0);
        expect_bit_identical(on, off);
        for (const auto* v : {&off.pr.sigma_v, &off.pr.tau_v, &off.pr.dr, &off.pr.dl, &off.el.dvol})
            EXPECT_EQ(std::count(v->begin(), v->end(), 0.0), static_cast<long>(v->size()));
    }
}

TEST(FastPath, NotStoringTheFieldsChangesNothingElse) {
    // set_store_fields(false), as `mcafrac run` does: σ̄ and the occupancy stay out of the
    // stores (the von Mises criterion recomputes the σ̄ it needs where an element is near the
    // threshold), and update_fields() brings them back bit for bit, breaks included; the
    // state and every break are the same at every step, fused or phase by phase.
    for (const bool fused : {true, false}) {
        Simulation on = punch(1e-3, 30e-3, 15e-3, StepPath::fast);
        Simulation off = punch(1e-3, 30e-3, 15e-3, StepPath::fast);
        on.set_fused(fused);
        off.set_fused(fused);
        off.set_store_fields(false);
        off.set_record_work(false);
        on.initialize();
        off.initialize();
        EXPECT_EQ(off.fields_stale(), fused);
        bool breaks_while_stale = false;
        for (int s = 1; s <= 1500; ++s) {
            on.step();
            off.step();
            ASSERT_EQ(on.last_breaks().size(), off.last_breaks().size()) << s;
            for (std::size_t k = 0; k < on.last_breaks().size(); ++k) {
                EXPECT_EQ(on.last_breaks()[k].pair, off.last_breaks()[k].pair);
                EXPECT_EQ(std::bit_cast<std::uint64_t>(on.last_breaks()[k].index),
                          std::bit_cast<std::uint64_t>(off.last_breaks()[k].index));
            }
            breaks_while_stale = breaks_while_stale || !off.last_breaks().empty();
            if (s % 97 == 0 || !off.last_breaks().empty()) {
                if (fused) {
                    EXPECT_THROW(static_cast<void>(off.elastic_energy()), std::logic_error);
                }
                off.update_fields();
                EXPECT_FALSE(off.fields_stale());
                expect_bit_identical(on, off);
                EXPECT_EQ(differing_bits(on.el.syy, off.el.syy), 0u) << s;
                EXPECT_EQ(differing_bits(on.el.sxy, off.el.sxy), 0u) << s;
                EXPECT_EQ(on.elastic_energy(), off.elastic_energy());
            }
        }
        EXPECT_TRUE(breaks_while_stale);
        EXPECT_GT(off.broken_pairs(), 0);
    }
}

/// The other criteria and options take the fast path's exact branch (no bound).
struct CriterionCase {
    const char* name;
    CriterionKind kind;
    double tensile, compressive;
    bool interface_only, face_tensor;
};

class Criteria : public ::testing::TestWithParam<CriterionCase> {};

TEST_P(Criteria, FastIsBitIdenticalToReference) {
    const CriterionCase& c = GetParam();
    std::vector<Simulation> runs;
    for (const StepPath path : {StepPath::fast, StepPath::reference}) {
        Simulation sim = punch(1e-3, 30e-3, 15e-3, path);
        FractureRule rule;
        rule.params.kind = c.kind;
        rule.params.tensile_strength = c.tensile;
        rule.params.compressive_strength = c.compressive;
        rule.interface_only = c.interface_only;
        rule.face_tensor = c.face_tensor;
        sim.set_fracture(rule);
        run(sim, 1500);
        runs.push_back(std::move(sim));
    }
    EXPECT_GT(runs[1].broken_pairs(), 0) << c.name;
    expect_bit_identical(runs[0], runs[1]);
}

INSTANTIATE_TEST_SUITE_P(
    FastPath, Criteria,
    ::testing::Values(
        CriterionCase{"von_mises_face", CriterionKind::von_mises, 250e6, 0, false, true},
        CriterionCase{"von_mises_interface", CriterionKind::von_mises, 100e6, 0, true, false},
        CriterionCase{"max_normal", CriterionKind::max_normal, 150e6, 0, false, false},
        CriterionCase{"drucker_prager", CriterionKind::drucker_prager, 150e6, 600e6, false, false},
        CriterionCase{"mohr_coulomb", CriterionKind::mohr_coulomb, 150e6, 600e6, true, true}),
    [](const ::testing::TestParamInfo<CriterionCase>& i) { return std::string(i.param.name); });

TEST(FastPath, NonUniformMassesAndViscositiesBitIdenticalToReference) {
    // Masses, inertias and viscosities that are not those of the material class (set by hand,
    // then refresh_constants): the fast path's per-element and per-pair loads instead of the
    // segment constants.
    std::vector<Simulation> runs;
    for (const StepPath path : {StepPath::fast, StepPath::reference}) {
        Simulation sim = punch(1e-3, 30e-3, 15e-3, path);
        for (std::size_t e = 0; e < sim.el.n; e += 7) {
            sim.el.mass[e] *= 1.5;
            sim.el.inertia[e] *= 1.25;
        }
        for (std::size_t p = 0; p < sim.pr.m; p += 5)
            sim.pr.eta[p] *= 2.0;
        sim.refresh_constants();
        run(sim, 1500);
        runs.push_back(std::move(sim));
    }
    EXPECT_GT(runs[1].broken_pairs(), 0);
    expect_bit_identical(runs[0], runs[1]);
}

TEST(FastPath, PeriodicBoxBitIdenticalToReference) {
    Simulation fast = periodic_box(StepPath::fast);
    Simulation ref = periodic_box(StepPath::reference);
    run(fast, 400);
    run(ref, 400);
    expect_agree(fast, ref);
    expect_bit_identical(fast, ref);
    // Without storing the fields and the geometry: the minimum image of the positions of the
    // commit gives the committed geometry back bit for bit.
    Simulation lazy = periodic_box(StepPath::fast);
    lazy.set_store_fields(false);
    run(lazy, 400);
    EXPECT_TRUE(lazy.fields_stale());
    lazy.update_fields();
    expect_bit_identical(lazy, ref);
    EXPECT_EQ(differing_bits(lazy.pr.nx, ref.pr.nx), 0u);
    EXPECT_EQ(differing_bits(lazy.pr.ny, ref.pr.ny), 0u);
}

TEST(FastPath, SwitchingPathsMidRunChangesNothing) {
    // b does not store the fields and the geometry while on the fast path.
    Simulation a = periodic_box(StepPath::fast);
    Simulation b = periodic_box(StepPath::fast);
    b.set_store_fields(false);
    run(a, 100);
    run(b, 50);
    b.set_step_path(StepPath::reference);
    for (int s = 0; s < 25; ++s)
        b.step();
    b.set_step_path(StepPath::fast);
    for (int s = 0; s < 25; ++s)
        b.step();
    b.update_fields();
    expect_bit_identical(a, b);
}

TEST(FastPath, PositionsSetByHandWithoutStoringTheGeometry) {
    // Positions and angles moved by hand between calls (as the verification cases do) while
    // the committed geometry is not in the store: the next step starts from the geometry of
    // the last commit, as on the reference path.
    std::vector<Simulation> runs;
    for (const bool store : {true, false}) {
        Simulation sim = punch(1e-3, 30e-3, 15e-3, StepPath::fast);
        sim.set_store_fields(store);
        sim.initialize();
        for (int s = 0; s < 300; ++s) {
            sim.step();
            if (s % 50 == 0)
                for (std::size_t e = 0; e < sim.el.n; e += 3) {
                    sim.el.x[e] += 1e-9;
                    sim.el.theta[e] -= 1e-7;
                }
            if (s % 70 == 0)
                sim.compute_forces();
        }
        sim.update_fields();
        runs.push_back(std::move(sim));
    }
    EXPECT_GT(runs[0].broken_pairs(), 0);
    expect_bit_identical(runs[0], runs[1]);
    EXPECT_EQ(differing_bits(runs[0].pr.nx, runs[1].pr.nx), 0u);
}

// ---- The structured layout (runs), the fused sweep and the vector instruction sets ----

TEST(StructuredLayout, PairsAreOrderedByDirectionRowAndColumn) {
    // Within a body row, consecutive pairs of one direction have consecutive i and j.
    const Lattice lat = build_lattice(block_sample(1e-3, 20e-3, 10e-3));
    std::size_t steps = 0, unit = 0;
    for (std::size_t p = 1; p < lat.pair.size(); ++p) {
        ++steps;
        unit +=
            lat.pair[p][0] == lat.pair[p - 1][0] + 1 && lat.pair[p][1] == lat.pair[p - 1][1] + 1;
    }
    EXPECT_GT(static_cast<double>(unit), 0.85 * static_cast<double>(steps));
    // First all E pairs (same row), then the two upward directions.
    const std::size_t n = lat.elements();
    const std::size_t rows = static_cast<std::size_t>(lat.rows_in_body(0));
    const std::size_t east = n - rows;
    for (std::size_t p = 0; p < lat.pair.size(); ++p) {
        const bool same_row = lat.row[lat.pair[p][0]] == lat.row[lat.pair[p][1]];
        EXPECT_EQ(same_row, p < east) << p;
    }
}

TEST(StructuredLayout, PunchIsMostlyRuns) {
    const Simulation sim = punch(1e-3, 30e-3, 15e-3, StepPath::fast);
    EXPECT_GT(sim.fast_path().run_fraction_elements(), 0.75);
    EXPECT_GT(sim.fast_path().run_fraction_pairs(), 0.9);
}

TEST(StructuredLayout, RunsAndCsrBitIdenticalWithBreaks) {
    std::vector<Simulation> runs;
    for (const bool structured : {true, false}) {
        Simulation sim = punch(1e-3, 30e-3, 15e-3, StepPath::fast);
        sim.set_fast_runs(structured);
        EXPECT_EQ(sim.fast_path().run_fraction_pairs() > 0, structured);
        run(sim, 1500);
        runs.push_back(std::move(sim));
    }
    EXPECT_GT(runs[0].broken_pairs(), 0);
    expect_bit_identical(runs[0], runs[1]);
}

TEST(StructuredLayout, PeriodicBoxUsesIndexedKinematics) {
    // Periodic images: pairs across the boundary are not in runs, and the kinematics of every
    // pair goes through the minimum image (FastPath::kinematics falls back to the indexed loop).
    Simulation fast = periodic_box(StepPath::fast);
    EXPECT_LT(fast.fast_path().run_fraction_pairs(), 1.0);
    Simulation csr = periodic_box(StepPath::fast);
    csr.set_fast_runs(false);
    run(fast, 300);
    run(csr, 300);
    expect_bit_identical(fast, csr);
}

TEST(StructuredLayout, FusedSweepBitIdenticalToPhases) {
    std::vector<Simulation> runs;
    for (const bool fused : {true, false}) {
        Simulation sim = punch(1e-3, 30e-3, 15e-3, StepPath::fast);
        sim.set_fused(fused);
        run(sim, 1500);
        EXPECT_EQ(sim.timers().seconds(Phase::fused) > 0, fused);
        EXPECT_EQ(sim.timers().seconds(Phase::kinematics) > 0, !fused);
        runs.push_back(std::move(sim));
    }
    expect_bit_identical(runs[0], runs[1]);
}

TEST(StructuredLayout, EveryVectorIsaBitIdentical) {
    // ISAs the CPU lacks fall back to the best one it has (then the comparison is trivial).
    std::vector<Simulation> runs;
    for (const VectorIsa isa : {VectorIsa::sse2, VectorIsa::avx2, VectorIsa::avx512}) {
        Simulation sim = punch(1e-3, 30e-3, 15e-3, StepPath::fast);
        sim.set_vector_isa(isa);
        run(sim, 1500);
        runs.push_back(std::move(sim));
    }
    EXPECT_EQ(runs[0].fast_path().vector_isa(), VectorIsa::sse2);
    EXPECT_GT(runs[0].broken_pairs(), 0);
    expect_bit_identical(runs[0], runs[1]);
    expect_bit_identical(runs[0], runs[2]);
}

#ifdef _OPENMP
TEST(StructuredLayout, FusedSweepOnThreadsWithRegions) {
    // A punch of about 9,000 elements (24 blocks of the sweep, so 2 threads cut it into 3
    // regions whose boundary blocks are done after the sweep), threads from 0 elements up,
    // pulled fast enough to break bonds; 1 and 2 threads and the phase-by-phase loops agree bit
    // for bit, and with the reference path.
    // Variant 4: 2 threads without recording the work values (the sweep's ring of work arrays
    // per thread and the boundary blocks' own ones only); variant 5: nor storing the fields
    // (then brought up to date at the end).
    std::vector<Simulation> runs;
    for (const int variant : {0, 1, 2, 3, 4, 5}) {
        Simulation sim =
            punch(0.5e-3, 60e-3, 30e-3, variant == 3 ? StepPath::reference : StepPath::fast);
        sim.set_threads(variant == 0 ? 1 : 2);
        sim.set_parallel_threshold(0);
        sim.set_fused(variant != 2);
        sim.set_record_work(variant < 4);
        sim.set_store_fields(variant != 5);
        run(sim, 400);
        if (variant == 5) {
            EXPECT_TRUE(sim.fields_stale());
            sim.update_fields();
        }
        runs.push_back(std::move(sim));
    }
    EXPECT_GT(runs[0].broken_pairs(), 0);
    expect_bit_identical(runs[0], runs[1]);
    expect_bit_identical(runs[0], runs[2]);
    expect_bit_identical(runs[0], runs[3]);
    expect_bit_identical(runs[0], runs[4]);
    expect_bit_identical(runs[0], runs[5]);
}

TEST(StructuredLayout, RowsLongerThanBlocksBitIdentical) {
    // A wide, shallow punch whose rows (1,000 elements) span several blocks of the sweep: a
    // pair's i lies up to 3 blocks behind its j, slots move to the next block's work arrays
    // inside element runs (several sub-ranges per run), and the ring of work arrays wraps inside
    // runs. Fused on 1 and 2 threads (2 regions), phase by phase and the reference agree bit for
    // bit, past the first breaks.
    std::vector<Simulation> runs;
    for (const int variant : {0, 1, 2, 3}) {
        Simulation sim =
            punch(1e-3, 1.0, 10e-3, variant == 3 ? StepPath::reference : StepPath::fast);
        sim.set_threads(variant == 1 ? 2 : 1);
        sim.set_parallel_threshold(0);
        sim.set_fused(variant != 2);
        sim.set_record_work(variant != 1);
        run(sim, 300);
        runs.push_back(std::move(sim));
    }
    EXPECT_GT(runs[0].broken_pairs(), 0);
    for (int v = 1; v < 4; ++v)
        expect_bit_identical(runs[0], runs[v]);
}

TEST(FastPath, OneThreadByDefault) {
    // Unless OMP_NUM_THREADS asks for more (several processes often share the cores).
    const Simulation sim = periodic_box(StepPath::fast);
    EXPECT_EQ(sim.threads(), std::getenv("OMP_NUM_THREADS") ? omp_get_max_threads() : 1);
}

TEST(FastPath, OneAndTwoThreadsBitIdentical) {
    // The small punch with the threading threshold lowered to 0, so that every loop runs on the
    // threads; 400 steps take it past the first breaks.
    std::vector<Simulation> runs;
    for (const int threads : {1, 2}) {
        Simulation sim = punch(1e-3, 30e-3, 15e-3, StepPath::fast);
        sim.set_threads(threads);
        sim.set_parallel_threshold(0);
        ASSERT_EQ(sim.threads(), threads);
        run(sim, 400);
        runs.push_back(std::move(sim));
    }
    EXPECT_GT(runs[0].broken_pairs(), 0);
    expect_bit_identical(runs[0], runs[1]);
}
#endif

} // namespace
} // namespace mcafrac

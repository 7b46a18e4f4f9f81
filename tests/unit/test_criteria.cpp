// Tests of the fracture criteria (src/core/criteria.hpp, docs/mca-model.md §10, §15 A1/A6):
// hand-computed failure indices, homogeneity, principal stresses, the size factor and the names.
#include "core/criteria.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string_view>
#include <utility>
#include <vector>

namespace mcafrac {
namespace {

constexpr double kTol = 1e-12; // on dimensionless failure indices
constexpr double Y = 200e6;    // Pa

/// |a − b| ≤ 1e-12·max(1, |b|): relative check for values in Pa.
void expect_rel(double a, double b) {
    EXPECT_NEAR(a, b, 1e-12 * std::max(1.0, std::abs(b)));
}

CriterionParams params(CriterionKind k, double st, double sc = 0.0, bool principal = false) {
    return CriterionParams{k, st, sc, principal};
}

// ---------------------------------------------------------------------------------------------
// von Mises
// ---------------------------------------------------------------------------------------------

TEST(VonMises, UniaxialPlaneStress) {
    // σxx = Y, rest 0: ½[(Y)² + 0² + (−Y)²] = Y² → σ_eq = Y → f = 1.
    const auto p = params(CriterionKind::von_mises, Y);
    EXPECT_NEAR(failure_index({Y, 0, 0, 0}, 0.0, p), 1.0, kTol);
}

TEST(VonMises, UniaxialPlaneStrain) {
    // σxx = Y, σzz = 0.3(Y + 0) = 0.3Y: differences Y, −0.3Y, −0.7Y;
    // ½(1 + 0.09 + 0.49)Y² = 0.79Y² → σ_eq = √0.79·Y ≈ 0.888819Y.
    const auto p = params(CriterionKind::von_mises, Y);
    const double nu = 0.3;
    const Stress s{Y, 0, 0, nu * (Y + 0.0)};
    EXPECT_NEAR(failure_index(s, 0.0, p), std::sqrt(0.79), kTol);
    EXPECT_NEAR(failure_index(s, 0.0, p), 0.888819441731559, 1e-12);
}

TEST(VonMises, PureShear) {
    // σxy = τ: ½·6τ² = 3τ² → σ_eq = √3 τ. With τ = Y/4: f = √3/4.
    const auto p = params(CriterionKind::von_mises, Y);
    const double tau = Y / 4;
    expect_rel(Stress{0, 0, tau, 0}.von_mises(), std::sqrt(3.0) * tau);
    EXPECT_NEAR(failure_index({0, 0, tau, 0}, 0.0, p), std::sqrt(3.0) / 4, kTol);
}

TEST(VonMises, Equibiaxial) {
    // σxx = σyy = s, σzz = 0: ½(0 + s² + s²) = s² → σ_eq = s.
    // σzz = 0.6s: ½(0 + 0.16s² + 0.16s²) = 0.16s² → σ_eq = 0.4s.
    const auto p = params(CriterionKind::von_mises, Y);
    const double s = 150e6;
    EXPECT_NEAR(failure_index({s, s, 0, 0}, 0.0, p), s / Y, kTol);     // 0.75
    EXPECT_NEAR(failure_index({s, s, 0, 0.6 * s}, 0.0, p), 0.3, kTol); // 0.4·150/200
}

TEST(VonMises, HydrostaticIsZero) {
    // All differences 0, σxy = 0 → σ_eq = 0, in tension and in compression.
    const auto p = params(CriterionKind::von_mises, Y);
    EXPECT_NEAR(failure_index({5e8, 5e8, 0, 5e8}, 0.0, p), 0.0, kTol);
    EXPECT_NEAR(failure_index({-5e8, -5e8, 0, -5e8}, 0.0, p), 0.0, kTol);
}

// ---------------------------------------------------------------------------------------------
// Drucker–Prager
// ---------------------------------------------------------------------------------------------

TEST(DruckerPrager, UniaxialTensionAndCompressionGiveOne) {
    for (const double alpha : {3.0, 10.0}) {
        const double st = 50e6, sc = alpha * st;
        const auto p = params(CriterionKind::drucker_prager, st, sc);
        // Tension σ_t: σ_eq = σ_t, σ_m = σ_t/3 →
        // ½(α+1)σ_t + ½(α−1)σ_t = ασ_t = σ_c → f = 1.
        EXPECT_NEAR(failure_index({st, 0, 0, 0}, 0.0, p), 1.0, kTol) << "alpha " << alpha;
        // Compression −σ_c: σ_eq = σ_c, σ_m = −σ_c/3 →
        // ½(α+1)σ_c − ½(α−1)σ_c = σ_c → f = 1.
        EXPECT_NEAR(failure_index({-sc, 0, 0, 0}, 0.0, p), 1.0, kTol) << "alpha " << alpha;
        // Same along y (isotropy).
        EXPECT_NEAR(failure_index({0, st, 0, 0}, 0.0, p), 1.0, kTol) << "alpha " << alpha;
        EXPECT_NEAR(failure_index({0, -sc, 0, 0}, 0.0, p), 1.0, kTol) << "alpha " << alpha;
    }
}

TEST(DruckerPrager, PureShear) {
    // σ_t = 10 MPa, σ_c = 30 MPa (α = 3), σxy = τ = 5 MPa: σ_eq = √3·5 MPa, σ_m = 0 →
    // f = ½·4·√3·5/30 = √3/3 ≈ 0.57735.
    const auto p = params(CriterionKind::drucker_prager, 10e6, 30e6);
    EXPECT_NEAR(failure_index({0, 0, 5e6, 0}, 0.0, p), std::sqrt(3.0) / 3.0, kTol);
}

TEST(DruckerPrager, MeanStressTerm) {
    // α = 3, σ_t = 10, σ_c = 30 (MPa); equibiaxial 4 MPa with σzz = 0: σ_eq = 4, σ_m = 8/3 →
    // [2·4 + 1.5·2·(8/3)]/30 = (8 + 8)/30 = 8/15.
    const auto p = params(CriterionKind::drucker_prager, 10e6, 30e6);
    EXPECT_NEAR(failure_index({4e6, 4e6, 0, 0}, 0.0, p), 8.0 / 15.0, kTol);
}

TEST(DruckerPrager, AlphaOneReducesToVonMises) {
    // α = 1: f = [σ_eq + 0]/σ_c = σ_eq/σ_t.
    const auto dp = params(CriterionKind::drucker_prager, Y, Y);
    const auto vm = params(CriterionKind::von_mises, Y);
    for (const Stress s : {Stress{Y, 0, 0, 0}, Stress{1e8, -3e7, 4e7, 2e7},
                           Stress{-2e8, -1e8, 5e7, -9e7}, Stress{0, 0, 1e8, 0}})
        EXPECT_NEAR(failure_index(s, 0.0, dp), failure_index(s, 0.0, vm), kTol);
}

// ---------------------------------------------------------------------------------------------
// Mohr–Coulomb
// ---------------------------------------------------------------------------------------------

TEST(MohrCoulomb, UniaxialTensionAndCompressionGiveOne) {
    const double st = 50e6, sc = 300e6;
    const auto p = params(CriterionKind::mohr_coulomb, st, sc);
    // Tension σ_t: σ1 = σ_t, σ3 = 0 (σzz = 0) → f = 1 − 0 = 1.
    EXPECT_NEAR(failure_index({st, 0, 0, 0}, 0.0, p), 1.0, kTol);
    // Compression −σ_c: σ1 = 0, σ3 = −σ_c → f = 0 + 1 = 1.
    EXPECT_NEAR(failure_index({-sc, 0, 0, 0}, 0.0, p), 1.0, kTol);
}

TEST(MohrCoulomb, PureShear) {
    // σxy = τ: in-plane eigenvalues ±τ, σzz = 0 → σ1 = τ, σ3 = −τ → f = τ/σ_t + τ/σ_c.
    // τ = 20, σ_t = 50, σ_c = 300 (MPa): 0.4 + 1/15 = 7/15.
    const double st = 50e6, sc = 300e6, tau = 20e6;
    const auto p = params(CriterionKind::mohr_coulomb, st, sc);
    EXPECT_NEAR(failure_index({0, 0, tau, 0}, 0.0, p), tau / st + tau / sc, kTol);
    EXPECT_NEAR(failure_index({0, 0, tau, 0}, 0.0, p), 7.0 / 15.0, kTol);
}

TEST(MohrCoulomb, SigmaZzLargestPrincipal) {
    // σxx = −100, σyy = −50, σzz = 20 (MPa), σ_t = 10, σ_c = 100:
    // with σzz: σ1 = 20, σ3 = −100 → f = 2 + 1 = 3 (breaks);
    // in-plane only it would be σ1 = −50 → f = −5 + 1 = −4 (wrong: no break).
    const auto p = params(CriterionKind::mohr_coulomb, 10e6, 100e6);
    EXPECT_NEAR(failure_index({-100e6, -50e6, 0, 20e6}, 0.0, p), 3.0, kTol);
}

TEST(MohrCoulomb, SigmaZzSmallestPrincipal) {
    // σxx = 50, σyy = 20, σzz = −80 (MPa), σ_t = 10, σ_c = 100:
    // with σzz: σ1 = 50, σ3 = −80 → f = 5 + 0.8 = 5.8;
    // in-plane only σ3 = 20 would give 5 − 0.2 = 4.8.
    const auto p = params(CriterionKind::mohr_coulomb, 10e6, 100e6);
    EXPECT_NEAR(failure_index({50e6, 20e6, 0, -80e6}, 0.0, p), 5.8, kTol);
}

// ---------------------------------------------------------------------------------------------
// Max normal stress ("detachment")
// ---------------------------------------------------------------------------------------------

TEST(MaxNormal, FaceStressDefault) {
    // f = σ_ij/σ_t, independent of the tensor: 30/40 = 0.75; 40/40 = 1.
    const auto p = params(CriterionKind::max_normal, 40e6);
    const Stress s{1e9, -1e9, 5e8, 0}; // ignored in the default mode
    EXPECT_NEAR(failure_index(s, 30e6, p), 0.75, kTol);
    EXPECT_NEAR(failure_index(s, 40e6, p), 1.0, kTol);
}

TEST(MaxNormal, PrincipalOption) {
    // σxx = 30, σyy = 10, σxy = 10 (MPa): c = 20, R = √(10² + 10²) = 10√2,
    // σ1 = 20 + 10√2 ≈ 34.142 → f = σ1/40; the face stress (here 999 MPa) is ignored.
    const auto p = params(CriterionKind::max_normal, 40e6, 0.0, true);
    EXPECT_NEAR(failure_index({30e6, 10e6, 10e6, 0}, 999e6, p), (20.0 + 10.0 * std::sqrt(2.0)) / 40,
                kTol);
    // σzz the largest: σ = (−10, −20, 0, 5) → σ1 = σzz = 5 → f = 5/40.
    EXPECT_NEAR(failure_index({-10e6, -20e6, 0, 5e6}, 0.0, p), 0.125, kTol);
}

TEST(MaxNormal, CompressionNeverBreaks) {
    const auto face = params(CriterionKind::max_normal, 40e6);
    const auto principal = params(CriterionKind::max_normal, 40e6, 0.0, true);
    // Compressive face stress −500 MPa → f = −12.5 < 0.
    EXPECT_LT(failure_index({}, -500e6, face), 0.0);
    // All-compressive tensors: plane strain σ = (−300, −100, 0, −120) → σ1 = −100 → f < 0;
    // plane stress σzz = 0 → σ1 = 0 → f = 0 ≤ 0.
    EXPECT_LT(failure_index({-300e6, -100e6, 0, -120e6}, 0.0, principal), 0.0);
    EXPECT_LE(failure_index({-300e6, -100e6, 0, 0}, 0.0, principal), 0.0);
}

// ---------------------------------------------------------------------------------------------
// none, dispatcher
// ---------------------------------------------------------------------------------------------

TEST(NoCriterion, AlwaysZero) {
    const auto p = params(CriterionKind::none, 0.0);
    EXPECT_EQ(failure_index({1e12, -1e12, 1e12, 0}, 1e12, p), 0.0);
    EXPECT_EQ(failure_index({}, 0.0, p), 0.0);
}

TEST(Dispatcher, CallsTheMatchingStruct) {
    const Stress s{1.2e8, -4e7, 6e7, 2.4e7};
    const double face = 7e7;
    auto p = params(CriterionKind::none, 50e6, 200e6);
    EXPECT_EQ(failure_index(s, face, p), NoCriterion::value(s, face, p));
    p.kind = CriterionKind::von_mises;
    EXPECT_EQ(failure_index(s, face, p), VonMises::value(s, face, p));
    p.kind = CriterionKind::drucker_prager;
    EXPECT_EQ(failure_index(s, face, p), DruckerPrager::value(s, face, p));
    p.kind = CriterionKind::mohr_coulomb;
    EXPECT_EQ(failure_index(s, face, p), MohrCoulomb::value(s, face, p));
    p.kind = CriterionKind::max_normal;
    EXPECT_EQ(failure_index(s, face, p), MaxNormal::value(s, face, p));
}

// ---------------------------------------------------------------------------------------------
// Homogeneity: f(kσ) = k f(σ), k > 0
// ---------------------------------------------------------------------------------------------

TEST(Criteria, HomogeneousOfDegreeOne) {
    std::mt19937 rng(20240611u);
    std::uniform_real_distribution<double> u(-300e6, 300e6);
    const std::vector<CriterionParams> all = {
        params(CriterionKind::von_mises, Y),
        params(CriterionKind::drucker_prager, 50e6, 300e6),
        params(CriterionKind::mohr_coulomb, 50e6, 300e6),
        params(CriterionKind::max_normal, 50e6),
        params(CriterionKind::max_normal, 50e6, 0.0, true),
    };
    for (int n = 0; n < 50; ++n) {
        const Stress s{u(rng), u(rng), u(rng), u(rng)};
        const double face = u(rng);
        for (const double k : {0.1, 0.5, 2.0, 7.3}) {
            const Stress ks{k * s.xx, k * s.yy, k * s.xy, k * s.zz};
            for (const auto& p : all) {
                const double f = failure_index(s, face, p);
                EXPECT_NEAR(failure_index(ks, k * face, p), k * f, 1e-12 * std::max(1.0, k * f))
                    << criterion_name(p.kind) << " sample " << n << " k " << k;
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Size factor (§10, A1)
// ---------------------------------------------------------------------------------------------

TEST(SizeFactor, Values) {
    const double d0 = 1e-3;
    // λ = 0 → (d0/d)^0 = 1 for any d.
    EXPECT_DOUBLE_EQ(size_factor(0.25e-3, d0, 0.0), 1.0);
    EXPECT_DOUBLE_EQ(size_factor(4e-3, d0, 0.0), 1.0);
    // d = d0 → 1 for any λ.
    EXPECT_DOUBLE_EQ(size_factor(d0, d0, 0.4), 1.0);
    // λ = 0.4, d = d0/2 → 2^0.4 ≈ 1.319508.
    EXPECT_NEAR(size_factor(d0 / 2, d0, 0.4), std::pow(2.0, 0.4), 1e-14);
    EXPECT_NEAR(size_factor(d0 / 2, d0, 0.4), 1.3195079107728942, 1e-14);
    // λ = 0.5, d = 4 d0 → (1/4)^0.5 = 0.5.
    EXPECT_NEAR(size_factor(4 * d0, d0, 0.5), 0.5, 1e-15);
}

TEST(SizeFactor, PositiveLambdaRaisesThresholdForSmallerElements) {
    const double d0 = 1e-3, lambda = 0.4;
    const std::vector<double> sizes = {4e-3, 2e-3, 1e-3, 0.5e-3, 0.25e-3}; // decreasing d
    for (std::size_t i = 1; i < sizes.size(); ++i)
        EXPECT_GT(size_factor(sizes[i], d0, lambda), size_factor(sizes[i - 1], d0, lambda));
    // Y(d0/2) = 200 MPa · 2^0.4 ≈ 263.9 MPa > Y0.
    const auto p = scaled(params(CriterionKind::von_mises, Y), size_factor(d0 / 2, d0, lambda));
    EXPECT_GT(p.tensile_strength, Y);
    expect_rel(p.tensile_strength, Y * std::pow(2.0, 0.4));
}

TEST(SizeFactor, ScaledMultipliesAllStrengths) {
    const auto p = params(CriterionKind::mohr_coulomb, 50e6, 300e6, true);
    const auto q = scaled(p, 1.5);
    EXPECT_EQ(q.kind, p.kind);
    EXPECT_EQ(q.max_normal_use_principal, p.max_normal_use_principal);
    expect_rel(q.tensile_strength, 75e6);
    expect_rel(q.compressive_strength, 450e6);
    // Scaling every strength by g divides every failure index by g.
    const Stress s{1.2e8, -4e7, 6e7, 2.4e7};
    for (const auto k : {CriterionKind::von_mises, CriterionKind::drucker_prager,
                         CriterionKind::mohr_coulomb, CriterionKind::max_normal}) {
        auto pk = p;
        pk.kind = k;
        EXPECT_NEAR(failure_index(s, 7e7, scaled(pk, 1.5)), failure_index(s, 7e7, pk) / 1.5, kTol)
            << criterion_name(k);
    }
}

// ---------------------------------------------------------------------------------------------
// Pair stress, principal stresses
// ---------------------------------------------------------------------------------------------

TEST(PairStress, ArithmeticMeanOfAllComponents) {
    // ½[(10, 20, 30, 40) + (−2, 4, −6, 8)] = (4, 12, 12, 24).
    const Stress m = pair_stress({10, 20, 30, 40}, {-2, 4, -6, 8});
    EXPECT_DOUBLE_EQ(m.xx, 4.0);
    EXPECT_DOUBLE_EQ(m.yy, 12.0);
    EXPECT_DOUBLE_EQ(m.xy, 12.0);
    EXPECT_DOUBLE_EQ(m.zz, 24.0);
}

TEST(PrincipalStresses, RotatedTensor) {
    // Principal (p1, p2) = (100, −40) MPa rotated by θ = 30° (cos² = 3/4, sin² = 1/4,
    // sin·cos = √3/4):
    //   σxx = p1 cos² + p2 sin² = 75 − 10 = 65
    //   σyy = p1 sin² + p2 cos² = 25 − 30 = −5
    //   σxy = (p1 − p2) sin cos = 140·√3/4 = 35√3 ≈ 60.622
    // with σzz = 20 the sorted principal values are (100, 20, −40).
    const double pi = std::acos(-1.0), th = pi / 6;
    const double c = std::cos(th), s = std::sin(th);
    const double p1 = 100e6, p2 = -40e6;
    const Stress rot{p1 * c * c + p2 * s * s, p1 * s * s + p2 * c * c, (p1 - p2) * s * c, 20e6};
    expect_rel(rot.xx, 65e6);
    expect_rel(rot.yy, -5e6);
    expect_rel(rot.xy, 35e6 * std::sqrt(3.0));
    const auto ps = principal_stresses(rot);
    EXPECT_NEAR(ps[0], 100e6, 1e-6);
    EXPECT_NEAR(ps[1], 20e6, 1e-6);
    EXPECT_NEAR(ps[2], -40e6, 1e-6);
}

TEST(PrincipalStresses, SortedDescendingWithZz) {
    // Diagonal tensors: principal values are the diagonal entries, sorted.
    const auto a = principal_stresses({-5, 7, 0, 3}); // zz in the middle
    EXPECT_DOUBLE_EQ(a[0], 7);
    EXPECT_DOUBLE_EQ(a[1], 3);
    EXPECT_DOUBLE_EQ(a[2], -5);
    const auto b = principal_stresses({-5, 7, 0, 9}); // zz largest
    EXPECT_DOUBLE_EQ(b[0], 9);
    EXPECT_DOUBLE_EQ(b[1], 7);
    EXPECT_DOUBLE_EQ(b[2], -5);
    const auto c = principal_stresses({-5, 7, 0, -8}); // zz smallest
    EXPECT_DOUBLE_EQ(c[0], 7);
    EXPECT_DOUBLE_EQ(c[1], -5);
    EXPECT_DOUBLE_EQ(c[2], -8);
    // Pure shear τ = 3: in-plane ±3, zz = 0 → (3, 0, −3).
    const auto d = principal_stresses({0, 0, 3, 0});
    EXPECT_DOUBLE_EQ(d[0], 3);
    EXPECT_DOUBLE_EQ(d[1], 0);
    EXPECT_DOUBLE_EQ(d[2], -3);
}

// ---------------------------------------------------------------------------------------------
// Names
// ---------------------------------------------------------------------------------------------

TEST(CriterionNames, RoundTrip) {
    const std::vector<std::pair<CriterionKind, std::string_view>> table = {
        {CriterionKind::none, "none"},
        {CriterionKind::von_mises, "von_mises"},
        {CriterionKind::drucker_prager, "drucker_prager"},
        {CriterionKind::mohr_coulomb, "mohr_coulomb"},
        {CriterionKind::max_normal, "max_normal"},
    };
    for (const auto& [kind, name] : table) {
        EXPECT_EQ(criterion_name(kind), name);
        EXPECT_EQ(parse_criterion(name), kind);
        EXPECT_EQ(parse_criterion(criterion_name(kind)), kind);
    }
}

TEST(CriterionNames, UnknownNameThrows) {
    EXPECT_THROW(parse_criterion("tresca"), std::invalid_argument);
    EXPECT_THROW(parse_criterion(""), std::invalid_argument);
    EXPECT_THROW(parse_criterion("Von_Mises"), std::invalid_argument);
    EXPECT_THROW(parse_criterion("von_mises "), std::invalid_argument);
}

} // namespace
} // namespace mcafrac

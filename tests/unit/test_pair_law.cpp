// Tests of the pair laws and model constants (src/core/pair_law.hpp, boundary.hpp, model.hpp,
// material.hpp): BondedLaw hand values for equal and unequal materials (springs in series),
// ContactLaw opening/stick/slip and memory of σ*, the C¹ loading ramp of Motion, the constants of
// Model::make and derive_constants.
#include "core/boundary.hpp"
#include "core/material.hpp"
#include "core/model.hpp"
#include "core/pair_law.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace mcafrac {
namespace {

/// |a − b| ≤ tol·|b| (relative).
void expect_rel(double a, double b, double tol = 1e-12) {
    EXPECT_NEAR(a, b, tol * std::abs(b)) << "a = " << a << ", b = " << b;
}

Material steel() {
    return {"steel", 200e9, 0.3, 7800.0};
}

// ---------------------------------------------------------------------------------------------
// BondedLaw
// ---------------------------------------------------------------------------------------------

TEST(BondedLaw, EqualMaterialsHandValues) {
    // G = 80 GPa, d = 2 mm (R = 1 mm): c = R/(2G) = 6.25e-15 m/Pa.
    // Δr = 1e-6 m: 2GΔr/d = 1.6e11·1e-6/2e-3 = 80 MPa; a_i = 3 MPa, a_j = −1 MPa → +1 MPa.
    // Δl = −4e-7 m: Δτ = 2GΔl/d = −32 MPa.
    const double G = 80e9, d = 2e-3, R = 0.5 * d, c = R / (2 * G);
    const double dr = 1e-6, dl = -4e-7, ai = 3e6, aj = -1e6;
    const BondedLaw b = BondedLaw::evaluate(dr, dl, c, c, ai, aj);
    expect_rel(b.d_sigma, 2 * G * dr / d + 0.5 * (ai + aj));
    expect_rel(b.d_sigma, 81e6);
    expect_rel(b.d_tau, 2 * G * dl / d);
    expect_rel(b.d_tau, -32e6);
    // Lever arm of i: c(Δσ − a_i) = 6.25e-15·78e6 = 4.875e-7 m.
    expect_rel(b.d_qi, c * (81e6 - 3e6));
    expect_rel(b.d_qi, 4.875e-7);
}

TEST(BondedLaw, EqualMaterialsNoManyBodyTermSplitsEvenly) {
    const double c = 1e-3 / (2 * 80e9);
    const BondedLaw b = BondedLaw::evaluate(2e-9, 0.0, c, c, 0.0, 0.0);
    // Each element takes half of Δr.
    expect_rel(b.d_qi, 1e-9);
    EXPECT_EQ(b.d_tau, 0.0);
    expect_rel(predictor_stress(2e-9, c, c), b.d_sigma);
}

TEST(BondedLaw, TwoMaterialsSpringsInSeries) {
    // G_i = 80 GPa, G_j = 30 GPa, R = 1 mm: c_i = 6.25e-15, c_j = 1/60·1e-12 m/Pa.
    const double R = 1e-3, Gi = 80e9, Gj = 30e9;
    const double ci = R / (2 * Gi), cj = R / (2 * Gj);
    const double dr = 1e-9, dl = 3e-10, ai = 1e5, aj = -2e5;
    const BondedLaw b = BondedLaw::evaluate(dr, dl, ci, cj, ai, aj);

    // Δσ = (Δr + c_i a_i + c_j a_j)/(c_i + c_j), Δτ = Δl/(c_i + c_j).
    expect_rel(b.d_sigma, (dr + ci * ai + cj * aj) / (ci + cj));
    expect_rel(b.d_tau, dl / (ci + cj));
    // Written with the moduli: 1/(c_i + c_j) = 2 G_i G_j /(R (G_i + G_j)).
    const double k = 2 * Gi * Gj / (R * (Gi + Gj));
    expect_rel(b.d_tau, k * dl);

    // Compatibility: the two elements' elongations add up to Δr,
    // d_qi + d_qj = Δr with d_qj = c_j(Δσ − a_j).
    const double dqj = cj * (b.d_sigma - aj);
    expect_rel(b.d_qi, ci * (b.d_sigma - ai));
    EXPECT_NEAR(b.d_qi + dqj, dr, 1e-12 * dr);

    // Force equality: each element's own law σ = 2G Δε + a (Δε = d_q/R) gives the same face
    // stress on both sides.
    const double sigma_i = 2 * Gi * b.d_qi / R + ai;
    const double sigma_j = 2 * Gj * dqj / R + aj;
    expect_rel(sigma_i, b.d_sigma);
    expect_rel(sigma_j, b.d_sigma);

    // The softer element takes the larger share of the elongation (no many-body term).
    const BondedLaw plain = BondedLaw::evaluate(dr, 0.0, ci, cj, 0.0, 0.0);
    const double share_i = plain.d_qi / dr;
    expect_rel(share_i, Gj / (Gi + Gj)); // 3/11
    EXPECT_LT(plain.d_qi, 0.5 * dr);
}

TEST(BondedLaw, SymmetricUnderSwap) {
    const double ci = 6.25e-15, cj = 1.7e-14;
    const BondedLaw a = BondedLaw::evaluate(1e-9, 2e-10, ci, cj, 5e5, -3e5);
    const BondedLaw b = BondedLaw::evaluate(1e-9, 2e-10, cj, ci, -3e5, 5e5);
    expect_rel(a.d_sigma, b.d_sigma);
    expect_rel(a.d_tau, b.d_tau);
    EXPECT_NEAR(a.d_qi + b.d_qi, 1e-9, 1e-21); // i's share + j's share = Δr
}

// ---------------------------------------------------------------------------------------------
// ContactLaw
// ---------------------------------------------------------------------------------------------

TEST(ContactLaw, OpeningResetsShearAndReportsOpen) {
    double s = -1e6, t = 2e5;
    EXPECT_FALSE(ContactLaw::update(s, t, 3e6, 1e5, 0.3));
    EXPECT_DOUBLE_EQ(s, 2e6); // σ* keeps accumulating
    EXPECT_EQ(t, 0.0);
    // Exactly zero is open (traction-free).
    double s0 = -1e6, t0 = 1e5;
    EXPECT_FALSE(ContactLaw::update(s0, t0, 1e6, 0.0, 0.3));
    EXPECT_EQ(t0, 0.0);
}

TEST(ContactLaw, StickKeepsTheIncrement) {
    double s = 0.0, t = 0.0;
    EXPECT_TRUE(ContactLaw::update(s, t, -1e6, 1e5, 0.3)); // cap μ|σ| = 3e5
    EXPECT_DOUBLE_EQ(s, -1e6);
    EXPECT_DOUBLE_EQ(t, 1e5);
    EXPECT_TRUE(ContactLaw::update(s, t, 0.0, -2.5e5, 0.3));
    EXPECT_DOUBLE_EQ(t, -1.5e5);
}

TEST(ContactLaw, SlipClipsToCoulomb) {
    double s = 0.0, t = 0.0;
    EXPECT_TRUE(ContactLaw::update(s, t, -1e6, 5e5, 0.3));
    EXPECT_DOUBLE_EQ(t, 3e5); // μ|σ*|
    EXPECT_LE(std::abs(t), 0.3 * std::abs(s) * (1 + 1e-15));
    EXPECT_TRUE(ContactLaw::update(s, t, 0.0, -1e6, 0.3));
    EXPECT_DOUBLE_EQ(t, -3e5);
    // Unloading the normal stress shrinks the cap and clips the stored shear.
    EXPECT_TRUE(ContactLaw::update(s, t, 5e5, 0.0, 0.3)); // σ* = −5e5, cap 1.5e5
    EXPECT_DOUBLE_EQ(t, -1.5e5);
    // Zero friction: no shear at all.
    double s2 = 0.0, t2 = 0.0;
    EXPECT_TRUE(ContactLaw::update(s2, t2, -1e6, 5e5, 0.0));
    EXPECT_EQ(t2, 0.0);
}

TEST(ContactLaw, InvariantOverARandomPath) {
    double s = -2e6, t = 0.0;
    const double mu = 0.4;
    for (int k = 0; k < 200; ++k) {
        const double ds = 1e6 * std::sin(0.37 * k), dt = 8e5 * std::cos(0.71 * k);
        const bool contact = ContactLaw::update(s, t, ds, dt, mu);
        EXPECT_EQ(contact, s < 0.0);
        if (contact) {
            EXPECT_LE(std::abs(t), mu * -s * (1 + 1e-15));
        } else {
            EXPECT_EQ(t, 0.0);
        }
    }
}

TEST(ContactLaw, ClosesAtTheStressFreeSeparation) {
    // A crack opened by increments +a, +b closes again only once −(a + b) has been applied:
    // σ* remembers the separation (a law that reset σ* to 0 when open would close at once).
    double s = 0.0, t = 0.0;
    EXPECT_FALSE(ContactLaw::update(s, t, 4e5, 0.0, 0.3));
    EXPECT_FALSE(ContactLaw::update(s, t, 6e5, 0.0, 0.3));
    EXPECT_DOUBLE_EQ(s, 1e6);
    EXPECT_FALSE(ContactLaw::update(s, t, -7e5, 1e5, 0.3)); // still 3e5 open
    EXPECT_EQ(t, 0.0);
    EXPECT_FALSE(ContactLaw::update(s, t, -3e5, 1e5, 0.3)); // exactly back: touching, no force
    EXPECT_TRUE(ContactLaw::update(s, t, -1e5, 1e4, 0.3));
    EXPECT_NEAR(s, -1e5, 1e-6);
    EXPECT_DOUBLE_EQ(t, 1e4);
}

// ---------------------------------------------------------------------------------------------
// Motion: the C¹ ramp
// ---------------------------------------------------------------------------------------------

/// ∫_a^b speed by composite Simpson with n (even) intervals.
double simpson(const Motion& m, double a, double b, int n) {
    const double h = (b - a) / n;
    double s = m.speed(a) + m.speed(b);
    for (int k = 1; k < n; ++k)
        s += (k % 2 ? 4.0 : 2.0) * m.speed(a + k * h);
    return s * h / 3.0;
}

TEST(Motion, RampStartsAtRestAndEndsAtSpeed) {
    const Motion m{0.05, 2e-4};
    EXPECT_EQ(m.displacement(0.0), 0.0);
    EXPECT_EQ(m.speed(0.0), 0.0);
    EXPECT_EQ(m.displacement(-1.0), 0.0);
    EXPECT_EQ(m.speed(-1.0), 0.0);
    expect_rel(m.displacement(m.ramp_time), 0.5 * m.velocity * m.ramp_time);
    expect_rel(m.speed(m.ramp_time), m.velocity);
    // Mid-ramp: s(½) = ½, U = v0T(1/8 − 1/32) = (3/32)v0T.
    expect_rel(m.speed(0.5 * m.ramp_time), 0.5 * m.velocity);
    expect_rel(m.displacement(0.5 * m.ramp_time), 3.0 / 32.0 * m.velocity * m.ramp_time);
}

TEST(Motion, SpeedIsC1) {
    const double v0 = 0.05, T = 2e-4;
    const Motion m{v0, T};
    const double eps = 1e-7 * T;
    // Continuity of the speed at 0 and T (a step would leave a jump of order v0).
    EXPECT_NEAR(m.speed(eps), 0.0, 1e-12 * v0);
    EXPECT_NEAR(m.speed(T - eps), v0, 1e-12 * v0);
    EXPECT_NEAR(m.speed(T + eps), v0, 1e-12 * v0);
    // Acceleration: a(ξ) = (v0/T)·6ξ(1 − ξ), peak 1.5 v0/T. One-sided difference quotients over
    // ξ ≤ 2e-7 are ≤ 1.2e-6·v0/T; a linear ramp would give v0/T. Tolerance 1e-5·v0/T.
    const double a_ref = v0 / T;
    EXPECT_NEAR((m.speed(eps) - m.speed(0.0)) / eps, 0.0, 1e-5 * a_ref);
    EXPECT_NEAR((m.speed(T) - m.speed(T - eps)) / eps, 0.0, 1e-5 * a_ref);
    EXPECT_NEAR((m.speed(T + eps) - m.speed(T)) / eps, 0.0, 1e-5 * a_ref);
    // Interior acceleration is the smoothstep derivative (central difference, O(eps²) error).
    const double t = 0.3 * T;
    expect_rel((m.speed(t + eps) - m.speed(t - eps)) / (2 * eps), a_ref * 6 * 0.3 * 0.7, 1e-6);
}

TEST(Motion, DisplacementIsTheIntegralOfSpeed) {
    const double v0 = 0.05, T = 2e-4;
    const Motion m{v0, T};
    // Simpson is exact for the cubic speed on [0, T]; the tolerance 1e-10 rel covers rounding.
    for (double f : {0.1, 0.37, 0.5, 0.9, 1.0}) {
        const double t = f * T;
        expect_rel(m.displacement(t), simpson(m, 0.0, t, 1000), 1e-10);
    }
    // Beyond the ramp: integrate the two pieces separately (the speed has a kink-free but
    // piecewise definition at T).
    for (double f : {1.5, 3.0, 10.0}) {
        const double t = f * T;
        expect_rel(m.displacement(t), simpson(m, 0.0, T, 1000) + simpson(m, T, t, 1000), 1e-10);
    }
}

TEST(Motion, ConstantVelocityAfterTheRamp) {
    const double v0 = -0.02, T = 1e-3;
    const Motion m{v0, T};
    for (double t : {1.0001e-3, 2e-3, 5e-2}) {
        EXPECT_EQ(m.speed(t), v0);
        expect_rel(m.displacement(t), v0 * (t - 0.5 * T));
    }
    expect_rel(m.displacement(4e-3) - m.displacement(2e-3), v0 * 2e-3);
}

TEST(Motion, NoRampAndFixed) {
    const Motion step{0.1, 0.0};
    EXPECT_EQ(step.speed(1e-9), 0.1);
    expect_rel(step.displacement(2.0), 0.2);
    const Motion fixed{};
    EXPECT_EQ(fixed.speed(1.0), 0.0);
    EXPECT_EQ(fixed.displacement(1.0), 0.0);
}

// ---------------------------------------------------------------------------------------------
// Model::make and derive_constants
// ---------------------------------------------------------------------------------------------

TEST(Model, CellGeometry) {
    const double d = 2e-3;
    const Model m = Model::make(d, Plane::strain, {steel()}, 0.1, 0.3);
    expect_rel(m.R, 1e-3);
    expect_rel(m.S, d / std::sqrt(3.0));
    expect_rel(m.V, 0.5 * std::sqrt(3.0) * d * d);
    EXPECT_NEAR(m.w, 1.0 / 3.0, 1e-15);
    // Six faces of length S at distance R enclose the hexagon: 6·(½ S R) = V.
    expect_rel(3.0 * m.S * m.R, m.V);
    EXPECT_EQ(m.damping_ratio, 0.1);
    EXPECT_EQ(m.friction, 0.3);
    ASSERT_EQ(m.law.size(), 1u);
    const double G = 200e9 / 2.6;
    expect_rel(m.law[0].c, m.R / (2 * G));
    expect_rel(m.law[0].two_g, 2 * G);
    expect_rel(m.law[0].lambda_eff, m.constants[0].lambda_eff);
    EXPECT_EQ(m.law[0].zz_factor, 0.3);
}

TEST(Model, CriticalViscosityEqualElements) {
    const double d = 2e-3;
    const Model m = Model::make(d, Plane::strain, {steel()}, 0.1, 0.3);
    const double G = m.constants[0].G, rho = 7800.0;
    expect_rel(m.critical_viscosity(0, 0), std::sqrt(6.0) * d * std::sqrt(rho * G));
}

TEST(Model, CriticalViscosityTwoMaterials) {
    // η = (d/S)·2√(kμ), k = S/(c_a + c_b), μ = m_a m_b/(m_a + m_b): hand formula, symmetric.
    const double d = 1e-3;
    const Material soft{"soft", 50e9, 0.25, 2000.0};
    const Model m = Model::make(d, Plane::stress, {steel(), soft}, 0.1, 0.3);
    const double ca = m.R / (2 * m.constants[0].G), cb = m.R / (2 * m.constants[1].G);
    const double ma = 7800.0 * m.V, mb = 2000.0 * m.V;
    const double expected = (d / m.S) * 2.0 * std::sqrt(m.S / (ca + cb) * (ma * mb / (ma + mb)));
    expect_rel(m.critical_viscosity(0, 1), expected);
    expect_rel(m.critical_viscosity(1, 0), expected);
}

TEST(Model, CriticalTimeStep) {
    const double d = 2e-3;
    const Model m0 = Model::make(d, Plane::strain, {steel()}, 0.0, 0.3);
    const double G = m0.constants[0].G, rho = 7800.0;
    expect_rel(m0.critical_time_step(), d * std::sqrt(rho / (8 * G)));
    // ζ = 0.1: factor √1.12 − 0.2√3 = 0.712902…
    const Model m1 = Model::make(d, Plane::strain, {steel()}, 0.1, 0.3);
    const double factor = std::sqrt(1.12) - 0.2 * std::sqrt(3.0);
    expect_rel(m1.critical_time_step(), d * std::sqrt(rho / (8 * G)) * factor);
    EXPECT_LT(m1.critical_time_step(), m0.critical_time_step());
    // Two materials: the one with the larger shear wave speed limits the step.
    const Material fast{"fast", 400e9, 0.3, 2000.0};
    const Model m2 = Model::make(d, Plane::strain, {steel(), fast}, 0.0, 0.3);
    const double G2 = 400e9 / 2.6;
    expect_rel(m2.critical_time_step(), d * std::sqrt(2000.0 / (8 * G2)));
}

TEST(DeriveConstants, ManyBodyCoefficientAndModuli) {
    for (double nu : {-0.5, -0.1, 0.0, 0.2, 0.3, 0.45}) {
        for (Plane plane : {Plane::strain, Plane::stress}) {
            const double E = 100e9, rho = 5000.0;
            const MaterialConstants c = derive_constants({"m", E, nu, rho}, plane);
            const double G = E / (2 * (1 + nu));
            expect_rel(c.G, G);
            expect_rel(c.K, E / (3 * (1 - 2 * nu)));
            // D = 3ν/(1+ν) = 1 − 2G/(3K): 1e-12 absolute (D passes through 0 at ν = 0).
            EXPECT_NEAR(c.D, 3 * nu / (1 + nu), 1e-12);
            EXPECT_NEAR(c.D, 1 - 2 * c.G / (3 * c.K), 1e-12);
            // D·K_eff = λ_eff in both plane conditions; 1e-12·2G absolute (λ may be 0).
            EXPECT_NEAR(c.D * c.K_eff, c.lambda_eff, 1e-12 * 2 * G);
            expect_rel(c.c_s, std::sqrt(G / rho));
            if (plane == Plane::strain) {
                EXPECT_NEAR(c.lambda_eff, E * nu / ((1 + nu) * (1 - 2 * nu)), 1e-12 * 2 * G);
                expect_rel(c.K_eff, c.K);
                EXPECT_EQ(c.zz_factor, nu);
                expect_rel(c.c_p, std::sqrt(E * (1 - nu) / ((1 + nu) * (1 - 2 * nu) * rho)));
            } else {
                EXPECT_NEAR(c.lambda_eff, E * nu / (1 - nu * nu), 1e-12 * 2 * G);
                expect_rel(c.K_eff, E / (3 * (1 - nu)));
                EXPECT_EQ(c.zz_factor, 0.0);
                expect_rel(c.c_p, std::sqrt(E / ((1 - nu * nu) * rho)));
            }
            // c_p² = (λ_eff + 2G)/ρ in both conditions.
            expect_rel(c.c_p * c.c_p, (c.lambda_eff + 2 * G) / rho, 1e-12);
        }
    }
}

TEST(DeriveConstants, SteelPlaneStrainNumbers) {
    // E = 200 GPa, ν = 0.3: G = 76.923 GPa, λ = 115.385 GPa, K = 166.667 GPa, D = 0.692308.
    const MaterialConstants c = derive_constants(steel(), Plane::strain);
    expect_rel(c.G, 200e9 / 2.6);
    expect_rel(c.lambda_eff, 200e9 * 0.3 / (1.3 * 0.4));
    expect_rel(c.K, 200e9 / 1.2);
    expect_rel(c.D, 0.9 / 1.3);
    // c_p = √((λ+2G)/ρ) = √(269.23e9/7800) = 5875.1 m/s.
    EXPECT_NEAR(c.c_p, 5875.1, 0.1);
}

} // namespace
} // namespace mcafrac

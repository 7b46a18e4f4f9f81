// Corner exponents (src/study/corner.hpp, docs/corner.md): Rao's frictionless Eqs. (10)/(11) and
// the bonded Williams/Bogy bimaterial corner, checked against closed-form limits.
#include "study/corner.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using namespace mcafrac::corner;
using cplx = std::complex<double>;

constexpr double deg = pi / 180;

// --- Rao, frictionless punch -----------------------------------------------------------------

TEST(RaoCorner, Eq11RootsOfTheIssue) {
    // Issue 4: e = 0.2 → 0.0706, e = 1 → 0.2260 (paper: 0.226), e = 10 → 0.4443.
    EXPECT_NEAR(rao_exponent(0.2), 0.0706, 5e-5);
    EXPECT_NEAR(rao_exponent(1.0), 0.2260, 5e-5);
    EXPECT_NEAR(rao_exponent(10.0), 0.4443, 5e-5);
    for (double e : {0.2, 1.0, 10.0}) {
        const double lambda = rao_exponent(e);
        EXPECT_NEAR(rao_eq11(lambda, e), 0.0, 1e-12) << "e = " << e;
        EXPECT_LT(rao_eq11(lambda - 1e-4, e) * rao_eq11(lambda + 1e-4, e), 0.0) << "e = " << e;
    }
}

TEST(RaoCorner, Eq10AtRightAngleIsEq11) {
    for (double e : {0.05, 0.2, 1.0, 3.0, 10.0}) {
        for (double lambda = 0.01; lambda < 1.0; lambda += 0.0137) {
            const double a = rao_eq10(lambda, e, pi / 2);
            const double b = rao_eq11(lambda, e);
            EXPECT_NEAR(a, b, 1e-12 * (1 + std::abs(b))) << "e = " << e << " lambda = " << lambda;
        }
        EXPECT_DOUBLE_EQ(rao_exponent(e, pi / 2), rao_exponent(e));
    }
}

TEST(RaoCorner, RegularFormHasTheSameRoots) {
    for (double theta : {75 * deg, 90 * deg, 120 * deg, 150 * deg}) {
        for (double e : {0.2, 1.0, 10.0}) {
            const double lambda = rao_exponent(e, theta);
            if (lambda == 0.0) {
                continue;
            }
            EXPECT_NEAR(rao_eq10(lambda, e, theta), 0.0, 1e-10);
            EXPECT_NEAR(rao_eq10_regular(lambda, e, theta), 0.0, 1e-12);
        }
    }
}

TEST(RaoCorner, PrintedEquationIsTheFrictionlessJunction) {
    // The frictionless junction built from Williams' Airy functions vanishes at Rao's root and
    // changes sign across it: Eq. (10) is printed correctly, for e = E'_p/E'_h (E' = E plane
    // stress, E/(1 − ν²) plane strain), without any other Poisson-ratio dependence.
    struct Case {
        double nu_p, nu_h;
        bool plane_strain;
    };
    const std::vector<Case> cases = {{0.3, 0.3, true},
                                     {0.3, 0.3, false},
                                     {0.1, 0.4, false},
                                     {0.1, 0.4, true},
                                     {0.45, 0.2, true}};
    for (const Case& c : cases) {
        for (double theta : {90 * deg, 110 * deg, 135 * deg, 160 * deg, 180 * deg}) {
            for (double e : {0.2, 1.0, 10.0}) {
                const double e_rao =
                    c.plane_strain ? e * (1 - c.nu_h * c.nu_h) / (1 - c.nu_p * c.nu_p) : e;
                const double p = 1 - rao_exponent(e_rao, theta);
                ASSERT_LT(p, 1.0);
                const auto det = [&](double q) {
                    return frictionless_corner_determinant(q, e, c.nu_p, c.nu_h, c.plane_strain,
                                                           theta)
                        .real();
                };
                const double below = det(p - 1e-3), above = det(p + 1e-3);
                EXPECT_LT(std::abs(det(p)), 1e-9 * std::max(std::abs(below), std::abs(above)))
                    << "theta = " << theta / deg << " e = " << e;
                EXPECT_LT(below * above, 0.0) << "theta = " << theta / deg << " e = " << e;
            }
        }
    }
}

TEST(RaoCorner, LimitsAndTrend) {
    // θ = 90°: λ rises monotonically with e, from 0 (soft punch) to 1/2 (rigid flat punch).
    double previous = 0;
    for (double e : {0.01, 0.05, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 100.0, 1e4}) {
        const double lambda = rao_exponent(e);
        EXPECT_GT(lambda, previous) << "e = " << e;
        EXPECT_LT(lambda, 0.5);
        previous = lambda;
    }
    EXPECT_NEAR(rao_exponent(1e6), 0.5, 1e-4);
    EXPECT_LT(rao_exponent(1e-3), 1e-3);
    // No singular root for a sharp, soft punch.
    EXPECT_EQ(rao_exponent(1.0, 60 * deg), 0.0);
}

// --- Williams basis --------------------------------------------------------------------------

TEST(WilliamsBasis, DisplacementsSatisfyHookeWithTheStresses) {
    // Strains of 2μu (finite differences in r and φ) against Hooke's law in κ form:
    // 2μ ε_rr = σ_rr − (3 − κ)/4 (σ_rr + σ_φφ), likewise ε_φφ, and 2μ ε_rφ = σ_rφ.
    for (const cplx p : {cplx(0.37, 0.0), cplx(0.62, 0.11), cplx(1.7, -0.3)}) {
        for (double kappa : {1.8, 2.2, 3.0}) {
            for (double phi : {0.3, 1.4, 3.9}) {
                const double r = 1.3, h = 1e-5;
                const auto b = williams_basis(p, kappa, phi);
                const auto bp = williams_basis(p, kappa, phi + h);
                const auto bm = williams_basis(p, kappa, phi - h);
                for (std::size_t k = 0; k < 4; ++k) {
                    // 2μ u = r^p U(φ): ∂/∂r → p r^(p−1) U, ∂/∂φ → r^p U'.
                    const cplx rp = std::pow(cplx(r), p);
                    const cplx rm = std::pow(cplx(r), p - 1.0);
                    const cplx ur = rp * b[k].u_r, up = rp * b[k].u_p;
                    const cplx dur_dr = p * rm * b[k].u_r, dup_dr = p * rm * b[k].u_p;
                    const cplx dur_dphi = rp * (bp[k].u_r - bm[k].u_r) / (2 * h);
                    const cplx dup_dphi = rp * (bp[k].u_p - bm[k].u_p) / (2 * h);
                    const cplx e_rr = dur_dr;
                    const cplx e_pp = ur / r + dup_dphi / r;
                    const cplx g_rp = dur_dphi / r + dup_dr - up / r;
                    const cplx s_rr = rm * b[k].s_rr, s_pp = rm * b[k].s_pp, s_rp = rm * b[k].s_rp;
                    const double c = (3 - kappa) / 4;
                    const double scale = 1 + std::abs(s_rr) + std::abs(s_pp) + std::abs(s_rp);
                    EXPECT_LT(std::abs(e_rr - (s_rr - c * (s_rr + s_pp))), 1e-7 * scale);
                    EXPECT_LT(std::abs(e_pp - (s_pp - c * (s_rr + s_pp))), 1e-7 * scale);
                    EXPECT_LT(std::abs(0.5 * g_rp - s_rp), 1e-7 * scale);
                }
            }
        }
    }
}

// --- Homogeneous wedges ----------------------------------------------------------------------

TEST(WilliamsWedge, KnownExponents) {
    EXPECT_NEAR(williams_wedge_exponent(1.5 * pi), 0.4555, 5e-5);
    EXPECT_NEAR(williams_wedge_exponent(1.5 * pi), 0.455516, 1e-6);
    EXPECT_NEAR(williams_wedge_exponent(2 * pi), 0.5, 1e-9); // crack
    EXPECT_EQ(williams_wedge_exponent(pi), 0.0);             // half-plane: no singularity
    EXPECT_EQ(williams_wedge_exponent(0.5 * pi), 0.0);
    EXPECT_NEAR(williams_wedge_residual(1 - 0.455516, 1.5 * pi), 0.0, 1e-5);
}

TEST(BondedCorner, EqualMaterialsGiveThe270DegreeWedge) {
    const double expected = williams_wedge_exponent(1.5 * pi);
    for (double nu : {0.0, 0.2, 0.3, 0.45}) {
        for (bool plane_strain : {true, false}) {
            const CornerResult r = bonded_corner_exponent(1.0, nu, nu, plane_strain);
            EXPECT_NEAR(r.exponent, 0.4555, 5e-5);
            EXPECT_NEAR(r.exponent, expected, 1e-9) << "nu = " << nu;
            EXPECT_FALSE(r.complex);
            EXPECT_EQ(r.imag, 0.0);
            // The second root is Williams' antisymmetric mode, sin(pω) = p sin ω: p = 0.9085.
            const auto roots = bonded_corner_roots(1.0, nu, nu, plane_strain);
            ASSERT_EQ(roots.size(), 2u);
            const double p2 = roots[1].real();
            EXPECT_NEAR(std::sin(p2 * 1.5 * pi) - p2 * std::sin(1.5 * pi), 0.0, 1e-9);
            EXPECT_NEAR(p2, 0.9085, 5e-5);
        }
    }
}

// --- Bonded corner: roots and determinant ----------------------------------------------------

TEST(BondedCorner, DeterminantVanishesAndChangesSignAtRealRoots) {
    for (double e : {0.2, 0.5, 1.0, 3.0, 10.0}) {
        for (bool plane_strain : {true, false}) {
            const CornerResult r = bonded_corner_exponent(e, 0.3, 0.3, plane_strain);
            if (r.complex) {
                continue;
            }
            const double p = 1 - r.exponent;
            const auto det = [&](double q) {
                return bonded_corner_determinant(q, e, 0.3, 0.3, plane_strain).real();
            };
            const double below = det(p - 1e-4), above = det(p + 1e-4);
            EXPECT_LT(std::abs(det(p)), 1e-8 * std::max(std::abs(below), std::abs(above)))
                << "e = " << e;
            EXPECT_LT(below * above, 0.0) << "e = " << e;
            EXPECT_EQ(bonded_corner_determinant(cplx(p, 0), e, 0.3, 0.3, plane_strain).imag(), 0.0);
        }
    }
}

TEST(BondedCorner, ComplexRootsAreZerosOfTheDeterminant) {
    for (double e : {10.0, 30.0, 100.0}) {
        const CornerResult r = bonded_corner_exponent(e, 0.3, 0.3, false);
        ASSERT_TRUE(r.complex) << "e = " << e;
        const cplx p(1 - r.exponent, r.imag);
        const double ref = std::abs(bonded_corner_determinant(p + 1e-3, e, 0.3, 0.3, false));
        EXPECT_LT(std::abs(bonded_corner_determinant(p, e, 0.3, 0.3, false)), 1e-8 * ref);
        EXPECT_LT(std::abs(bonded_corner_determinant(std::conj(p), e, 0.3, 0.3, false)),
                  1e-8 * ref);
        // Exactly one zero in a small box around it (argument principle).
        EXPECT_EQ(count_zeros(e, 0.3, 0.3, false, pi / 2, p.real() - 1e-3, p.real() + 1e-3,
                              p.imag() - 1e-3, p.imag() + 1e-3),
                  1);
    }
}

TEST(BondedCorner, RootListMatchesTheArgumentPrinciple) {
    for (double e : {0.01, 0.2, 1.0, 4.0, 10.0, 100.0}) {
        for (bool plane_strain : {true, false}) {
            const auto roots = bonded_corner_roots(e, 0.3, 0.3, plane_strain);
            int n = 0;
            for (const cplx& p : roots) {
                n += p.imag() > 0 ? 2 : 1;
            }
            EXPECT_EQ(n, count_zeros(e, 0.3, 0.3, plane_strain, pi / 2, 1e-3, 1 - 1e-3, -1, 1))
                << "e = " << e;
        }
    }
}

TEST(BondedCorner, InterfaceCrackLimit) {
    // θ = π: two bonded half-planes with a traction-free ray, the interface crack:
    // p = 1/2 ± iε, ε = ln((1 − β)/(1 + β))/(2π) (Williams 1959; Dundurs β).
    for (double e : {0.1, 1.0, 10.0}) {
        for (bool plane_strain : {true, false}) {
            const CornerResult r = bonded_corner_exponent(e, 0.3, 0.2, plane_strain, pi);
            const Dundurs d = dundurs(e, 0.3, 0.2, plane_strain);
            const double eps = std::log((1 - d.beta) / (1 + d.beta)) / (2 * pi);
            EXPECT_NEAR(r.exponent, 0.5, 1e-9);
            EXPECT_TRUE(r.complex);
            EXPECT_NEAR(r.imag, std::abs(eps), 1e-9) << "e = " << e;
        }
    }
}

TEST(BondedCorner, HomogeneousCrackIsADoubleRealRoot) {
    // θ = π, equal materials: the crack, p = 1/2 for both modes (no sign change of det).
    for (bool plane_strain : {true, false}) {
        const CornerResult r = bonded_corner_exponent(1.0, 0.3, 0.3, plane_strain, pi);
        EXPECT_NEAR(r.exponent, 0.5, 1e-7);
        EXPECT_FALSE(r.complex);
        EXPECT_EQ(count_zeros(1.0, 0.3, 0.3, plane_strain, pi, 0.4, 0.6, -0.1, 0.1), 2);
    }
}

TEST(BondedCorner, DependsOnlyOnDundursParameters) {
    // Plane strain (e, ν_p, ν_h) and a plane-stress pair with the same (α, β) give the same roots.
    const double e = 3.0, nu_p = 0.25, nu_h = 0.35;
    const Dundurs d = dundurs(e, nu_p, nu_h, true);
    const double nu1 = 0.1; // plane stress punch
    const double k1 = kolosov(nu1, false);
    const double g_k2p1 = (k1 + 1) * (1 + d.alpha) / (1 - d.alpha);         // Γ(κ2 + 1)
    const double g_k2m1 = (k1 - 1) + 2 * d.beta * (k1 + 1) / (1 - d.alpha); // Γ(κ2 − 1)
    const double gamma = 0.5 * (g_k2p1 - g_k2m1);
    const double k2 = (g_k2p1 + g_k2m1) / (2 * gamma);
    const double nu2 = (3 - k2) / (1 + k2); // plane stress κ = (3 − ν)/(1 + ν)
    const double e2 = gamma * (1 + nu1) / (1 + nu2);
    const Dundurs d2 = dundurs(e2, nu1, nu2, false);
    ASSERT_NEAR(d2.alpha, d.alpha, 1e-12);
    ASSERT_NEAR(d2.beta, d.beta, 1e-12);
    const auto a = bonded_corner_roots(e, nu_p, nu_h, true);
    const auto b = bonded_corner_roots(e2, nu1, nu2, false);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
        EXPECT_NEAR(std::abs(a[i] - b[i]), 0.0, 1e-9);
    }
}

TEST(BondedCorner, SoftPunchLimitIsTheClampedFreeQuarterPlane) {
    // e → 0: the half-space is rigid, the punch a 90° wedge clamped on the interface.
    for (bool plane_strain : {true, false}) {
        const double kappa = kolosov(0.3, plane_strain);
        const cplx p0 = clamped_free_root(kappa, pi / 2);
        EXPECT_EQ(p0.imag(), 0.0);
        const CornerResult r = bonded_corner_exponent(1e-6, 0.3, 0.3, plane_strain);
        EXPECT_FALSE(r.complex);
        EXPECT_NEAR(1 - r.exponent, p0.real(), 1e-5);
    }
    EXPECT_NEAR(1 - clamped_free_root(kolosov(0.3, true), pi / 2).real(), 0.2888, 1e-4);
}

TEST(BondedCorner, RigidPunchLimitIsMuskhelishvilisBondedPunch) {
    // e → ∞: the bonded rigid flat punch, σ ~ r^(−1/2 + iε), ε = ln κ_h/(2π).
    for (bool plane_strain : {true, false}) {
        for (double nu : {0.2, 0.3, 0.4}) {
            const double kappa = kolosov(nu, plane_strain);
            const cplx p_inf = clamped_free_root(kappa, pi);
            EXPECT_NEAR(p_inf.real(), 0.5, 1e-12);
            EXPECT_NEAR(p_inf.imag(), std::log(kappa) / (2 * pi), 1e-12);
            const CornerResult r = bonded_corner_exponent(1e6, nu, nu, plane_strain);
            EXPECT_TRUE(r.complex);
            EXPECT_NEAR(r.exponent, 0.5, 1e-5);
            EXPECT_NEAR(r.imag, std::log(kappa) / (2 * pi), 1e-5);
        }
    }
}

TEST(BondedCorner, TrendWithStiffnessRatio) {
    // λ(e) rises monotonically from the clamped-free value (e → 0) to ≈ 1/2 near e ≈ 4; beyond,
    // the two smallest real roots meet (e ≈ 12 plane strain, ≈ 9.5 plane stress, ν = 0.3), λ dips,
    // and the complex pair then tends to Muskhelishvili's p = 1/2 ± iε: λ → 1/2 from below.
    // λ stays ≤ 1/2 throughout.
    for (bool plane_strain : {true, false}) {
        double previous = 0;
        for (double e : {0.01, 0.05, 0.2, 0.5, 1.0, 2.0, 3.0}) {
            const double lambda = bonded_corner_exponent(e, 0.3, 0.3, plane_strain).exponent;
            EXPECT_GT(lambda, previous) << "e = " << e;
            previous = lambda;
        }
        for (double e : {0.01, 0.3, 1.0, 4.0, 8.0, 12.0, 20.0, 100.0, 1e4}) {
            EXPECT_LE(bonded_corner_exponent(e, 0.3, 0.3, plane_strain).exponent, 0.5 + 1e-9);
        }
        double prev_large = 0;
        for (double e : {20.0, 50.0, 200.0, 1e3, 1e4}) {
            const CornerResult r = bonded_corner_exponent(e, 0.3, 0.3, plane_strain);
            EXPECT_TRUE(r.complex);
            EXPECT_GT(r.exponent, prev_large);
            prev_large = r.exponent;
        }
        EXPECT_LT(bonded_corner_exponent(10.0, 0.3, 0.3, plane_strain).exponent,
                  bonded_corner_exponent(4.0, 0.3, 0.3, plane_strain).exponent);
    }
}

TEST(BondedCorner, PlaneStrainAndPlaneStressDifferOnlyForDissimilarMaterials) {
    for (double e : {0.2, 10.0}) {
        const Dundurs ds = dundurs(e, 0.3, 0.3, true), dp = dundurs(e, 0.3, 0.3, false);
        EXPECT_NEAR(ds.alpha, dp.alpha, 1e-12); // equal ν: α = (e − 1)/(e + 1) in both
        EXPECT_NEAR(ds.alpha, (e - 1) / (e + 1), 1e-12);
        EXPECT_GT(std::abs(ds.beta - dp.beta), 1e-3);
        const double a = bonded_corner_exponent(e, 0.3, 0.3, true).exponent;
        const double b = bonded_corner_exponent(e, 0.3, 0.3, false).exponent;
        EXPECT_GT(std::abs(a - b), 1e-3) << "e = " << e;
    }
    const Dundurs d1 = dundurs(1.0, 0.3, 0.3, true);
    EXPECT_NEAR(d1.alpha, 0.0, 1e-15);
    EXPECT_NEAR(d1.beta, 0.0, 1e-15);
    EXPECT_DOUBLE_EQ(bonded_corner_exponent(1.0, 0.3, 0.3, true).exponent,
                     bonded_corner_exponent(1.0, 0.3, 0.3, false).exponent);
}

TEST(BondedCorner, TableValues) {
    // docs/corner.md table, ν = 0.3.
    EXPECT_NEAR(bonded_corner_exponent(0.2, 0.3, 0.3, true).exponent, 0.3607, 5e-5);
    EXPECT_NEAR(bonded_corner_exponent(0.2, 0.3, 0.3, false).exponent, 0.3405, 5e-5);
    EXPECT_NEAR(bonded_corner_exponent(10.0, 0.3, 0.3, true).exponent, 0.4797, 5e-5);
    const CornerResult r = bonded_corner_exponent(10.0, 0.3, 0.3, false);
    EXPECT_NEAR(r.exponent, 0.4398, 5e-5);
    EXPECT_TRUE(r.complex);
    EXPECT_NEAR(r.imag, 0.0109, 5e-5);
}

TEST(BondedCorner, RejectsBadInput) {
    EXPECT_THROW(bonded_corner_exponent(0.0, 0.3, 0.3, true), std::invalid_argument);
    EXPECT_THROW(bonded_corner_exponent(1.0, 0.5, 0.3, true), std::invalid_argument);
    EXPECT_THROW(bonded_corner_exponent(1.0, 0.3, 0.3, true, 0.0), std::invalid_argument);
    EXPECT_THROW(rao_exponent(-1.0), std::invalid_argument);
    EXPECT_THROW(rao_exponent(1.0, 4.0), std::invalid_argument);
    EXPECT_THROW(corner_report(1.0, 200.0, 0.3, 0.3), std::invalid_argument);
}

// --- Report ----------------------------------------------------------------------------------

TEST(CornerReport, PrintsBothExponents) {
    const std::string r1 = corner_report(1.0, 90.0, 0.3, 0.3);
    EXPECT_NE(r1.find("Rao Eq. (11), frictionless"), std::string::npos);
    EXPECT_NE(r1.find("lambda = 0.2260"), std::string::npos);
    EXPECT_NE(r1.find("bonded, plane strain:        lambda = 0.4555"), std::string::npos);
    EXPECT_NE(r1.find("bonded, plane stress:        lambda = 0.4555"), std::string::npos);
    EXPECT_EQ(r1.find("complex"), std::string::npos);

    const std::string r10 = corner_report(10.0, 90.0, 0.3, 0.3);
    EXPECT_NE(r10.find("lambda = 0.4443"), std::string::npos);
    EXPECT_NE(r10.find("complex p = 0.5602 +/- 0.0109i"), std::string::npos);

    const std::string r120 = corner_report(1.0, 120.0, 0.3, 0.3);
    EXPECT_NE(r120.find("Rao Eq. (10)"), std::string::npos);

    const std::string mixed = corner_report(1.0, 90.0, 0.2, 0.4);
    EXPECT_NE(mixed.find("e' = E'_p/E'_h"), std::string::npos);
}

} // namespace

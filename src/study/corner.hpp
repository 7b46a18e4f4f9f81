// Corner exponents of a punch on a half-space (docs/corner.md; Dimaki et al. 2018, Sec. 4).
//
// Two eigenvalue problems for the stress singularity at the corner of an elastic punch (modulus
// E_p, Poisson's ratio ν_p) on an elastic half-space (E_h, ν_h), e = E_p/E_h:
//
//  1. Rao's Eq. (10)/(11): a FRICTIONLESS punch (smooth contact, no shear transmitted).
//  2. The BONDED bimaterial corner (Williams/Bogy): punch wedge perfectly bonded to a half-plane,
//     the situation of the MCA model, whose punch/half-space interface is bonded.
//
// Conventions (everywhere in this file):
//  - Polar coordinates (r, φ) centred at the corner; the asymptotic fields are
//      σ_ij ~ r^(p−1) f_ij(φ),   u_i ~ r^p g_i(φ),
//    and the SINGULARITY EXPONENT is λ = 1 − p, i.e. σ ~ r^(−λ). 0 < Re p < 1 is the range of
//    singular stresses with finite strain energy; λ ∈ (0, 1).
//  - All angles in radians unless the name says _deg; moduli enter only as the ratio e (1).
//  - Kolosov constant κ = 3 − 4ν (plane strain) or (3 − ν)/(1 + ν) (plane stress).
//  - The "dominant" root is the one with the smallest Re p in (0, 1) (largest λ): it is the term
//    that governs the stress as r → 0.
#pragma once

#include <array>
#include <complex>
#include <string>
#include <vector>

namespace mcafrac::corner {

inline constexpr double pi = 3.14159265358979323846;

// ---------------------------------------------------------------------------------------------
// 1. Rao (1971), frictionless punch
// ---------------------------------------------------------------------------------------------

/// Residual of Eq. (10) exactly as printed in the paper, LHS − RHS, with x = 1 − λ:
///   tan(xπ)[x sin 2θ + sin 2xθ] + e[1 − cos 2xθ − x²(1 − cos 2θ)].
/// θ = punch corner angle (rad, 90° = rectangular punch), e = E_p/E_h (1), λ as in σ ~ r^(−λ).
/// Strictly e is the ratio of plane moduli E'_p/E'_h (E' = E in plane stress, E/(1 − ν²) in
/// plane strain); the two agree in plane strain only for ν_p = ν_h.
/// Has a pole at λ = 1/2 (tan); use rao_eq10_regular() for root finding.
double rao_eq10(double lambda, double e, double theta);

/// Residual of Eq. (11) as printed (θ = π/2), with x = 1 − λ:
///   tan(xπ) sin(xπ) + e[1 − cos(xπ) − 2x²].
/// Eq. (11) is literally Eq. (10) at θ = π/2 (sin 2θ = 0, sin 2xθ = sin xπ, 1 − cos 2θ = 2); the
/// unit tests check that numerically.
double rao_eq11(double lambda, double e);

/// Eq. (10) multiplied by cos(xπ), x = 1 − λ, which removes the pole of tan at λ = 1/2:
///   R(λ) = sin(xπ)[x sin 2θ + sin 2xθ] + e cos(xπ)[1 − cos 2xθ − x²(1 − cos 2θ)].
/// R is smooth, and its zeros in (0, 1) are those of Eq. (10): an extra zero at λ = 1/2 would
/// need sin θ (1 + cos θ) = 0, i.e. θ = π, where Eq. (10) reads ∞·0 at λ = 1/2 and R gives the
/// right answer (frictionless interface crack, λ = 1/2; checked against the frictionless
/// junction determinant). λ = 0 and λ = 1 are trivial zeros of R for every θ.
double rao_eq10_regular(double lambda, double e, double theta);

/// Root λ ∈ (0, 1) of Rao's Eq. (10) (Eq. (11) for θ = π/2): the singularity exponent of the
/// stress at the corner of a frictionless punch, σ ~ r^(−λ).
///
/// Method: rao_eq10_regular() is scanned on a uniform grid of λ in (0, 1) (the trivial zeros at
/// the end points excluded) and each sign change is refined by bisection to machine precision.
/// Branch: if several roots exist the largest λ (smallest x = 1 − λ, the dominant term as r → 0)
/// is returned. For θ = π/2 there is exactly one root, in (0, 1/2): it rises from 0 (e → 0, soft
/// punch) to 1/2 (e → ∞, the rigid flat punch, σ ~ r^(−1/2)); e = 0.2, 1, 10 give 0.0706, 0.2260,
/// 0.4443. Returns 0 if there is no root in (0, 1): bounded stress, a punch sharper than a
/// threshold angle that rises from ≈ 50° (e = 10) through ≈ 77° (e = 1) and ≈ 87° (e = 0.2) to
/// 90° as e → 0.
/// e > 0, 0 < θ ≤ π; std::invalid_argument otherwise.
double rao_exponent(double e, double theta = pi / 2);

// ---------------------------------------------------------------------------------------------
// Materials
// ---------------------------------------------------------------------------------------------

/// Kolosov constant κ = 3 − 4ν (plane strain) or (3 − ν)/(1 + ν) (plane stress).
double kolosov(double nu, bool plane_strain);

/// Dundurs' bimaterial parameters for material 1 (punch) and 2 (half-space), Γ = μ1/μ2:
///   α = [Γ(κ2 + 1) − (κ1 + 1)] / [Γ(κ2 + 1) + (κ1 + 1)],
///   β = [Γ(κ2 − 1) − (κ1 − 1)] / [Γ(κ2 + 1) + (κ1 + 1)].
/// The bonded-corner eigenvalues depend on the materials only through (α, β).
struct Dundurs {
    double alpha;
    double beta;
};
Dundurs dundurs(double e, double nu_punch, double nu_half, bool plane_strain);

// ---------------------------------------------------------------------------------------------
// Williams' Airy-function basis
// ---------------------------------------------------------------------------------------------

/// Angular factors of one Airy stress function Φ = r^(p+1) F(φ) (Barber, Elasticity, Table 8.1):
/// σ_rr = r^(p−1) s_rr, σ_φφ = r^(p−1) s_pp, σ_rφ = r^(p−1) s_rp, 2μ u_r = r^p u_r,
/// 2μ u_φ = r^p u_p.
struct AngularField {
    std::complex<double> s_rr, s_pp, s_rp, u_r, u_p;
};

/// The four Williams terms F = sin((p+1)φ), cos((p+1)φ), sin((p−1)φ), cos((p−1)φ) at angle φ
/// for a material with Kolosov constant κ. They are independent for p ∉ {0, 1}; at p = 0 and
/// p = 1 the basis degenerates and every determinant built from it vanishes trivially.
std::array<AngularField, 4> williams_basis(std::complex<double> p, double kappa, double phi);

// ---------------------------------------------------------------------------------------------
// 2. Bonded bimaterial corner (Williams 1952, Bogy 1971)
// ---------------------------------------------------------------------------------------------

/// Result of a corner eigenvalue search: exponent = λ = 1 − Re p of the dominant root (σ ~
/// r^(−λ)); complex = true if that root is complex, p = (1 − λ) ± i·imag (an oscillatory
/// singularity r^(−λ) cos(imag·ln r + ψ)), imag = 0 otherwise. exponent = 0 means no root with
/// 0 < Re p < 1 (bounded stress).
struct CornerResult {
    double exponent;
    bool complex;
    double imag;
};

/// Williams determinant det M(p) of the bonded junction: material 1 (punch) is the wedge
/// 0 ≤ φ ≤ θ, material 2 (half-space) the wedge θ ≤ φ ≤ θ + π; the faces φ = 0 (punch side) and
/// φ = θ + π (half-space surface) are traction-free (σ_φφ = σ_rφ = 0), the interface φ = θ is
/// perfectly bonded (σ_φφ, σ_rφ, u_r, u_φ continuous). 8×8: 4 Airy coefficients per material.
/// Displacement rows are multiplied by 2μ2, so only Γ = μ1/μ2 = e(1 + ν_h)/(1 + ν_p) and κ1, κ2
/// enter. Real for real p; det(p̄) = conj det(p). Normalisation arbitrary (only zeros matter).
std::complex<double> bonded_corner_determinant(std::complex<double> p, double e, double nu_punch,
                                               double nu_half, bool plane_strain,
                                               double theta = pi / 2);

/// The same junction with a FRICTIONLESS interface (σ_rφ = 0 on both sides, σ_φφ and u_φ
/// continuous): the problem of Rao's Eq. (10). Used to verify the printed equation.
std::complex<double> frictionless_corner_determinant(std::complex<double> p, double e,
                                                     double nu_punch, double nu_half,
                                                     bool plane_strain, double theta = pi / 2);

/// All roots p of bonded_corner_determinant with 0 < Re p < 1 and 0 ≤ Im p ≤ 1 (one of each
/// conjugate pair), sorted by Re p. Real roots: sign-change scan of the real determinant on the
/// real axis + bisection. Complex roots: Newton iteration in the complex plane from a grid of
/// starting points in the upper half of the strip; the count is checked against the argument
/// principle (count_zeros) and the grid refined (up to 4 levels) if roots are missing. A real
/// root of even multiplicity (no sign change, e.g. the homogeneous crack at θ = π) is taken from
/// Newton's near-real limits when the count says it is missing.
std::vector<std::complex<double>> bonded_corner_roots(double e, double nu_punch, double nu_half,
                                                      bool plane_strain, double theta = pi / 2);

/// Dominant root of the bonded corner (smallest Re p in (0, 1)), reported as λ = 1 − Re p with
/// the imaginary part if complex. e = E_p/E_h > 0; θ = punch corner angle, 0 < θ ≤ π (default
/// 90°; θ = π is the interface crack, p = 1/2 ± i ln((1 − β)/(1 + β))/(2π)); −1 < ν < 1/2.
/// For e = 1 and ν_p = ν_h the junction is a homogeneous 270° wedge and λ = 0.4555 for any ν
/// and either plane condition. Limits (θ = 90°): e → 0 gives the quarter plane clamped on the
/// interface (clamped_free_residual, ω = π/2); e → ∞ gives the half-plane clamped along the rigid
/// punch base, p = 1/2 ± i ln(κ_h)/(2π) (Muskhelishvili's bonded rigid punch), λ → 1/2.
CornerResult bonded_corner_exponent(double e, double nu_punch, double nu_half, bool plane_strain,
                                    double theta = pi / 2);

/// Number of non-trivial zeros (with multiplicity) of bonded_corner_determinant inside the
/// rectangle re_lo < Re p < re_hi, im_lo < Im p < im_hi, by the argument principle: winding
/// number of det(p)/(p⁸(p − 1)) along the boundary, adaptively sampled so that each step turns
/// the argument by < π/8. The trivial zeros p = 0 (order 8: degenerate basis) and p = 1 (order
/// 1: rigid rotation) are divided out and never counted.
int count_zeros(double e, double nu_punch, double nu_half, bool plane_strain, double theta,
                double re_lo, double re_hi, double im_lo, double im_hi);

// ---------------------------------------------------------------------------------------------
// Homogeneous wedges (independent checks)
// ---------------------------------------------------------------------------------------------

/// Williams (1952) traction-free homogeneous wedge of total angle ω, symmetric (mode I) family:
///   sin(pω) + p sin ω = 0     (antisymmetric, mode II: sin(pω) − p sin ω = 0).
/// In Williams' half-angle notation α = ω/2 this is sin(2pα) = −p sin 2α.
double williams_wedge_residual(double p, double wedge_angle);

/// Singularity exponent λ = 1 − p of the smallest root p ∈ (0, 1) of williams_wedge_residual:
/// ω = 3π/2 (270° re-entrant corner) → p = 0.544484, λ = 0.455516; ω = 2π (crack) → 1/2.
/// Returns 0 if there is no root in (0, 1) (ω ≤ π: no singularity).
double williams_wedge_exponent(double wedge_angle);

/// Homogeneous wedge of angle ω, one face clamped (u = 0), the other traction-free:
///   κ² + 1 + 2κ cos(2pω) − 4p² sin²ω = 0   (the clamped–free case of Williams 1952).
/// For ω = π the roots are p = 1/2 ± i ln κ/(2π). Complex-valued for complex p. This closed form
/// is independent of the 8×8 determinant; the tests match it to the e → 0 (ω = π/2) and e → ∞
/// (ω = π) limits of bonded_corner_exponent.
std::complex<double> clamped_free_residual(std::complex<double> p, double kappa,
                                           double wedge_angle);

/// Dominant root p (smallest Re p in (0, 1), Im p ≥ 0) of clamped_free_residual, found by Newton
/// iteration from a grid of starting points; used as the e → 0 and e → ∞ limits of the bonded
/// corner (ω = θ with κ = κ_p, and ω = π with κ = κ_h).
std::complex<double> clamped_free_root(double kappa, double wedge_angle);

// ---------------------------------------------------------------------------------------------
// 3. Report
// ---------------------------------------------------------------------------------------------

/// Text printed by `mcafrac corner --e E [--theta DEG]`: Rao's frictionless exponent (Eq. 10,
/// Eq. 11 at 90°) and the bonded-corner exponent in plane strain and plane stress, one line of
/// explanation each; the bonded corner is solved for the same corner angle. e = E_p/E_h,
/// theta_deg = punch corner angle in degrees (0 < θ ≤ 180). If ν_p ≠ ν_h, Rao's root is also
/// printed for the plane-strain ratio e' = e(1 − ν_h²)/(1 − ν_p²).
std::string corner_report(double e, double theta_deg = 90.0, double nu_p = 0.3, double nu_h = 0.3);

} // namespace mcafrac::corner

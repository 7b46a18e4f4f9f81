// The arithmetic of one time step, per pair and per element, written once and shared by the two
// step paths: the reference loops (phases.cpp) and the fast path (fast_path.cpp). Both call these
// functions with the same inputs and add the per-face terms into the element sums in the same
// order (ascending pair index), so the two paths do the same floating-point operations and give
// bit-identical results (ARCHITECTURE.md "Performance").
//
// Every division by a quantity that is constant during a run (material constants, Δt, d) is done
// once, in Model::make / Model::pair_constants or by the caller, and the loops multiply by the
// reciprocal. The only divisions left in a step are 1/r_new per pair and the free-face
// correction of elements with missing or open faces.
//
// Products that are added are fused where it saves an operation: std::fma(a, b, c) = a·b + c
// rounded once (IEEE 754), the same on every machine whether the hardware fuses (the fast
// path's AVX2/AVX-512 kernels) or the library computes it (the reference loops, the SSE2
// kernels). Nothing else is fused: the library is built with -ffp-contract=off, so the fusing is
// exactly the one written here, in both paths.
#pragma once

#include "core/model.hpp"
#include "core/pair_law.hpp"

#include <algorithm>
#include <cmath>

namespace mcafrac::ops {

// Every function here is always inlined (MCAFRAC_KERNEL_INLINE, pair_law.hpp): the fast path
// calls them in vector loops, where a call would leave the loop scalar.

/// Rotation angle between two unit vectors from s = sin, c = cos (atan2(s, c)). Per-step pair
/// rotations are tiny (|Δφ| ≲ vΔt/d ≪ 1e-3), so for c > 0 and |s| < 1e-2 (small_angle_ok) the
/// series asin s = s + s³/6 + 3s⁵/40 + 5s⁷/112 is used (s² + c² = 1 to rounding, so
/// asin s = atan2(s, c)); its truncation error 35s⁹/1152 is below 3.1e-18·|s|, under double
/// round-off. Larger angles fall back to atan2. No division.
MCAFRAC_KERNEL_INLINE bool small_angle_ok(double s, double c) {
    return (c > 0.0) & (std::abs(s) < 1e-2); // no short-circuit: branch-free in vector loops
}
MCAFRAC_KERNEL_INLINE double small_angle_series(double s) {
    const double s2 = s * s;
    const double p = std::fma(s2, std::fma(s2, 5.0 / 112.0, 3.0 / 40.0), 1.0 / 6.0);
    return std::fma(s * s2, p, s);
}
MCAFRAC_KERNEL_INLINE double small_angle(double s, double c) {
    return small_angle_ok(s, c) ? small_angle_series(s) : std::atan2(s, c);
}

/// Tentative kinematics of one pair in this step (docs/model.md §4).
struct PairMotion {
    double dr = 0;    ///< Δr = r_new − r (m)
    double dl = 0;    ///< Δl = ½(r + r_new)Δφ − (q_i Δθ_i + q_j Δθ_j) (m)
    double r_new = 0; ///< new centre distance (m)
    double nx = 0;    ///< new unit normal
    double ny = 0;
    bool small = true; ///< Δφ came from the series (small_angle_ok); else the caller needs atan2
};

/// Δl from the axis rotation Δφ and the element rotations.
MCAFRAC_KERNEL_INLINE double pair_slip(double r, double r_new, double dphi, double qi, double dth_i,
                                       double dth_j) {
    const double qj = r - qi;
    return std::fma(0.5 * (r + r_new), dphi, -std::fma(qi, dth_i, qj * dth_j));
}

/// Distance and unit normal of a pair from (dx, dy) = x_j − x_i: the geometry that a step
/// commits (pair_motion_series), so that it can be recomputed bit for bit from the positions.
MCAFRAC_KERNEL_INLINE void pair_axis(double dx, double dy, double& r, double& nx, double& ny) {
    r = std::sqrt(std::fma(dx, dx, dy * dy));
    const double inv = 1.0 / r;
    nx = dx * inv;
    ny = dy * inv;
}

/// sin and cos of the rotation from the unit vector (nx0, ny0) to (nx, ny): n0 × n and n0 · n.
MCAFRAC_KERNEL_INLINE double rotation_sin(double nx0, double ny0, double nx, double ny) {
    return std::fma(nx0, ny, -(ny0 * nx));
}
MCAFRAC_KERNEL_INLINE double rotation_cos(double nx0, double ny0, double nx, double ny) {
    return std::fma(nx0, nx, ny0 * ny);
}

/// (dx, dy) = x_j − x_i now; r, (nx0, ny0), qi the committed geometry; dth_k = θ_k − θ_old,k.
/// Δφ by the series only, without a branch or a call (vector loops): when `small` is false the
/// returned dl is not the model's and the caller recomputes it with pair_motion.
MCAFRAC_KERNEL_INLINE PairMotion pair_motion_series(double dx, double dy, double r, double nx0,
                                                    double ny0, double qi, double dth_i,
                                                    double dth_j) {
    PairMotion m;
    pair_axis(dx, dy, m.r_new, m.nx, m.ny);
    // Rotation of the pair axis from the old normal to the new one.
    const double s = rotation_sin(nx0, ny0, m.nx, m.ny), c = rotation_cos(nx0, ny0, m.nx, m.ny);
    m.small = small_angle_ok(s, c);
    m.dr = m.r_new - r;
    m.dl = pair_slip(r, m.r_new, small_angle_series(s), qi, dth_i, dth_j);
    return m;
}
/// The same with the exact Δφ (atan2 beyond the series' range).
MCAFRAC_KERNEL_INLINE PairMotion pair_motion(double dx, double dy, double r, double nx0, double ny0,
                                             double qi, double dth_i, double dth_j) {
    PairMotion m = pair_motion_series(dx, dy, r, nx0, ny0, qi, dth_i, dth_j);
    if (!m.small) {
        const double s = rotation_sin(nx0, ny0, m.nx, m.ny);
        const double c = rotation_cos(nx0, ny0, m.nx, m.ny);
        m.dl = pair_slip(r, m.r_new, std::atan2(s, c), qi, dth_i, dth_j);
    }
    return m;
}

/// Mean-stress predictor, one face (docs/model.md §5.3): the face counts unless it is unbonded
/// and predicted open, σ* + Δσ⁰ ≥ 0 with Δσ⁰ = Δr/(c_i + c_j).
MCAFRAC_KERNEL_INLINE bool predictor_counts(double dr, double sigma, bool bonded, double inv_c) {
    return bonded | !(sigma + predictor_stress(dr, inv_c) >= 0.0); // no short-circuit: vector loops
}
/// Its term wx = w·X with X = σ − m_old + Δσ⁰, m_old = (c_i λ_i ϑ_i + c_j λ_j ϑ_j)/(c_i + c_j).
/// Element k adds wx·(1/(2G_k)) to its Θ and w to its occupancy for every face that counts.
MCAFRAC_KERNEL_INLINE double predictor_term(double dr, double sigma, double vol_i, double vol_j,
                                            double inv_c, double cl_i, double cl_j, double w) {
    const double s0 = predictor_stress(dr, inv_c);
    const double m_old = std::fma(cl_i, vol_i, cl_j * vol_j) * inv_c;
    return w * (sigma - m_old + s0);
}

/// Mean-stress predictor, one element: ϑ_new = Θ/(1 + f_free λ/(2G)), f_free = max(0, 2 − o)
/// (traction-free missing or open faces); Δϑ = ϑ_new − ϑ, a = λ Δϑ, ϑ ← ϑ_new. The
/// result of the division is not used when the denominator is exactly 1 (x/1 = x anyway).
MCAFRAC_KERNEL_INLINE void predictor_element(double theta_sum, double occupancy,
                                             const LawConstants& l, double& vol, double& dvol,
                                             double& a) {
    const double f_free = std::max(0.0, 2.0 - occupancy);
    const double denom = std::fma(f_free, l.lambda_over_two_g, 1.0);
    const double quotient = theta_sum / denom; // computed always: no branch in vector loops
    const double vol_new = denom == 1.0 ? theta_sum : quotient;
    dvol = vol_new - vol;
    a = l.lambda_eff * dvol;
    vol = vol_new;
}

/// Pair stress update (docs/model.md §5.2, §10) and viscous parts: `bonded` pairs add Δσ, Δτ;
/// unbonded ones follow the contact law on their virtual state (ContactLaw::update, written here
/// with selects instead of branches so that vector loops can use it; same results). visc_scale =
/// 1/(Δt d), so that σ_v = η Δr/(Δt d) and τ_v = η Δl/(Δt d) on active faces. Updates σ, τ, σ_v,
/// τ_v and q_i; every output is written exactly once.
MCAFRAC_KERNEL_INLINE void pair_stress_update(double dr, double dl, double ai, double aj,
                                              const PairConstants& k, double eta, double visc_scale,
                                              double friction, bool bonded, double& sigma,
                                              double& tau, double& sigma_v, double& tau_v,
                                              double& qi) {
    const BondedLaw inc = BondedLaw::evaluate(dr, dl, k.ci, k.cj, k.inv_c, ai, aj);
    const double s = sigma + inc.d_sigma;
    const double t = tau + inc.d_tau;
    // Contact: open (σ* ≥ 0) → τ* = 0; closed → τ* clamped to ±μ|σ*|, as std::clamp does it
    // (min(max(t, −cap), cap)).
    const double cap = friction * -s;
    const double t_low = t < -cap ? -cap : t;
    const double t_closed = cap < t_low ? cap : t_low;
    const bool open = s >= 0.0;
    const bool active = bonded || !open;
    const double eta_scaled = eta * visc_scale; // computed always: no branch in vector loops
    const double visc = active ? eta_scaled : 0.0;
    const double sv = visc * dr;
    sigma = s;
    tau = bonded ? t : (open ? 0.0 : t_closed);
    // A contact never pulls: the viscous part may not turn its compression into tension.
    sigma_v = bonded ? sv : std::min(sv, -s);
    tau_v = visc * dl;
    qi += inc.d_qi;
}

/// True when a face transmits traction: bonded, or unbonded and closed (σ* < 0).
MCAFRAC_KERNEL_INLINE bool face_active(bool bonded, double sigma) {
    return bonded || sigma < 0.0;
}

/// One face's term of the element average stress, w[σ n⊗n + τ sym(n⊗t)] with t = (−n_y, n_x);
/// the same for both elements (n → −n, t → −t).
struct FaceTensor {
    double xx = 0, yy = 0, xy = 0;
};
MCAFRAC_KERNEL_INLINE FaceTensor face_tensor(double sigma, double tau, double nx, double ny,
                                             double w) {
    const double tnn = tau * nx * ny;
    return {w * std::fma(sigma * nx, nx, -tnn), w * std::fma(sigma * ny, ny, tnn),
            w * std::fma(sigma * nx, ny, 0.5 * tau * std::fma(nx, nx, -(ny * ny)))};
}

/// One face's force on element i, F = S[(σ+σ_v)n + (τ+τ_v)t] (element j gets −F), and the
/// tangential force ft = S(τ+τ_v): the torques are q_i ft on i and (r − q_i) ft on j.
struct FaceForce {
    double fx = 0, fy = 0, ft = 0;
};
MCAFRAC_KERNEL_INLINE FaceForce face_force(double sigma, double sigma_v, double tau, double tau_v,
                                           double nx, double ny, double S) {
    const double fn = S * (sigma + sigma_v);
    const double ft = S * (tau + tau_v);
    return {std::fma(fn, nx, -(ft * ny)), std::fma(fn, ny, ft * nx), ft};
}

/// One face's terms in the sums of its two elements, zero when the face transmits no traction
/// (face_active): the tensor term (xx, yy, xy) of face_tensor, the force on i (fx, fy) of
/// face_force (j adds −fx, −fy) and the torques mi = q_i ft on i and mj = (r − q_i) ft on j.
/// q_i and the stresses are those after the step's update, r and n the step's geometry.
struct FaceTerms {
    double xx = 0, yy = 0, xy = 0, fx = 0, fy = 0, mi = 0, mj = 0;
};
MCAFRAC_KERNEL_INLINE FaceTerms face_terms(bool bonded, double sigma, double tau, double sigma_v,
                                           double tau_v, double nx, double ny, double r, double qi,
                                           double w, double S) {
    const bool on = face_active(bonded, sigma);
    const FaceTensor t = face_tensor(sigma, tau, nx, ny, w);
    const FaceForce f = face_force(sigma, sigma_v, tau, tau_v, nx, ny, S);
    return {on ? t.xx : 0.0, on ? t.yy : 0.0,      on ? t.xy : 0.0,           on ? f.fx : 0.0,
            on ? f.fy : 0.0, on ? qi * f.ft : 0.0, on ? (r - qi) * f.ft : 0.0};
}

/// q = σ_eq² of a 3D-completed tensor, ½[(xx−yy)² + (yy−zz)² + (zz−xx)² + 6xy²], the radicand
/// of Stress::von_mises. A positive semi-definite quadratic form, so q(½(A + B)) ≤ ½(q(A) + q(B)).
MCAFRAC_KERNEL_INLINE double von_mises_sq(double xx, double yy, double xy, double zz) {
    const double a = xx - yy, b = yy - zz, c = zz - xx;
    return 0.5 * (a * a + b * b + c * c + 6.0 * xy * xy);
}

/// Half kick of one velocity component: v ← keep·v + h·f·(1/m).
MCAFRAC_KERNEL_INLINE double kick(double v, double f, double inv_m, double h, double keep) {
    return std::fma(h * f, inv_m, keep * v);
}
/// Drift of one coordinate: x ← x + Δt·v.
MCAFRAC_KERNEL_INLINE double drift(double x, double v, double dt) {
    return std::fma(dt, v, x);
}

} // namespace mcafrac::ops

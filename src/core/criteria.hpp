// Fracture criteria as small evaluators behind one narrow interface (docs/mca-model.md §10, §15
// A1/A6). Each criterion is a struct with one static function returning a failure index; the
// dispatcher failure_index() is the single entry point, written once.
//
// Design note (applies to every evaluator here):
//  - Criteria act on ELASTIC stresses only: the element tensors σ̄ (§5.4) and the face stress σ_ij
//    are built from the elastic pair stresses; the viscous (Kelvin–Voigt, §6 / A10) part never
//    enters a criterion.
//  - Stresses are in Pa, tension positive, and the tensor is already 3D-completed by the caller
//    (σzz = ν(σxx+σyy) in plane strain, 0 in plane stress; §5.4 / A4).
//  - Every criterion returns a dimensionless failure index f, homogeneous of degree one in the
//    stress (f(kσ) = k f(σ) for k > 0); the bond breaks when f ≥ 1. Strengths must be > 0 for
//    the criteria that use them (the configuration checks this).
//  - The same evaluator serves the explicit solver loop (once per bonded pair per step) and any
//    single-pair query (output, tests, diagnostics): no criterion formula is written twice.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <string_view>

#include "core/types.hpp"

namespace mcafrac {

/// Which fracture criterion decides bond breaking.
enum class CriterionKind { none, von_mises, drucker_prager, mohr_coulomb, max_normal };

/// The configuration name of a criterion ("none", "von_mises", "drucker_prager",
/// "mohr_coulomb", "max_normal"). Throws std::invalid_argument for a value outside the enum.
inline std::string_view criterion_name(CriterionKind k) {
    switch (k) {
    case CriterionKind::none:
        return "none";
    case CriterionKind::von_mises:
        return "von_mises";
    case CriterionKind::drucker_prager:
        return "drucker_prager";
    case CriterionKind::mohr_coulomb:
        return "mohr_coulomb";
    case CriterionKind::max_normal:
        return "max_normal";
    }
    throw std::invalid_argument("criterion_name: invalid CriterionKind value");
}

/// Inverse of criterion_name. Throws std::invalid_argument for an unknown name.
inline CriterionKind parse_criterion(std::string_view name) {
    for (const auto k :
         {CriterionKind::none, CriterionKind::von_mises, CriterionKind::drucker_prager,
          CriterionKind::mohr_coulomb, CriterionKind::max_normal})
        if (criterion_name(k) == name)
            return k;
    throw std::invalid_argument("unknown fracture criterion \"" + std::string(name) +
                                "\" (expected none, von_mises, drucker_prager, mohr_coulomb or "
                                "max_normal)");
}

/// Parameters of the active criterion (strengths in Pa, already scaled to the element size).
struct CriterionParams {
    CriterionKind kind = CriterionKind::none;
    double tensile_strength = 0.0;     ///< Y for von Mises, σ_t otherwise (Pa)
    double compressive_strength = 0.0; ///< σ_c for Drucker–Prager / Mohr–Coulomb (Pa)
    /// max_normal only: false = face stress σ_ij ≥ σ_t (default), true = σ1 ≥ σ_t.
    bool max_normal_use_principal = false;
};

/// Mesh-dependent threshold factor (paper Eq. 12 with the sign that works, §10 / A1):
/// Y(d) = Y0·(d0/d)^λ, so λ > 0 raises the threshold as the element size d falls. The paper
/// prints (d/d0)^λ with λ ≈ 0.4 > 0; with a constant threshold strength already scales as d^s,
/// so that form would make strength ∝ d^{2s} and worsen the size effect — it cannot be meant.
/// A negative λ reproduces the printed form if it is ever wanted. d, d0 > 0 (m).
inline double size_factor(double d, double d0, double lambda) {
    return std::pow(d0 / d, lambda);
}

/// The parameters with every strength multiplied by `factor` (e.g. size_factor(d, d0, λ)).
inline CriterionParams scaled(CriterionParams p, double factor) {
    p.tensile_strength *= factor;
    p.compressive_strength *= factor;
    return p;
}

/// Pair stress tensor Σ^(ij) = ½(σ̄_i + σ̄_j): arithmetic mean of the two elements'
/// 3D-completed tensors (§10, A6).
inline Stress pair_stress(const Stress& a, const Stress& b) {
    return {0.5 * (a.xx + b.xx), 0.5 * (a.yy + b.yy), 0.5 * (a.xy + b.xy), 0.5 * (a.zz + b.zz)};
}

/// Pair tensor built on the contact face (note A6, alternative): in the pair frame (n, t),
/// σ_nn = σ_ij and σ_nt = τ_ij are the face's own stresses, σ_tt = t·½(σ̄_i + σ̄_j)·t and σ_zz the
/// mean of the elements'. Returned as (xx = nn, yy = tt, xy = nt, zz): every criterion uses only
/// invariants or principal values, so the frame does not matter. (nx, ny) is the unit normal.
inline Stress face_frame_stress(const Stress& a, const Stress& b, double face_sigma,
                                double face_tau, double nx, double ny) {
    const Stress m = pair_stress(a, b);
    const double tx = -ny, ty = nx;
    const double tt = tx * tx * m.xx + 2.0 * tx * ty * m.xy + ty * ty * m.yy;
    return {face_sigma, tt, face_tau, m.zz};
}

/// Principal stresses σ1 ≥ σ2 ≥ σ3 (Pa): the in-plane eigenvalues (σxx+σyy)/2 ± R,
/// R = √(((σxx−σyy)/2)² + σxy²), together with σzz, sorted descending.
inline std::array<double, 3> principal_stresses(const Stress& s) {
    const double c = 0.5 * (s.xx + s.yy);
    const double r = std::hypot(0.5 * (s.xx - s.yy), s.xy);
    std::array<double, 3> p{c + r, c - r, s.zz};
    std::sort(p.begin(), p.end(), [](double a, double b) { return a > b; });
    return p;
}

/// none: f = 0 (never breaks).
struct NoCriterion {
    static double value(const Stress&, double, const CriterionParams&) { return 0.0; }
};

/// von Mises (paper Eq. 5): f = σ_eq/Y,
/// σ_eq = (1/√2)√((σxx−σyy)² + (σyy−σzz)² + (σzz−σxx)² + 6σxy²).
struct VonMises {
    static double value(const Stress& s, double, const CriterionParams& p) {
        return s.von_mises() / p.tensile_strength;
    }
};

/// Drucker–Prager fitted to uniaxial σ_t and σ_c (α = σ_c/σ_t):
/// f = [½(α+1)σ_eq + (3/2)(α−1)σ_m]/σ_c, σ_m = (σxx+σyy+σzz)/3.
struct DruckerPrager {
    static double value(const Stress& s, double, const CriterionParams& p) {
        const double alpha = p.compressive_strength / p.tensile_strength;
        return (0.5 * (alpha + 1.0) * s.von_mises() + 1.5 * (alpha - 1.0) * s.mean()) /
               p.compressive_strength;
    }
};

/// Mohr–Coulomb: f = σ1/σ_t − σ3/σ_c, principal values including σzz.
struct MohrCoulomb {
    static double value(const Stress& s, double, const CriterionParams& p) {
        const auto ps = principal_stresses(s);
        return ps[0] / p.tensile_strength - ps[2] / p.compressive_strength;
    }
};

/// Max normal stress ("detachment"): f = σ_ij/σ_t (face stress, default) or f = σ1/σ_t.
struct MaxNormal {
    static double value(const Stress& s, double face_sigma, const CriterionParams& p) {
        const double sigma = p.max_normal_use_principal ? principal_stresses(s)[0] : face_sigma;
        return sigma / p.tensile_strength;
    }
};

/// Which pairs may break and by which criterion (strengths already scaled to the element size).
struct FractureRule {
    CriterionParams params;
    bool interface_only = false; ///< only pairs joining two bodies may break (fracture.pairs)
    /// false: Σ = ½(σ̄_i + σ̄_j) (pair_stress); true: face_frame_stress (note §10, A6).
    bool face_tensor = false;

    bool enabled() const { return params.kind != CriterionKind::none; }
};

/// Failure index of one bonded pair (break when ≥ 1): the single entry point of the solver loop.
/// `pair_stress` is Σ^(ij) (see pair_stress()), `face_sigma` the elastic normal stress σ_ij on
/// the pair's contact face (Pa, tension +).
inline double failure_index(const Stress& pair_stress, double face_sigma,
                            const CriterionParams& p) {
    switch (p.kind) {
    case CriterionKind::none:
        return NoCriterion::value(pair_stress, face_sigma, p);
    case CriterionKind::von_mises:
        return VonMises::value(pair_stress, face_sigma, p);
    case CriterionKind::drucker_prager:
        return DruckerPrager::value(pair_stress, face_sigma, p);
    case CriterionKind::mohr_coulomb:
        return MohrCoulomb::value(pair_stress, face_sigma, p);
    case CriterionKind::max_normal:
        return MaxNormal::value(pair_stress, face_sigma, p);
    }
    throw std::invalid_argument("failure_index: invalid CriterionKind value");
}

} // namespace mcafrac

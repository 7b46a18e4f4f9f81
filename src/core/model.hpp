// Constants of one discretised model: geometry of the hexagonal cell, per-material constants of
// the law, damping and friction (docs/model.md §2, §6). Parameters only, no loops.
#pragma once

#include "core/material.hpp"

#include <vector>

namespace mcafrac {

/// Per-material constants in the form the pair loops use.
struct LawConstants {
    double c = 0;                 ///< face compliance R/(2G) (m/Pa)
    double two_g = 0;             ///< 2G (Pa)
    double lambda_eff = 0;        ///< in-plane Lamé constant (Pa)
    double zz_factor = 0;         ///< σzz = zz_factor·(σxx+σyy)
    double inv_two_g = 0;         ///< 1/(2G) (1/Pa)
    double lambda_over_two_g = 0; ///< λ_eff/(2G) (−)
};

/// Constants of a pair whose element i has material a and element j material b, in the form the
/// pair loops use. Both step paths take them from Model::pair_constants, so that every division
/// by a constant is done once, the same way, and the loops only multiply.
struct PairConstants {
    double ci = 0, cj = 0; ///< face compliances c_i, c_j (m/Pa)
    double inv_c = 0;      ///< 1/(c_i + c_j) (Pa/m)
    double cl_i = 0;       ///< c_i λ_eff,i: many-body part m_p = (cl_i ϑ_i + cl_j ϑ_j)·inv_c
    double cl_j = 0;       ///< c_j λ_eff,j
};

struct Model {
    Plane plane = Plane::strain;
    double d = 0;               ///< element diameter (m)
    double R = 0;               ///< radius d/2 (m)
    double S = 0;               ///< face length d/√3 (m per m of thickness)
    double V = 0;               ///< cell area (√3/2)d² (m²)
    double w = 0;               ///< S·R/V = 1/3, weight of one face in element averages
    double damping_ratio = 0.1; ///< ζ of the pair Kelvin–Voigt damping
    double friction = 0.3;      ///< Coulomb coefficient μ of unbonded faces
    std::vector<Material> materials;
    std::vector<MaterialConstants> constants;
    std::vector<LawConstants> law;

    /// Builds the model for element size d. Materials are not validated here.
    static Model make(double d, Plane plane, const std::vector<Material>& materials,
                      double damping_ratio, double friction);

    /// Constants of a pair (i of material a, j of material b).
    PairConstants pair_constants(int a, int b) const {
        const LawConstants& la = law[a];
        const LawConstants& lb = law[b];
        return {la.c, lb.c, 1.0 / (la.c + lb.c), la.c * la.lambda_eff, lb.c * lb.lambda_eff};
    }

    /// Critical viscosity of a pair of materials a, b: η_crit = (d/S)·2√(kμ), k = S/(c_a+c_b),
    /// μ the reduced mass (Pa·s). For equal elements √6·d·√(ρG) (shared note §6).
    double critical_viscosity(int a, int b) const;

    /// Stable time step (s): min over materials of
    /// d/(2√2 c_S)·(√(1+12ζ²) − 2√3ζ) (shared note §7). The caller applies a safety factor.
    double critical_time_step() const;
};

} // namespace mcafrac

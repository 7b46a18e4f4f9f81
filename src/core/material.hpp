// Elastic material parameters and the constants the MCA law derives from them
// (docs/model.md §2; shared note §2).
#pragma once

#include <string>

namespace mcafrac {

/// In-plane condition of the 2D model.
enum class Plane { strain, stress };

/// User-facing material parameters (SI units).
struct Material {
    std::string name;
    double youngs_modulus = 0.0; ///< E (Pa), > 0
    double poisson_ratio = 0.0;  ///< ν, in (−1, 0.5)
    double density = 0.0;        ///< ρ (kg/m³), > 0

    bool operator==(const Material&) const = default;
};

/// Constants derived once from a Material for a given plane condition.
struct MaterialConstants {
    double E = 0, nu = 0, rho = 0;
    double G = 0;          ///< shear modulus E/(2(1+ν)) (Pa)
    double K = 0;          ///< 3D bulk modulus E/(3(1−2ν)) (Pa)
    double lambda_eff = 0; ///< in-plane Lamé constant: λ (strain) or Eν/(1−ν²) (stress) (Pa)
    double K_eff = 0;      ///< 3D mean stress per unit in-plane volumetric strain (Pa)
    double D = 0;          ///< many-body coefficient 1 − 2G/(3K) = 3ν/(1+ν) (−)
    double zz_factor = 0;  ///< σzz = zz_factor·(σxx+σyy): ν (strain) or 0 (stress)
    double c_p = 0;        ///< P-wave speed of the 2D continuum (m/s)
    double c_s = 0;        ///< S-wave speed √(G/ρ) (m/s)
};

/// Derives the constants of `m` for plane condition `plane`. Does not validate `m`.
MaterialConstants derive_constants(const Material& m, Plane plane);

} // namespace mcafrac

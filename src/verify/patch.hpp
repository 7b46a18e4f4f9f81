// Measurement helpers of the verification cases: static relaxation, interior averages, affine
// displacement fit and the inversion of the 2D Hooke law (shared note §14, "Patch-test set-ups").
#pragma once

#include "core/material.hpp"
#include "core/simulation.hpp"

#include <vector>

namespace mcafrac::verify {

/// Result of a static relaxation.
struct Relaxation {
    long steps = 0;
    double residual = 0; ///< final residual force / force_scale
    bool converged = false;
};

/// Runs damped dynamics (absolute-velocity damping `damping`, 1/s) until the largest free
/// force or torque/R falls below tol·force_scale, or max_steps. Used only for static set-ups.
Relaxation relax(Simulation& sim, double damping, double tol, double force_scale, long max_steps);

/// Elements whose reference centre lies in the central box [lo, hi] (fractions of the bounding
/// box of `members`, e.g. 0.25 and 0.75).
std::vector<int> central_region(const Simulation& sim, const std::vector<int>& members, double lo,
                                double hi);
/// The same with separate x and y fraction ranges.
std::vector<int> box_region(const Simulation& sim, const std::vector<int>& members, double x_lo,
                            double x_hi, double y_lo, double y_hi);

/// Mean element stress over `region` (Pa).
Stress mean_stress(const Simulation& sim, const std::vector<int>& region);

/// Least-squares affine fit u = u0 + ε·X of the displacements of `region`: returns the
/// symmetric part (xx, yy, xy) as a Stress-shaped triple (zz unused).
Stress fitted_strain(const Simulation& sim, const std::vector<int>& region);

/// Elastic constants from measured mean in-plane stress and strain, inverting the isotropic 2D
/// Hooke law σ = λ_eff tr(ε) I + 2Gε (two normal equations, least squares with the shear one
/// when `use_shear`), converted to 3D E and ν for the given plane condition.
struct Moduli {
    double E = 0, nu = 0, G = 0;
};
Moduli invert_hooke(const Stress& s, const Stress& e, Plane plane);

} // namespace mcafrac::verify

#include "core/material.hpp"

#include <cmath>

namespace mcafrac {

MaterialConstants derive_constants(const Material& m, Plane plane) {
    MaterialConstants c;
    c.E = m.youngs_modulus;
    c.nu = m.poisson_ratio;
    c.rho = m.density;
    c.G = c.E / (2.0 * (1.0 + c.nu));
    c.K = c.E / (3.0 * (1.0 - 2.0 * c.nu));
    c.D = 3.0 * c.nu / (1.0 + c.nu);
    if (plane == Plane::strain) {
        c.lambda_eff = c.E * c.nu / ((1.0 + c.nu) * (1.0 - 2.0 * c.nu));
        c.K_eff = c.K;
        c.zz_factor = c.nu;
        c.c_p = std::sqrt((c.lambda_eff + 2.0 * c.G) / c.rho);
    } else {
        c.lambda_eff = c.E * c.nu / (1.0 - c.nu * c.nu);
        c.K_eff = c.E / (3.0 * (1.0 - c.nu));
        c.zz_factor = 0.0;
        c.c_p = std::sqrt(c.E / (c.rho * (1.0 - c.nu * c.nu)));
    }
    c.c_s = std::sqrt(c.G / c.rho);
    return c;
}

} // namespace mcafrac

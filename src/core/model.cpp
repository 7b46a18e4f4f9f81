#include "core/model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mcafrac {

Model Model::make(double d, Plane plane, const std::vector<Material>& materials,
                  double damping_ratio, double friction) {
    Model m;
    m.plane = plane;
    m.d = d;
    m.R = 0.5 * d;
    m.S = d / std::sqrt(3.0);
    m.V = 0.5 * std::sqrt(3.0) * d * d;
    m.w = m.S * m.R / m.V;
    m.damping_ratio = damping_ratio;
    m.friction = friction;
    m.materials = materials;
    for (const auto& mat : materials) {
        const MaterialConstants c = derive_constants(mat, plane);
        m.constants.push_back(c);
        const double two_g = 2.0 * c.G;
        m.law.push_back(
            {m.R / two_g, two_g, c.lambda_eff, c.zz_factor, 1.0 / two_g, c.lambda_eff / two_g});
    }
    return m;
}

double Model::critical_viscosity(int a, int b) const {
    const double k = S / (law[a].c + law[b].c);
    const double ma = constants[a].rho * V, mb = constants[b].rho * V;
    const double mu = ma * mb / (ma + mb);
    return (d / S) * 2.0 * std::sqrt(k * mu);
}

double Model::critical_time_step() const {
    const double z = damping_ratio;
    const double factor = std::sqrt(1.0 + 12.0 * z * z) - 2.0 * std::sqrt(3.0) * z;
    double dt = std::numeric_limits<double>::infinity();
    for (const auto& c : constants)
        dt = std::min(dt, d / (2.0 * std::sqrt(2.0) * c.c_s) * factor);
    return dt;
}

} // namespace mcafrac

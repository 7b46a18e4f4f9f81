#include "verify/patch.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace mcafrac::verify {

namespace {

double residual_with_torque(const Simulation& sim) {
    const auto& el = sim.el;
    const double inv_r = 2.0 / sim.model().d;
    double worst = sim.residual_force();
    for (std::size_t e = 0; e < el.n; ++e)
        if (!(el.prescribed[e] & dof_theta))
            worst = std::max(worst, std::abs(el.torque[e]) * inv_r);
    return worst;
}

} // namespace

Relaxation relax(Simulation& sim, double damping, double tol, double force_scale, long max_steps) {
    Relaxation out;
    const double saved = sim.mass_damping;
    sim.mass_damping = damping;
    for (out.steps = 0; out.steps < max_steps; ++out.steps) {
        if (out.steps % 50 == 0) {
            out.residual = residual_with_torque(sim) / force_scale;
            if (out.residual < tol) {
                out.converged = true;
                break;
            }
        }
        sim.step();
    }
    out.residual = residual_with_torque(sim) / force_scale;
    out.converged = out.residual < tol;
    sim.mass_damping = saved;
    return out;
}

std::vector<int> central_region(const Simulation& sim, const std::vector<int>& members, double lo,
                                double hi) {
    return box_region(sim, members, lo, hi, lo, hi);
}

std::vector<int> box_region(const Simulation& sim, const std::vector<int>& members, double x_lo,
                            double x_hi, double y_lo, double y_hi) {
    double x0 = std::numeric_limits<double>::max(), x1 = -x0, y0 = x0, y1 = -x0;
    for (int e : members) {
        x0 = std::min(x0, sim.el.x_ref[e]);
        x1 = std::max(x1, sim.el.x_ref[e]);
        y0 = std::min(y0, sim.el.y_ref[e]);
        y1 = std::max(y1, sim.el.y_ref[e]);
    }
    std::vector<int> out;
    for (int e : members) {
        const double fx = (sim.el.x_ref[e] - x0) / (x1 - x0);
        const double fy = (sim.el.y_ref[e] - y0) / (y1 - y0);
        if (fx >= x_lo && fx <= x_hi && fy >= y_lo && fy <= y_hi)
            out.push_back(e);
    }
    return out;
}

Stress mean_stress(const Simulation& sim, const std::vector<int>& region) {
    Stress s;
    for (int e : region) {
        s.xx += sim.el.sxx[e];
        s.yy += sim.el.syy[e];
        s.xy += sim.el.sxy[e];
        s.zz += sim.el.szz[e];
    }
    const double n = static_cast<double>(region.size());
    s.xx /= n;
    s.yy /= n;
    s.xy /= n;
    s.zz /= n;
    return s;
}

Stress fitted_strain(const Simulation& sim, const std::vector<int>& region) {
    // Least squares for u = a + b X + c Y (each component), centred coordinates.
    double mx = 0, my = 0;
    for (int e : region) {
        mx += sim.el.x_ref[e];
        my += sim.el.y_ref[e];
    }
    mx /= region.size();
    my /= region.size();
    double sxx = 0, sxy = 0, syy = 0;
    std::array<double, 2> bx{}, by{};
    for (int e : region) {
        const double X = sim.el.x_ref[e] - mx, Y = sim.el.y_ref[e] - my;
        const double ux = sim.el.x[e] - sim.el.x_ref[e], uy = sim.el.y[e] - sim.el.y_ref[e];
        sxx += X * X;
        sxy += X * Y;
        syy += Y * Y;
        bx[0] += X * ux;
        bx[1] += Y * ux;
        by[0] += X * uy;
        by[1] += Y * uy;
    }
    const double det = sxx * syy - sxy * sxy;
    auto solve = [&](const std::array<double, 2>& b) {
        return std::array<double, 2>{(syy * b[0] - sxy * b[1]) / det,
                                     (sxx * b[1] - sxy * b[0]) / det};
    };
    const auto gx = solve(bx); // dux/dX, dux/dY
    const auto gy = solve(by); // duy/dX, duy/dY
    Stress e;
    e.xx = gx[0];
    e.yy = gy[1];
    e.xy = 0.5 * (gx[1] + gy[0]);
    return e;
}

Moduli invert_hooke(const Stress& s, const Stress& e, Plane plane) {
    // σxx = λ tr ε + 2G εxx, σyy = λ tr ε + 2G εyy: linear in (λ, G).
    const double tr = e.xx + e.yy;
    const double a11 = tr, a12 = 2.0 * e.xx, a21 = tr, a22 = 2.0 * e.yy;
    const double det = a11 * a22 - a12 * a21;
    if (std::abs(det) < 1e-30)
        throw std::runtime_error("invert_hooke: singular strain state");
    const double lam = (s.xx * a22 - a12 * s.yy) / det;
    const double G = (a11 * s.yy - a21 * s.xx) / det;
    Moduli m;
    m.G = G;
    m.nu = plane == Plane::strain ? lam / (2.0 * (lam + G)) : lam / (lam + 2.0 * G);
    m.E = 2.0 * G * (1.0 + m.nu);
    return m;
}

} // namespace mcafrac::verify

#include "core/phases.hpp"

#include "core/pair_law.hpp"

#include <algorithm>
#include <cmath>

namespace mcafrac {

namespace {

/// atan2(s, c) for the angle between two unit vectors, s = sin, c = cos. Per-step pair rotations
/// are tiny (|Δφ| ≲ v Δt / d ≪ 1e-3), so the odd series atan z = z − z³/3 + z⁵/5 − z⁷/7 of
/// z = s/c is used for |z| < 1e-2, where its truncation error z⁹/9 < 1.2e-19 is below double
/// round-off; larger angles fall back to atan2.
inline double small_angle(double s, double c) {
    if (c > 0.0 && std::abs(s) < 1e-2 * c) {
        const double z = s / c, z2 = z * z;
        return z * (1.0 - z2 * (1.0 / 3.0 - z2 * (1.0 / 5.0 - z2 * (1.0 / 7.0))));
    }
    return std::atan2(s, c);
}

} // namespace

void half_kick(ElementStore& el, double dt, double mass_damping) {
    const double h = 0.5 * dt;
    const double keep = mass_damping > 0 ? std::exp(-mass_damping * h) : 1.0;
    for (std::size_t e = 0; e < el.n; ++e) {
        const double im = 1.0 / el.mass[e], ij = 1.0 / el.inertia[e];
        el.vx[e] = keep * el.vx[e] + h * el.fx[e] * im;
        el.vy[e] = keep * el.vy[e] + h * el.fy[e] * im;
        el.omega[e] = keep * el.omega[e] + h * el.torque[e] * ij;
    }
}

void drift(ElementStore& el, double dt) {
    for (std::size_t e = 0; e < el.n; ++e) {
        el.x[e] += dt * el.vx[e];
        el.y[e] += dt * el.vy[e];
        el.theta[e] += dt * el.omega[e];
    }
}

void pair_kinematics(const Box& box, const ElementStore& el, PairStore& pr) {
    for (std::size_t p = 0; p < pr.m; ++p) {
        const int i = pr.i[p], j = pr.j[p];
        const Vec2 dx = box.delta({el.x[i], el.y[i]}, {el.x[j], el.y[j]});
        const double r_new = norm(dx);
        const double nx = dx.x / r_new, ny = dx.y / r_new;
        const double r = pr.r[p];
        // Rotation of the pair axis from the old normal n to the new one.
        const double dphi =
            small_angle(pr.nx[p] * ny - pr.ny[p] * nx, pr.nx[p] * nx + pr.ny[p] * ny);
        const double qi = pr.qi[p], qj = r - qi;
        const double dth_i = el.theta[i] - el.theta_old[i];
        const double dth_j = el.theta[j] - el.theta_old[j];
        pr.dr[p] = r_new - r;
        pr.dl[p] = 0.5 * (r + r_new) * dphi - (qi * dth_i + qj * dth_j);
        pr.r_new[p] = r_new;
        pr.nx_new[p] = nx;
        pr.ny_new[p] = ny;
    }
}

void mean_stress_predictor(const Model& model, ElementStore& el, const PairStore& pr) {
    // Total form of MS-PRED (docs/model.md §5.3): the element's in-plane volumetric strain is
    // rebuilt every step from the active faces' elastic strain measure X = σ − m + Δσ⁰, where m
    // is the face's many-body part from the previous ϑ, so ϑ is a function of the current state
    // (no path dependence when faces open or close). For a fixed set of faces this equals the
    // note's incremental Δϑ = Σ w Δσ⁰/(2G) exactly.
    std::fill(el.dvol.begin(), el.dvol.end(), 0.0); // accumulates the new ϑ first
    std::fill(el.occupancy.begin(), el.occupancy.end(), 0.0);
    const double w = model.w;
    for (std::size_t p = 0; p < pr.m; ++p) {
        const int i = pr.i[p], j = pr.j[p];
        const LawConstants& li = model.law[el.material[i]];
        const LawConstants& lj = model.law[el.material[j]];
        const double s0 = predictor_stress(pr.dr[p], li.c, lj.c);
        // An unbonded face counts while its predicted virtual stress is compressive.
        if (!pr.bonded[p] && pr.sigma[p] + s0 >= 0.0)
            continue;
        const double m_old =
            (li.c * li.lambda_eff * el.vol[i] + lj.c * lj.lambda_eff * el.vol[j]) / (li.c + lj.c);
        const double x = pr.sigma[p] - m_old + s0;
        el.dvol[i] += w * x / li.two_g;
        el.dvol[j] += w * x / lj.two_g;
        el.occupancy[i] += w;
        el.occupancy[j] += w;
    }
    for (std::size_t e = 0; e < el.n; ++e) {
        const LawConstants& l = model.law[el.material[e]];
        // Missing or open faces are traction-free: 2G ε_miss + λ ϑ = 0.
        const double f_free = std::max(0.0, 2.0 - el.occupancy[e]);
        const double vol_new = el.dvol[e] / (1.0 + l.lambda_eff * f_free / l.two_g);
        el.dvol[e] = vol_new - el.vol[e];
        el.a[e] = l.lambda_eff * el.dvol[e];
        el.vol[e] = vol_new;
    }
}

void pair_update(const Model& model, double dt, ElementStore& el, PairStore& pr) {
    const double inv_dt = 1.0 / dt;
    for (std::size_t p = 0; p < pr.m; ++p) {
        const int i = pr.i[p], j = pr.j[p];
        const LawConstants& li = model.law[el.material[i]];
        const LawConstants& lj = model.law[el.material[j]];
        const BondedLaw inc = BondedLaw::evaluate(pr.dr[p], pr.dl[p], li.c, lj.c, el.a[i], el.a[j]);
        bool active = true;
        if (pr.bonded[p]) {
            pr.sigma[p] += inc.d_sigma;
            pr.tau[p] += inc.d_tau;
        } else {
            active =
                ContactLaw::update(pr.sigma[p], pr.tau[p], inc.d_sigma, inc.d_tau, model.friction);
        }
        const double visc = active ? pr.eta[p] * inv_dt / model.d : 0.0;
        pr.sigma_v[p] = visc * pr.dr[p];
        pr.tau_v[p] = visc * pr.dl[p];
        // A contact never pulls: the viscous part may not turn its compression into tension.
        if (!pr.bonded[p])
            pr.sigma_v[p] = std::min(pr.sigma_v[p], -pr.sigma[p]);
        pr.qi[p] += inc.d_qi;
        pr.r[p] = pr.r_new[p];
        pr.nx[p] = pr.nx_new[p];
        pr.ny[p] = pr.ny_new[p];
    }
    std::copy(el.theta.begin(), el.theta.end(), el.theta_old.begin());
}

void element_tensors(const Model& model, ElementStore& el, const PairStore& pr) {
    std::fill(el.sxx.begin(), el.sxx.end(), 0.0);
    std::fill(el.syy.begin(), el.syy.end(), 0.0);
    std::fill(el.sxy.begin(), el.sxy.end(), 0.0);
    const double w = model.w;
    for (std::size_t p = 0; p < pr.m; ++p) {
        if (!pr.active(p))
            continue;
        const double nx = pr.nx[p], ny = pr.ny[p], s = pr.sigma[p], t = pr.tau[p];
        // w [σ n⊗n + τ sym(n⊗t)], t = (−n_y, n_x); the same for both elements (n → −n, t → −t).
        const double xx = w * (s * nx * nx - t * nx * ny);
        const double yy = w * (s * ny * ny + t * nx * ny);
        const double xy = w * (s * nx * ny + 0.5 * t * (nx * nx - ny * ny));
        for (const int e : {pr.i[p], pr.j[p]}) {
            el.sxx[e] += xx;
            el.syy[e] += yy;
            el.sxy[e] += xy;
        }
    }
    for (std::size_t e = 0; e < el.n; ++e)
        el.szz[e] = model.law[el.material[e]].zz_factor * (el.sxx[e] + el.syy[e]);
}

void evaluate_criteria(const FractureRule& rule, const ElementStore& el, const PairStore& pr,
                       std::vector<BreakEvent>& out) {
    if (!rule.enabled())
        return;
    for (std::size_t p = 0; p < pr.m; ++p) {
        if (!pr.bonded[p] || (rule.interface_only && !pr.interface[p]))
            continue;
        const int i = pr.i[p], j = pr.j[p];
        const Stress si{el.sxx[i], el.syy[i], el.sxy[i], el.szz[i]};
        const Stress sj{el.sxx[j], el.syy[j], el.sxy[j], el.szz[j]};
        const Stress t = rule.face_tensor
                             ? face_frame_stress(si, sj, pr.sigma[p], pr.tau[p], pr.nx[p], pr.ny[p])
                             : pair_stress(si, sj);
        const double f = failure_index(t, pr.sigma[p], rule.params);
        if (f >= 1.0)
            out.push_back({static_cast<int>(p), f});
    }
}

void break_pairs(const std::vector<BreakEvent>& events, PairStore& pr) {
    for (const BreakEvent& b : events)
        pr.bonded[b.pair] = 0; // σ, τ stay: they are now the virtual state σ*, τ*
}

void pair_forces(const Model& model, ElementStore& el, const PairStore& pr) {
    std::fill(el.fx.begin(), el.fx.end(), 0.0);
    std::fill(el.fy.begin(), el.fy.end(), 0.0);
    std::fill(el.torque.begin(), el.torque.end(), 0.0);
    const double S = model.S;
    for (std::size_t p = 0; p < pr.m; ++p) {
        if (!pr.active(p))
            continue;
        const int i = pr.i[p], j = pr.j[p];
        const double fn = S * (pr.sigma[p] + pr.sigma_v[p]);
        const double ft = S * (pr.tau[p] + pr.tau_v[p]);
        const double nx = pr.nx[p], ny = pr.ny[p];
        const double fx = fn * nx - ft * ny, fy = fn * ny + ft * nx;
        el.fx[i] += fx;
        el.fy[i] += fy;
        el.fx[j] -= fx;
        el.fy[j] -= fy;
        el.torque[i] += pr.qi[p] * ft;
        el.torque[j] += (pr.r[p] - pr.qi[p]) * ft;
    }
}

} // namespace mcafrac

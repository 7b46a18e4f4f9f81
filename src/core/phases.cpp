#include "core/phases.hpp"

#include "core/step_ops.hpp"

#include <algorithm>
#include <cmath>

namespace mcafrac {

void half_kick(ElementStore& el, double dt, double mass_damping) {
    const double h = 0.5 * dt;
    const double keep = mass_damping > 0 ? std::exp(-mass_damping * h) : 1.0;
    for (std::size_t e = 0; e < el.n; ++e) {
        const double im = 1.0 / el.mass[e], ij = 1.0 / el.inertia[e];
        el.vx[e] = ops::kick(el.vx[e], el.fx[e], im, h, keep);
        el.vy[e] = ops::kick(el.vy[e], el.fy[e], im, h, keep);
        el.omega[e] = ops::kick(el.omega[e], el.torque[e], ij, h, keep);
    }
}

void drift(ElementStore& el, double dt) {
    for (std::size_t e = 0; e < el.n; ++e) {
        el.x[e] = ops::drift(el.x[e], el.vx[e], dt);
        el.y[e] = ops::drift(el.y[e], el.vy[e], dt);
        el.theta[e] = ops::drift(el.theta[e], el.omega[e], dt);
    }
}

void pair_kinematics(const Box& box, const ElementStore& el, PairStore& pr) {
    // The work arrays are released while a Simulation runs the fast path.
    for (auto* v : {&pr.r_new, &pr.nx_new, &pr.ny_new})
        if (v->size() != pr.m)
            v->resize(pr.m, 0.0);
    for (std::size_t p = 0; p < pr.m; ++p) {
        const int i = pr.i[p], j = pr.j[p];
        const Vec2 dx = box.delta({el.x[i], el.y[i]}, {el.x[j], el.y[j]});
        const ops::PairMotion m =
            ops::pair_motion(dx.x, dx.y, pr.r[p], pr.nx[p], pr.ny[p], pr.qi[p],
                             el.theta[i] - el.theta_old[i], el.theta[j] - el.theta_old[j]);
        pr.dr[p] = m.dr;
        pr.dl[p] = m.dl;
        pr.r_new[p] = m.r_new;
        pr.nx_new[p] = m.nx;
        pr.ny_new[p] = m.ny;
    }
}

void mean_stress_predictor(const Model& model, ElementStore& el, const PairStore& pr) {
    // Total form of MS-PRED (docs/model.md §5.3): the element's in-plane volumetric strain is
    // rebuilt every step from the active faces' elastic strain measure X = σ − m + Δσ⁰, where m
    // is the face's many-body part from the previous ϑ, so ϑ is a function of the current state
    // (no path dependence when faces open or close). For a fixed set of faces this equals the
    // note's incremental Δϑ = Σ w Δσ⁰/(2G) exactly.
    std::fill(el.dvol.begin(), el.dvol.end(), 0.0); // accumulates the new ϑ (Θ) first
    std::fill(el.occupancy.begin(), el.occupancy.end(), 0.0);
    const double w = model.w;
    for (std::size_t p = 0; p < pr.m; ++p) {
        const int i = pr.i[p], j = pr.j[p];
        const PairConstants k = model.pair_constants(el.material[i], el.material[j]);
        // An unbonded face counts while its predicted virtual stress is compressive.
        if (!ops::predictor_counts(pr.dr[p], pr.sigma[p], pr.bonded[p] != 0, k.inv_c))
            continue;
        const double wx = ops::predictor_term(pr.dr[p], pr.sigma[p], el.vol[i], el.vol[j], k.inv_c,
                                              k.cl_i, k.cl_j, w);
        el.dvol[i] += wx * model.law[el.material[i]].inv_two_g;
        el.dvol[j] += wx * model.law[el.material[j]].inv_two_g;
        el.occupancy[i] += w;
        el.occupancy[j] += w;
    }
    for (std::size_t e = 0; e < el.n; ++e) {
        // Missing or open faces are traction-free: 2G ε_miss + λ ϑ = 0.
        const double theta_sum = el.dvol[e];
        ops::predictor_element(theta_sum, el.occupancy[e], model.law[el.material[e]], el.vol[e],
                               el.dvol[e], el.a[e]);
    }
}

void pair_update(const Model& model, double dt, ElementStore& el, PairStore& pr) {
    const double visc_scale = 1.0 / (dt * model.d);
    for (std::size_t p = 0; p < pr.m; ++p) {
        const int i = pr.i[p], j = pr.j[p];
        const PairConstants k = model.pair_constants(el.material[i], el.material[j]);
        ops::pair_stress_update(pr.dr[p], pr.dl[p], el.a[i], el.a[j], k, pr.eta[p], visc_scale,
                                model.friction, pr.bonded[p] != 0, pr.sigma[p], pr.tau[p],
                                pr.sigma_v[p], pr.tau_v[p], pr.qi[p]);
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
    for (std::size_t p = 0; p < pr.m; ++p) {
        if (!pr.active(p))
            continue;
        const ops::FaceTensor t =
            ops::face_tensor(pr.sigma[p], pr.tau[p], pr.nx[p], pr.ny[p], model.w);
        for (const int e : {pr.i[p], pr.j[p]}) {
            el.sxx[e] += t.xx;
            el.syy[e] += t.yy;
            el.sxy[e] += t.xy;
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
    for (std::size_t p = 0; p < pr.m; ++p) {
        if (!pr.active(p))
            continue;
        const int i = pr.i[p], j = pr.j[p];
        const ops::FaceForce f = ops::face_force(pr.sigma[p], pr.sigma_v[p], pr.tau[p], pr.tau_v[p],
                                                 pr.nx[p], pr.ny[p], model.S);
        el.fx[i] += f.fx;
        el.fy[i] += f.fy;
        el.fx[j] -= f.fx;
        el.fy[j] -= f.fy;
        el.torque[i] += pr.qi[p] * f.ft;
        el.torque[j] += (pr.r[p] - pr.qi[p]) * f.ft;
    }
}

} // namespace mcafrac

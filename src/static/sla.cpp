#include "static/sla.hpp"

#include <algorithm>
#include <cmath>

namespace mcafrac::qs {

Sla::Sla(const Simulation& sim, SlaOptions opt)
    : opt_(std::move(opt)), model_(sim), free_(model_), solver_(opt_.solver) {
    interface_ = sim.pr.interface;
    // Regularisation relative to the stiffness of a bond between two elements of material 0.
    const Model& md = model_.model();
    const PairConstants k0 = md.pair_constants(0, 0);
    reg_ = opt_.regularization * md.S * k0.inv_c;
    refactorize();
}

void Sla::refactorize() {
    solver_.factorize(assemble(model_, free_, reg_));
    modified_since_factor_ = 0;
}

void Sla::change_face(std::size_t p, Face f, bool unbond) {
    // Only the pair's own springs and the many-body terms of its two elements depend on its state.
    std::vector<RankOne> old_terms, new_terms;
    auto collect = [&](std::vector<RankOne>& out) {
        RankOne t[2];
        for (int k = 0, n = model_.pair_terms(p, t); k < n; ++k)
            out.push_back(t[k]);
        for (const int e : {model_.pair_i(p), model_.pair_j(p)})
            for (int k = 0, n = model_.element_terms(e, t); k < n; ++k)
                out.push_back(t[k]);
    };
    collect(old_terms);
    if (unbond)
        model_.unbond(p, f);
    else
        model_.set_face(p, f);
    collect(new_terms);
    if (modified_since_factor_ + long(old_terms.size() + new_terms.size()) > opt_.refactor_every) {
        refactorize();
        return;
    }
    solver_.modify(new_terms, old_terms, free_);
    modified_since_factor_ += long(old_terms.size() + new_terms.size());
}

void Sla::linear_solve() {
    const std::size_t ndof = model_.dofs();
    std::vector<double> u(ndof, 0.0), ku;
    const int comp = static_cast<int>(opt_.driven);
    for (const int e : opt_.driven_elements)
        u[3 * e + comp] = 1.0;
    model_.apply(u, ku);
    const std::int64_t nf = free_.size();
    std::vector<double> b(nf), x, r(nf), dx;
    for (std::int64_t k = 0; k < nf; ++k)
        b[k] = -ku[free_.global[k]];
    double bnorm = 0;
    for (const double v : b)
        bnorm = std::max(bnorm, std::abs(v));
    solver_.solve(b, x);
    // Iterative refinement against the assembled-free operator (the factor carries the
    // round-off of its updates).
    for (int it = 0; it < 4; ++it) {
        for (std::int64_t k = 0; k < nf; ++k)
            u[free_.global[k]] = x[k];
        model_.apply(u, ku);
        double rnorm = 0;
        for (std::int64_t k = 0; k < nf; ++k) {
            r[k] = -ku[free_.global[k]] - regularization(model_, free_, k, reg_) * x[k];
            rnorm = std::max(rnorm, std::abs(r[k]));
        }
        if (rnorm <= 1e-12 * bnorm)
            break;
        solver_.solve(r, dx);
        for (std::int64_t k = 0; k < nf; ++k)
            x[k] += dx[k];
    }
    for (std::int64_t k = 0; k < nf; ++k)
        u[free_.global[k]] = x[k];
    u_ = std::move(u);
    model_.evaluate(u_, state_);
    model_.element_tensors(state_, tensors_);
    model_.apply(u_, ku);
    force_ = support_ = 0;
    for (const int e : opt_.driven_elements)
        force_ += ku[3 * e + comp];
    for (const int e : opt_.support_elements)
        support_ -= ku[3 * e + comp];
}

int Sla::solve() {
    int it = 0;
    active_set_converged_ = false;
    while (it < opt_.max_active_set_iterations) {
        ++it;
        linear_solve();
        // Contact active set (docs/quasi_static.md §3.2): a face is closed while its law stress
        // is compressive; a closed face sticks while |τ| ≤ μ|σ|, else it slides frictionless.
        std::vector<std::pair<std::size_t, Face>> changes;
        for (std::size_t p = 0; p < model_.pairs(); ++p) {
            if (model_.bonded(p))
                continue;
            const double s = state_.sigma[p], t = state_.tau[p];
            const Face cur = model_.face(p);
            Face want = cur;
            if (!(s < 0.0))
                want = Face::open;
            else
                want = std::abs(t) <= opt_.friction * -s ? Face::stick : Face::slip;
            if (want != cur)
                changes.push_back({p, want});
        }
        if (changes.empty()) {
            active_set_converged_ = true;
            break;
        }
        for (const auto& [p, f] : changes)
            change_face(p, f, false);
        contact_changes_ += long(changes.size());
    }
    return it;
}

double Sla::failure_index(std::size_t p) const {
    return model_.failure_index(state_, tensors_, p, opt_.rule);
}

double Sla::critical(std::vector<std::size_t>& pairs) const {
    pairs.clear();
    if (!opt_.rule.enabled())
        return 0.0;
    std::vector<double> f(model_.pairs(), 0.0);
    double fmax = 0.0;
    for (std::size_t p = 0; p < model_.pairs(); ++p) {
        if (!model_.bonded(p) || (opt_.rule.interface_only && !interface_[p]))
            continue;
        f[p] = failure_index(p);
        fmax = std::max(fmax, f[p]);
    }
    if (!(fmax > 0.0))
        return 0.0;
    for (std::size_t p = 0; p < model_.pairs(); ++p)
        if (f[p] >= fmax * (1.0 - opt_.tie))
            pairs.push_back(p);
    return fmax;
}

void Sla::break_pairs(const std::vector<std::size_t>& pairs) {
    for (const std::size_t p : pairs) {
        // A bond that breaks in compression stays closed (the explicit law's σ* = σ < 0).
        const double s = state_.sigma[p], t = state_.tau[p];
        const Face f = !(s < 0.0) ? Face::open
                                  : (std::abs(t) <= opt_.friction * -s ? Face::stick : Face::slip);
        change_face(p, f, true);
    }
}

bool Sla::interface_open() const {
    bool any = false;
    for (std::size_t p = 0; p < model_.pairs(); ++p) {
        if (!interface_[p])
            continue;
        any = true;
        if (model_.bonded(p) || model_.face(p) != Face::open)
            return false;
    }
    return any;
}

} // namespace mcafrac::qs

namespace mcafrac::qs {

void write_state(const Sla& sla, double lambda, Simulation& sim) {
    const StaticModel& m = sla.model();
    const auto& u = sla.displacement();
    const LinearState& s = sla.state();
    const auto& t = sla.tensors();
    ElementStore& el = sim.el;
    for (std::size_t e = 0; e < el.n; ++e) {
        el.x[e] = el.x_ref[e] + lambda * u[3 * e];
        el.y[e] = el.y_ref[e] + lambda * u[3 * e + 1];
        el.theta[e] = el.theta_old[e] = lambda * u[3 * e + 2];
        el.vx[e] = el.vy[e] = el.omega[e] = 0.0;
        el.vol[e] = lambda * s.vol[e];
        el.sxx[e] = lambda * t[e].xx;
        el.syy[e] = lambda * t[e].yy;
        el.sxy[e] = lambda * t[e].xy;
        el.szz[e] = lambda * t[e].zz;
    }
    PairStore& pr = sim.pr;
    for (std::size_t p = 0; p < pr.m; ++p) {
        pr.bonded[p] = m.bonded(p);
        const bool open = m.face(p) == Face::open;
        pr.sigma[p] = lambda * (open ? std::max(s.sigma[p], 0.0) : s.sigma_t[p]);
        pr.tau[p] = lambda * s.tau_t[p];
        pr.sigma_v[p] = pr.tau_v[p] = 0.0;
    }
}

} // namespace mcafrac::qs

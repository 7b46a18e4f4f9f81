#include "static/sla.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <tuple>

namespace mcafrac::qs {

Sla::Sla(const Simulation& sim, SlaOptions opt)
    : opt_(std::move(opt)), model_(sim), free_(model_), solver_(opt_.solver) {
    interface_ = sim.pr.interface;
    // Regularisation relative to the stiffness of a bond between two elements of material 0.
    const Model& md = model_.model();
    const PairConstants k0 = md.pair_constants(0, 0);
    reg_ = opt_.regularization * md.S * k0.inv_c;
    if (opt_.zone.empty())
        refactorize();
    else
        setup_zone();
}

void Sla::set_zone(std::vector<std::uint8_t> zone) {
    cond_.reset(); // its factor first: the new one may be large
    solver_.reset();
    opt_.zone = std::move(zone);
    if (opt_.zone.empty()) {
        variable_.clear();
        zone_count_ = 0;
        refactorize();
    } else {
        setup_zone();
    }
}

std::vector<double> Sla::driven_unit() const {
    std::vector<double> u(model_.dofs(), 0.0);
    const int comp = static_cast<int>(opt_.driven);
    for (const int e : opt_.driven_elements)
        u[3 * e + comp] = 1.0;
    return u;
}

void Sla::setup_zone() {
    const std::size_t n = model_.elements(), m = model_.pairs();
    std::vector<std::uint8_t> zone = opt_.zone;
    zone.resize(n, 0);
    for (const int e : opt_.driven_elements) // the reaction is evaluated on the zone
        zone[e] = 1;
    zone_count_ = std::size_t(std::count(zone.begin(), zone.end(), 1));
    variable_.assign(m, 0);
    for (std::size_t p = 0; p < m; ++p)
        variable_[p] = zone[model_.pair_i(p)] && zone[model_.pair_j(p)];
    // T = the zone and two rings: the variable terms (pairs of the zone, many-body terms of
    // their elements) live on the zone and one ring, and the state of the zone (its element
    // tensors) depends on the displacements up to the second ring.
    std::vector<std::uint8_t> t_el = zone;
    for (int ring = 0; ring < 2; ++ring) {
        std::vector<std::uint8_t> next = t_el;
        for (std::size_t p = 0; p < m; ++p)
            if (t_el[model_.pair_i(p)] || t_el[model_.pair_j(p)])
                next[model_.pair_i(p)] = next[model_.pair_j(p)] = 1;
        t_el = std::move(next);
    }
    tdofs_ = FreeDofs(model_, t_el);
    op_region_ = model_.make_region(t_el);
    state_region_ = model_.make_region(zone);
    const std::int64_t nf = free_.size(), nt = tdofs_.size();
    std::vector<std::uint8_t> in_t(nf, 0);
    std::vector<std::int64_t> tmap(nf, -1);
    for (std::int64_t k = 0; k < nf; ++k) {
        tmap[k] = tdofs_.index[free_.global[k]];
        in_t[k] = tmap[k] >= 0;
    }
    std::vector<double> ku;
    model_.apply(driven_unit(), ku);
    SparseUpper k0_tt;
    std::vector<double> b(nf);
    for (std::int64_t k = 0; k < nf; ++k)
        b[k] = -ku[free_.global[k]];
    {
        const SparseUpper k0 = assemble(model_, free_, reg_);
        cond_ = std::make_unique<Condensation>(k0, in_t, b);
        k0_tt = restrict_upper(k0, tmap, nt);
    }
    d0_ = add_upper(cond_->schur(), 1.0, k0_tt, -1.0);
    for (std::int64_t k = 0; k < nt; ++k)
        if (cond_->t_free()[k] != free_.index[tdofs_.global[k]])
            throw std::logic_error("qs::Sla: T numbering mismatch");
    b0_t_.resize(nt);
    for (std::int64_t k = 0; k < nt; ++k)
        b0_t_[k] = b[cond_->t_free()[k]];
    zero_u_.assign(model_.dofs(), 0.0);
    u_ = driven_unit();
    model_.evaluate(u_, work_); // sizes the work state for the region calls
    model_.evaluate(u_, state_);
    model_.element_tensors(state_, tensors_);
    // The pattern of S ∪ K_TT, the one of every later refactorisation (analysed once).
    solver_.factorize(add_upper(d0_, 1.0, k0_tt, 1.0));
    update_seconds_at_factor_ = solver_.stats().update_s;
}

void Sla::refactorize() {
    if (!cond_) {
        solver_.factorize(assemble(model_, free_, reg_));
    } else {
        // S' = (S − K_TT(initial faces)) + K_TT(current faces).
        // K_TT(now) assembled on the T DOFs directly (the same entries as the T block of K_ff).
        solver_.factorize(add_upper(d0_, 1.0, assemble(model_, tdofs_, reg_), 1.0));
    }
    update_seconds_at_factor_ = solver_.stats().update_s;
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
    const SolverStats& st = solver_.stats();
    if (st.update_s - update_seconds_at_factor_ >
        opt_.refactor_time_ratio * st.factor_s / double(st.factorizations)) {
        refactorize();
        return;
    }
    try {
        solver_.modify(new_terms, old_terms, cond_ ? tdofs_ : free_);
    } catch (const std::runtime_error&) {
        // A downdate that loses positive definiteness to round-off (a fragment coming loose
        // leaves only the regularisation): factorise the current matrix afresh.
        refactorize();
    }
}

void Sla::linear_solve() {
    const std::size_t ndof = model_.dofs();
    // The unknowns: the free DOFs, or with a zone the T DOFs of the condensed problem.
    const FreeDofs& space = cond_ ? tdofs_ : free_;
    const std::int64_t nf = space.size();
    // Full-length work vectors: allocated once (with a zone, only their T region is used).
    if (u1_.size() != ndof) {
        u1_ = driven_unit();
        ku_.assign(ndof, 0.0);
        kv_.assign(ndof, 0.0);
        uu_.assign(ndof, 0.0);
    }
    const std::vector<double>& u1 = u1_;
    std::vector<double>& ku = ku_;
    std::vector<double> b(nf), x, r(nf);
    if (!cond_) {
        model_.apply(u1, ku);
        for (std::int64_t k = 0; k < nf; ++k)
            b[k] = -ku[free_.global[k]];
    } else { // b̃_T of the initial faces plus the change of the T part of b
        model_.apply(u1, ku, work_, op_region_);
        for (std::int64_t k = 0; k < nf; ++k)
            b[k] = cond_->reduced_rhs()[k] + (-ku[tdofs_.global[k]] - b0_t_[k]);
    }
    // A v = K_ff v + diag(reg) v with the true operator (Coulomb tractions of sliding faces
    // included), preconditioned by the factor of its symmetric part: restarted GMRES, which is
    // plain iterative refinement when nothing slides (the factor carries only the round-off of
    // its updates) and converges in a few iterations when the friction terms are a low-rank
    // perturbation.
    // With a zone: S' v = S v + (K_TT(current) − K_TT(initial)) v, the current part matrix-free
    // on the T region (v is zero outside T).
    std::vector<double>&uu = uu_, &kv = kv_;
    std::vector<double> dv;
    auto op = [&](const std::vector<double>& v, std::vector<double>& out) {
        out.resize(nf);
        if (!cond_) {
            for (std::int64_t k = 0; k < nf; ++k)
                uu[free_.global[k]] = v[k];
            model_.apply(uu, kv);
            for (std::int64_t k = 0; k < nf; ++k)
                out[k] = kv[free_.global[k]] + regularization(model_, free_, k, reg_) * v[k];
            return;
        }
        for (std::int64_t k = 0; k < nf; ++k)
            zero_u_[tdofs_.global[k]] = v[k];
        model_.apply(zero_u_, kv, work_, op_region_);
        for (std::int64_t k = 0; k < nf; ++k)
            zero_u_[tdofs_.global[k]] = 0.0;
        multiply_upper(d0_, v, dv);
        for (std::int64_t k = 0; k < nf; ++k)
            out[k] = dv[k] + kv[tdofs_.global[k]] + regularization(model_, tdofs_, k, reg_) * v[k];
    };
    auto dot = [&](const std::vector<double>& p, const std::vector<double>& q) {
        double sum = 0;
        for (std::int64_t k = 0; k < nf; ++k)
            sum += p[k] * q[k];
        return sum;
    };
    solver_.solve(b, x);
    const double tol = opt_.refinement_tolerance * std::sqrt(dot(b, b));
    const int m = 30;
    std::vector<std::vector<double>> V(m + 1, std::vector<double>(nf));
    std::vector<std::vector<double>> Z(m); // M⁻¹ V_j, kept so that the update needs no solve
    std::vector<std::vector<double>> H(m + 1, std::vector<double>(m, 0.0));
    std::vector<double> cs(m), sn(m), g(m + 1), w;
    int iterations = 0;
    bool converged = false;
    while (iterations < opt_.max_refinement_iterations) {
        op(x, w);
        for (std::int64_t k = 0; k < nf; ++k)
            r[k] = b[k] - w[k];
        const double beta = std::sqrt(dot(r, r));
        if (beta <= tol) {
            converged = true;
            break;
        }
        for (std::int64_t k = 0; k < nf; ++k)
            V[0][k] = r[k] / beta;
        std::fill(g.begin(), g.end(), 0.0);
        g[0] = beta;
        int j = 0;
        for (; j < m && iterations < opt_.max_refinement_iterations; ++j, ++iterations) {
            solver_.solve(V[j], Z[j]);
            op(Z[j], w);
            for (int i = 0; i <= j; ++i) {
                H[i][j] = dot(w, V[i]);
                for (std::int64_t k = 0; k < nf; ++k)
                    w[k] -= H[i][j] * V[i][k];
            }
            H[j + 1][j] = std::sqrt(dot(w, w));
            const double h_next = H[j + 1][j];
            if (h_next > 0)
                for (std::int64_t k = 0; k < nf; ++k)
                    V[j + 1][k] = w[k] / H[j + 1][j];
            for (int i = 0; i < j; ++i) {
                const double t = cs[i] * H[i][j] + sn[i] * H[i + 1][j];
                H[i + 1][j] = -sn[i] * H[i][j] + cs[i] * H[i + 1][j];
                H[i][j] = t;
            }
            const double rho = std::hypot(H[j][j], H[j + 1][j]);
            cs[j] = H[j][j] / rho;
            sn[j] = H[j + 1][j] / rho;
            H[j][j] = rho;
            H[j + 1][j] = 0;
            g[j + 1] = -sn[j] * g[j];
            g[j] = cs[j] * g[j];
            if (std::abs(g[j + 1]) <= tol || h_next == 0) {
                ++j;
                ++iterations;
                break;
            }
        }
        std::vector<double> y(j);
        for (int i = j - 1; i >= 0; --i) {
            double t = g[i];
            for (int l = i + 1; l < j; ++l)
                t -= H[i][l] * y[l];
            y[i] = t / H[i][i];
        }
        for (int i = 0; i < j; ++i)
            for (std::int64_t k = 0; k < nf; ++k)
                x[k] += y[i] * Z[i][k];
    }
    if (!converged)
        ++unconverged_solves_;
    if (std::getenv("MCAFRAC_QS_DEBUG"))
        std::fprintf(stderr, "qs: linear solve, %d GMRES iterations%s\n", iterations,
                     converged ? "" : " (not converged)");
    if (cond_) {
        // The state of the zone only (it depends on u within T); the rest after the active set.
        for (std::int64_t k = 0; k < nf; ++k)
            u_[tdofs_.global[k]] = x[k];
        model_.evaluate(u_, state_, &state_region_);
        model_.element_tensors(state_, tensors_, &state_region_);
        return;
    }
    std::vector<double> u = u1;
    for (std::int64_t k = 0; k < nf; ++k)
        u[free_.global[k]] = x[k];
    u_ = std::move(u);
    model_.evaluate(u_, state_);
    model_.element_tensors(state_, tensors_);
    reactions();
}

void Sla::reactions() {
    const int comp = static_cast<int>(opt_.driven);
    std::vector<double> f;
    model_.internal_forces(state_, f);
    force_ = support_ = 0;
    for (const int e : opt_.driven_elements)
        force_ -= f[3 * e + comp];
    for (const int e : opt_.support_elements)
        support_ += f[3 * e + comp];
}

void Sla::expand_and_check() {
    const std::int64_t nt = tdofs_.size();
    std::vector<double> xt(nt), xf;
    for (std::int64_t k = 0; k < nt; ++k)
        xt[k] = u_[tdofs_.global[k]];
    cond_->expand(xt, xf);
    for (std::int64_t k = 0; k < free_.size(); ++k)
        u_[free_.global[k]] = xf[k];
    model_.evaluate(u_, state_);
    model_.element_tensors(state_, tensors_);
    reactions();
    for (std::size_t p = 0; p < model_.pairs(); ++p)
        if (!variable_[p] && !model_.bonded(p) && model_.face(p) == Face::open &&
            state_.sigma[p] < 0.0)
            throw ZoneTooSmall(p, "an open face outside the breaking zone closes");
}

int Sla::solve() {
    int it = 0;
    active_set_converged_ = false;
    while (it < opt_.max_active_set_iterations) {
        ++it;
        linear_solve();
        // Contact active set (docs/quasi_static.md §3.2): a face is closed while its law stress
        // is compressive; a closed face sticks while |τ| ≤ μ|σ|, else it slides frictionless.
        std::vector<std::tuple<std::size_t, Face, int>> changes;
        for (std::size_t p = 0; p < model_.pairs(); ++p) {
            if (model_.bonded(p) || (cond_ && !variable_[p]))
                continue;
            const double s = state_.sigma[p], t = state_.tau[p];
            const Face cur = model_.face(p);
            Face want = cur;
            if (!(s < 0.0))
                want = Face::open;
            else
                want = std::abs(t) <= model_.model().friction * -s ? Face::stick : Face::slip;
            const int sign = t < 0 ? -1 : 1;
            // After a few rounds only constraints are released (stick → slip → open), so that
            // the iteration cannot cycle; what is left violated is counted.
            if (it > opt_.free_active_set_iterations && int(want) > int(cur)) {
                ++active_set_violations_;
                continue;
            }
            const bool flip =
                want == Face::slip && cur == Face::slip && sign != model_.slip_sign(p);
            if (flip && it > opt_.free_active_set_iterations) {
                ++active_set_violations_;
                continue;
            }
            if (want != cur || flip)
                changes.push_back({p, want, sign});
        }
        if (std::getenv("MCAFRAC_QS_DEBUG"))
            std::fprintf(stderr, "qs: active set iteration %d, %zu changes\n", it, changes.size());
        if (changes.empty()) {
            active_set_converged_ = true;
            break;
        }
        for (const auto& [p, f, sign] : changes) {
            model_.set_slip_sign(p, sign);
            if (f != model_.face(p))
                change_face(p, f, false);
        }
        contact_changes_ += long(changes.size());
    }
    if (cond_)
        expand_and_check();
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
        if (f[p] >= fmax * (1.0 - opt_.tie)) {
            if (cond_ && !variable_[p])
                throw ZoneTooSmall(p, "a pair outside the breaking zone is the next to break");
            pairs.push_back(p);
        }
    return fmax;
}

void Sla::break_pairs(const std::vector<std::size_t>& pairs) {
    for (const std::size_t p : pairs) {
        // A bond that breaks in compression stays closed (the explicit law's σ* = σ < 0).
        const double s = state_.sigma[p], t = state_.tau[p];
        const Face f =
            !(s < 0.0) ? Face::open
                       : (std::abs(t) <= model_.model().friction * -s ? Face::stick : Face::slip);
        model_.set_slip_sign(p, t < 0 ? -1 : 1);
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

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
    refactorize();
}

void Sla::refactorize() {
    solver_.factorize(assemble(model_, free_, reg_));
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
        solver_.modify(new_terms, old_terms, free_);
    } catch (const std::runtime_error&) {
        // A downdate that loses positive definiteness to round-off (a fragment coming loose
        // leaves only the regularisation): factorise the current matrix afresh.
        refactorize();
    }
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
    // A v = K_ff v + diag(reg) v with the true operator (Coulomb tractions of sliding faces
    // included), preconditioned by the factor of its symmetric part: restarted GMRES, which is
    // plain iterative refinement when nothing slides (the factor carries only the round-off of
    // its updates) and converges in a few iterations when the friction terms are a low-rank
    // perturbation.
    std::vector<double> uu(ndof, 0.0), kv;
    auto op = [&](const std::vector<double>& v, std::vector<double>& out) {
        for (std::int64_t k = 0; k < nf; ++k)
            uu[free_.global[k]] = v[k];
        model_.apply(uu, kv);
        out.resize(nf);
        for (std::int64_t k = 0; k < nf; ++k)
            out[k] = kv[free_.global[k]] + regularization(model_, free_, k, reg_) * v[k];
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
        std::vector<std::tuple<std::size_t, Face, int>> changes;
        for (std::size_t p = 0; p < model_.pairs(); ++p) {
            if (model_.bonded(p))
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

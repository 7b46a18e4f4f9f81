#include "static/sla.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <tuple>
#include <utility>

#include <omp.h>

namespace mcafrac::qs {

namespace {

/// Adds the wall time of its scope to `acc`.
class ScopeTimer {
public:
    explicit ScopeTimer(double& acc) : acc_(acc), t0_(std::chrono::steady_clock::now()) {}
    ~ScopeTimer() {
        acc_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    }
    ScopeTimer(const ScopeTimer&) = delete;
    ScopeTimer& operator=(const ScopeTimer&) = delete;

private:
    double& acc_;
    std::chrono::steady_clock::time_point t0_;
};

} // namespace

Sla::Sla(const Simulation& sim, SlaOptions opt)
    : opt_(std::move(opt)), model_(sim), free_(model_), solver_(opt_.solver) {
    interface_ = sim.pr.interface;
    interface_list_ = flagged_pairs(interface_);
    // Regularisation relative to the stiffness of a bond between two elements of material 0.
    reg_ = bond_stiffness(model_.model(), opt_.regularization);
    // The deferred checks beside the solves with two threads or more (docs/quasi_static.md
    // §4.4); the explicit solver's rule for the default.
    const int threads = opt_.check_threads > 0           ? opt_.check_threads
                        : std::getenv("OMP_NUM_THREADS") ? omp_get_max_threads()
                                                         : 1;
    beside_ = threads >= 2 && opt_.check_batch > 1;
    u1_ = driven_unit();
    if (opt_.zone.empty())
        refactorize();
    else
        setup_zone();
}

Sla::~Sla() {
    if (job_.valid())
        job_.wait();
}

void Sla::set_zone(std::vector<std::uint8_t> zone, std::vector<std::uint8_t> inner_zone) {
    wait_check();   // it reads the zone's condensation
    check_xf_ = {}; // a batch of full vectors: not held through the new factorisation
    warned_ = ~std::size_t(0);
    gcr_.open = false;
    cond_.reset(); // its factor first: the new one may be large
    outer_ = Level{};
    solver_.reset();
    load_norm_ = 0;
    opt_.zone = std::move(zone);
    opt_.inner_zone = std::move(inner_zone);
    if (opt_.zone.empty()) {
        variable_.clear();
        variable_list_.clear();
        zone_count_ = 0;
        refactorize();
    } else {
        setup_zone();
    }
}

void Sla::set_inner_zone(std::vector<std::uint8_t> inner_zone) {
    if (opt_.zone.empty())
        throw std::logic_error("qs::Sla: an inner zone needs a zone");
    wait_check();
    gcr_.open = false;
    if (outer_.cond) { // back to the zone's level first
        swap_level(outer_);
        outer_ = Level{};
    }
    opt_.inner_zone = std::move(inner_zone);
    solver_.reset();
    load_norm_ = 0;
    if (!opt_.inner_zone.empty())
        setup_inner();
    if (!outer_.cond) { // no inner level: the zone's factor again
        solver_.factorize(add_upper(d0_, 1.0, assemble(model_, tdofs_, reg_), 1.0));
        factorized();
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
    const std::size_t n = model_.elements();
    std::vector<std::uint8_t> zone = opt_.zone;
    zone.resize(n, 0);
    for (const int e : opt_.driven_elements) // the reaction is evaluated on the zone
        zone[e] = 1;
    zone_count_ = std::size_t(std::count(zone.begin(), zone.end(), 1));
    set_variable(zone);
    warm_ = Warm{}; // a new numbering
    const std::vector<std::uint8_t> t_el = with_rings(zone);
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
        cond_ = std::make_unique<Condensation>(k0, in_t, b, opt_.blas_threads);
        k0_tt = restrict_upper(k0, tmap, nt);
    }
    d0_ = add_upper(cond_->schur(), 1.0, k0_tt, -1.0);
    d0_product_ = SymmetricProduct(d0_);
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
    if (!opt_.inner_zone.empty())
        setup_inner();
    if (outer_.cond)
        return;
    // The pattern of S ∪ K_TT, the one of every later refactorisation (analysed once).
    solver_.factorize(add_upper(d0_, 1.0, k0_tt, 1.0));
    factorized();
}

void Sla::swap_level(Level& other) {
    warm_ = Warm{}; // another numbering
    std::swap(cond_, other.cond);
    std::swap(tdofs_, other.tdofs);
    std::swap(op_region_, other.op_region);
    std::swap(state_region_, other.state_region);
    std::swap(d0_, other.d0);
    std::swap(d0_product_, other.d0_product);
    std::swap(b0_t_, other.b0_t);
    std::swap(variable_, other.variable);
    std::swap(variable_list_, other.variable_list);
    std::swap(zone_count_, other.zone_count);
}

const std::vector<std::uint8_t>& Sla::zone_pairs() const {
    return outer_.cond ? outer_.variable : variable_;
}

const std::vector<int>& Sla::zone_pair_list() const {
    return outer_.cond ? outer_.variable_list : variable_list_;
}

void Sla::set_variable(const std::vector<std::uint8_t>& el) {
    const std::size_t m = model_.pairs();
    variable_.assign(m, 0);
    for (std::size_t p = 0; p < m; ++p)
        variable_[p] = el[model_.pair_i(p)] && el[model_.pair_j(p)];
    variable_list_ = flagged_pairs(variable_);
}

std::vector<std::uint8_t> Sla::with_rings(std::vector<std::uint8_t> t_el) const {
    // T = the zone and two rings: the variable terms (pairs of the zone, many-body terms of
    // their elements) live on the zone and one ring, and the state of the zone (its element
    // tensors) depends on the displacements up to the second ring.
    const std::size_t m = model_.pairs();
    for (int ring = 0; ring < 2; ++ring) {
        std::vector<std::uint8_t> next = t_el;
        for (std::size_t p = 0; p < m; ++p)
            if (t_el[model_.pair_i(p)] || t_el[model_.pair_j(p)])
                next[model_.pair_i(p)] = next[model_.pair_j(p)] = 1;
        t_el = std::move(next);
    }
    return t_el;
}

std::vector<double> Sla::t_rhs_raw() {
    std::vector<double> ku(model_.dofs(), 0.0);
    model_.apply(driven_unit(), ku, work_, op_region_);
    std::vector<double> out(std::size_t(tdofs_.size()));
    for (std::int64_t k = 0; k < tdofs_.size(); ++k)
        out[k] = -ku[tdofs_.global[k]];
    return out;
}

void Sla::setup_inner() {
    // The current level (the zone's) is condensed once more, exactly as the full problem is onto
    // the zone: its matrix S' = d0_ + K_TT(now) and right-hand side b̃_T(now) are those of a
    // linear system like any other, and the inner zone's pairs alone change it from now on
    // (docs/quasi_static.md §4.3).
    const std::size_t n = model_.elements();
    std::vector<std::uint8_t> inner = opt_.inner_zone;
    inner.resize(n, 0);
    std::vector<std::uint8_t> zone(n, 0); // the zone's elements: those of its state region
    for (const int e : state_region_.core)
        zone[e] = 1;
    for (std::size_t e = 0; e < n; ++e)
        inner[e] = inner[e] && zone[e];
    const std::size_t count = std::size_t(std::count(inner.begin(), inner.end(), 1));
    if (count == 0 || count == zone_count_)
        return; // nothing, or the zone itself: one level
    const std::vector<std::uint8_t> t_el = with_rings(inner);
    FreeDofs t2(model_, t_el);
    const std::int64_t n1 = tdofs_.size(), n2 = t2.size();
    // A second level pays when it leaves out a good part of the zone's problem (a solve costs
    // about the nonzeros of the factor; at 0.5 mm an inner problem of 64 % of the DOFs has 29 %
    // of the nonzeros, as the top of the punch is left out); below a tenth, one level.
    if (10 * (n1 - n2) < n1)
        return;
    std::vector<std::uint8_t> in_t2(std::size_t(n1), 0);
    std::vector<std::int64_t> map2(std::size_t(n1), -1);
    for (std::int64_t k = 0; k < n1; ++k) {
        map2[k] = t2.index[tdofs_.global[k]];
        in_t2[k] = map2[k] >= 0;
    }
    const std::vector<double> raw1 = t_rhs_raw();
    std::vector<double> b1(static_cast<std::size_t>(n1));
    for (std::int64_t k = 0; k < n1; ++k)
        b1[k] = cond_->reduced_rhs()[k] + (raw1[k] - b0_t_[k]);
    double b1_norm = 0;
    for (const double v : b1)
        b1_norm += v * v;
    const SparseUpper k_now = assemble(model_, tdofs_, reg_);
    auto cond2 = std::make_unique<Condensation>(add_upper(d0_, 1.0, k_now, 1.0), in_t2, b1,
                                                opt_.blas_threads);
    const SparseUpper k2 = restrict_upper(k_now, map2, n2);
    // The zone's level moves to outer_ (empty until now); the inner level becomes the current one.
    swap_level(outer_);
    cond_ = std::move(cond2);
    tdofs_ = std::move(t2);
    op_region_ = model_.make_region(t_el);
    state_region_ = model_.make_region(inner);
    zone_count_ = count;
    set_variable(inner);
    for (std::int64_t k = 0; k < n2; ++k)
        if (outer_.tdofs.global[cond_->t_free()[k]] != tdofs_.global[k])
            throw std::logic_error("qs::Sla: inner T numbering mismatch");
    d0_ = add_upper(cond_->schur(), 1.0, k2, -1.0);
    d0_product_ = SymmetricProduct(d0_);
    load_norm_ = std::sqrt(b1_norm);
    b0_t_.resize(std::size_t(n2));
    for (std::int64_t k = 0; k < n2; ++k)
        b0_t_[k] = raw1[cond_->t_free()[k]];
    solver_.reset();
    solver_.factorize(add_upper(d0_, 1.0, k2, 1.0));
    factorized();
}

void Sla::factorized() {
    update_seconds_at_factor_ = solver_.stats().update_s;
    refactor_due_ = false;
}

void Sla::refactorize() {
    if (!cond_) {
        solver_.factorize(assemble(model_, free_, reg_));
    } else {
        // S' = (S − K_TT(initial faces)) + K_TT(current faces).
        // K_TT(now) assembled on the T DOFs directly (the same entries as the T block of K_ff).
        solver_.factorize(add_upper(d0_, 1.0, assemble(model_, tdofs_, reg_), 1.0));
    }
    factorized();
}

void Sla::change_face(std::size_t p, Face f, bool unbond) {
    std::vector<RankOne> old_terms, new_terms;
    gcr_.open = false; // the operator changes
    change_face_terms(model_, p, f, unbond, new_terms, old_terms);
    if (warm_.valid) { // delta += (Σ_new − Σ_old) coef·v (vᵀ x): M's change applied to x
        const FreeDofs& space = cond_ ? tdofs_ : free_;
        auto add = [&](const std::vector<RankOne>& terms, double sign) {
            for (const RankOne& t : terms) {
                double d = 0;
                for (int k = 0; k < t.size; ++k)
                    if (const std::int64_t i = space.index[t.dof[k]]; i >= 0)
                        d += t.val[k] * warm_.x[i];
                d *= sign * t.coef;
                for (int k = 0; k < t.size; ++k)
                    if (const std::int64_t i = space.index[t.dof[k]]; i >= 0)
                        warm_.delta[i] += d * t.val[k];
            }
        };
        add(new_terms, 1.0);
        add(old_terms, -1.0);
    }
    if (const auto at = std::lower_bound(changed_faces_.begin(), changed_faces_.end(), int(p));
        at == changed_faces_.end() || *at != int(p))
        changed_faces_.insert(at, int(p));
    if (check_model_)
        face_log_.push_back({p, f, std::int8_t(model_.slip_sign(p)), unbond});
    pending_new_.insert(pending_new_.end(), new_terms.begin(), new_terms.end());
    pending_old_.insert(pending_old_.end(), old_terms.begin(), old_terms.end());
}

void Sla::apply_face_changes() {
    if (pending_new_.empty() && pending_old_.empty())
        return;
    const SolverStats& st = solver_.stats();
    if (refactor_due_) {
        ++drift_refactorizations_;
        refactorize();
    } else if (st.update_s - update_seconds_at_factor_ >
               opt_.refactor_time_ratio * st.factor_s / double(st.factorizations)) {
        refactorize();
    } else {
        try {
            // All face changes of a round in one call: the factor is read and written once per
            // eight terms of one direction (CholmodSolver::modify), not once or twice per face.
            solver_.modify(pending_new_, pending_old_, cond_ ? tdofs_ : free_);
        } catch (const std::runtime_error&) {
            // A downdate that loses positive definiteness to round-off (a fragment coming loose
            // leaves only the regularisation): factorise the current matrix afresh.
            refactorize();
        }
    }
    pending_new_.clear();
    pending_old_.clear();
}

void Sla::linear_solve(bool tight) {
    if (!pending_new_.empty() || !pending_old_.empty())
        throw std::logic_error("qs::Sla: face changes not applied to the factor");
    const std::size_t ndof = model_.dofs();
    // The unknowns: the free DOFs, or with a zone the T DOFs of the condensed problem.
    const FreeDofs& space = cond_ ? tdofs_ : free_;
    const std::int64_t nf = space.size();
    // Full-length work vectors: allocated once (with a zone, only their T region is used).
    if (ku_.size() != ndof) {
        ku_.assign(ndof, 0.0);
        kv_.assign(ndof, 0.0);
        uu_.assign(ndof, 0.0);
    }
    const std::vector<double>& u1 = u1_;
    std::vector<double>& ku = ku_;
    Gcr& g = gcr_;
    const bool resume = tight && g.open && !g.tight && std::int64_t(g.b.size()) == nf;
    if (!resume) {
        g = Gcr{};
        g.b.resize(std::size_t(nf));
        g.r.resize(std::size_t(nf));
        if (!cond_) {
            model_.apply(u1, ku);
            for (std::int64_t k = 0; k < nf; ++k)
                g.b[k] = -ku[free_.global[k]];
        } else { // b̃_T of the initial faces plus the change of the T part of b
            model_.apply(u1, ku, work_, op_region_);
            for (std::int64_t k = 0; k < nf; ++k)
                g.b[k] = cond_->reduced_rhs()[k] + (-ku[tdofs_.global[k]] - b0_t_[k]);
        }
    }
    const std::vector<double>& b = g.b;
    std::vector<double>&x = g.x, &r = g.r;
    // The full operator A v = K_ff v + diag(reg) v (Coulomb tractions of sliding faces
    // included), for the residual checks of the solve below.
    // With a zone: S' v = S v + (K_TT(current) − K_TT(initial)) v, the current part matrix-free
    // on the T region (v is zero outside T).
    std::vector<double>&uu = uu_, &kv = kv_;
    std::vector<double> dv;
    auto op = [&](const std::vector<double>& v, std::vector<double>& out) {
        const ScopeTimer timer(times_.op);
        ++times_.ops;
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
        d0_product_.multiply(v, dv);
        for (std::int64_t k = 0; k < nf; ++k)
            out[k] = dv[k] + kv[tdofs_.global[k]] + regularization(model_, tdofs_, k, reg_) * v[k];
    };
    auto dot = [&](const std::vector<double>& p, const std::vector<double>& q) {
        double sum = 0;
        for (std::int64_t k = 0; k < nf; ++k)
            sum += p[k] * q[k];
        return sum;
    };
    // Generalised conjugate residuals (GCR), right-preconditioned by the factor M of the
    // symmetric part: directions p_k = M⁻¹ r_k with q_k = A p_k orthonormal, x += (q_kᵀ r) p_k;
    // in exact arithmetic the GMRES iterates. A = M + F up to the round-off of the factor's
    // updates, F the Coulomb tractions of the sliding faces, so A p_k = r_k + F p_k costs one
    // evaluation around the sliding faces instead of a full operator. Convergence is judged on
    // the true residual b − A x; should the factor's round-off keep it above the tolerance,
    // the remaining iterations use the full operator (docs/quasi_static.md §3.2). A loose solve
    // (for the active set) stops at the active-set tolerance without that confirmation.
    prepare_friction();
    // Relative to the load: with an inner zone, that of the zone's problem (the inner right-hand
    // side is the same load spread over the inner boundary, about 100 times smaller in norm at
    // 0.25 mm, and the round-off of the solves does not shrink with it).
    const double load = load_norm_ > 0 ? load_norm_ : std::sqrt(dot(b, b));
    std::vector<std::vector<double>>&P = g.P, &Q = g.Q, &W = g.W;
    std::vector<double> q;
    // Subset solves (docs/quasi_static.md §3.2): every residual of the iteration is zero outside
    // the rows of F (r₀ = b − A M⁻¹b = −F M⁻¹b, and each image is r + F p), and F reads its
    // vector only on the DOFs of the sliding faces' region. So the directions are needed only
    // there: p = M⁻¹ w is solved on that set (and its reach in the factor's elimination tree),
    // the preimages w are kept instead of the p's, and x = M⁻¹ s, s = b + Σ α w, takes one full
    // solve when the iteration ends. The same iterates as with full directions.
    if (!resume)
        g.subset = !slip_faces_.empty() && solver_.can_solve_subset() && opt_.subset_solves;
    // (kept in g for a resumed iteration: after a warm start it holds r₀'s nonzeros too)
    std::vector<std::int64_t>& cset = g.cset;
    if (g.subset && !resume) { // F p reads p on E1 (the sliding faces' σ need the mean stress
                               // of their elements, i.e. all faces of those elements)
        for (const int e : slip_region_.elements)
            for (int c = 0; c < 3; ++c)
                if (const std::int64_t k = space.index[3 * e + c]; k >= 0)
                    cset.push_back(k);
    }
    // The set of a subset solve: cset and the nonzeros of the right-hand side.
    std::vector<std::uint8_t> in_set(g.subset ? std::size_t(nf) : 0, 0);
    for (const std::int64_t k : cset)
        in_set[k] = 1;
    // Warm start (docs/quasi_static.md §3.2): from the previous solution x₀, M₀ x₀ = s₀. With
    // M = M₀ + ΔM (the faces changed since; delta = ΔM x₀), A x₀ = s₀ + delta + F x₀, so
    // r₀ = b − s₀ − delta − F x₀ needs no solve, and it is exactly zero outside the rows of F,
    // of the changes and of the previous residual. cset takes in its nonzeros; then every
    // vector of the iteration is zero outside cset as in a cold start, and x = x₀ + M⁻¹ s with
    // s = Σ α w (x₀ is kept, not solved again from s₀: the round-off of the factor's updates
    // would enter its whole size), and M x = s₀ + s for the next start. It is taken only when
    // |r₀| is below the residual of the last cold start on this level (a face that closes on a
    // fragment the regularisation alone held can make A x₀ far from b: 10⁷ of the load at 1 mm).
    bool warm =
        !resume && g.subset && opt_.warm_start && warm_.valid && std::int64_t(warm_.x.size()) == nf;
    if (warm) {
        friction(warm_.x, q);
        g.s0.resize(std::size_t(nf));
        double norm = 0;
        for (std::int64_t k = 0; k < nf; ++k) {
            g.s0[k] = warm_.s[k] + warm_.delta[k];
            r[k] = b[k] - g.s0[k] - q[k];
            norm += r[k] * r[k];
        }
        warm = std::sqrt(norm) < warm_.cold_r0;
    }
    // A warm solve goes to the tight tolerance at once: a loose one's error sits at the faces
    // that changed, where the next judgements are made (docs/quasi_static.md §3.2).
    tight = tight || warm;
    const double tol = (tight ? opt_.refinement_tolerance
                              : std::max(opt_.active_set_tolerance, opt_.refinement_tolerance)) *
                       load;
    if (warm) {
        ++warm_starts_;
        g.warm = true;
        g.x0 = warm_.x;
        x = warm_.x;
        g.s.assign(std::size_t(nf), 0.0);
        for (std::int64_t k = 0; k < nf; ++k) {
            if (r[k] != 0.0 && !in_set[k]) {
                in_set[k] = 1;
                cset.push_back(k);
            }
        }
        std::sort(cset.begin(), cset.end());
        g.x_valid = true;
    }
    // With subset solves the vectors of the iteration (r, the images q = r + F p, the preimages
    // w) are zero outside cset: r₀ = b − (F M⁻¹b + b) is exactly zero off the rows of F, and
    // F writes its rows only. Their arithmetic (orthogonalisation, updates, norms) is done on
    // cset (ascending): the entries left out are exact zeros, so the sums are the same, bit for
    // bit, at O(cset) instead of O(T) per step (docs/quasi_static.md §3.2). The loops over the
    // whole vector stay for b, for the full solution and after a failed confirmation.
    auto each = [&](auto&& f) {
        if (g.subset)
            for (const std::int64_t k : cset)
                f(k);
        else
            for (std::int64_t k = 0; k < nf; ++k)
                f(k);
    };
    auto idot = [&](const std::vector<double>& u, const std::vector<double>& v) {
        double sum = 0;
        each([&](std::int64_t k) { sum += u[k] * v[k]; });
        return sum;
    };
    std::vector<std::int64_t> bset;
    auto subset_of = [&](const std::vector<double>& rhs) -> const std::vector<std::int64_t>& {
        bset = cset;
        for (std::int64_t k = 0; k < nf; ++k)
            if (rhs[k] != 0.0 && !in_set[k])
                bset.push_back(k);
        return bset;
    };
    // q = A p for p = M⁻¹ rhs (`dense`: rhs = b, not zero outside cset).
    auto image = [&](const std::vector<double>& pv, const std::vector<double>& rhs, bool dense) {
        if (g.full_op) {
            op(pv, q);
            return;
        }
        friction(pv, q);
        if (dense) {
            for (std::int64_t k = 0; k < nf; ++k)
                q[k] += rhs[k];
            return;
        }
        each([&](std::int64_t k) { q[k] += rhs[k]; });
    };
    // Adds direction p = M⁻¹ w (p moved in, or with subset solves w; its image in q); updates x
    // (or s) and r.
    auto add_direction = [&](std::vector<double>&& pv) {
        std::vector<std::vector<double>>& D = g.subset ? W : P;
        const double norm0 = std::sqrt(idot(q, q));
        for (std::size_t i = 0; i < Q.size(); ++i) {
            const double h = idot(q, Q[i]);
            const std::vector<double>&qi = Q[i], &di = D[i];
            each([&](std::int64_t k) {
                q[k] -= h * qi[k];
                pv[k] -= h * di[k];
            });
        }
        const double norm = std::sqrt(idot(q, q));
        if (!(norm > 1e-10 * norm0))
            return;
        each([&](std::int64_t k) {
            q[k] /= norm;
            pv[k] /= norm;
        });
        const double alpha = idot(q, r);
        std::vector<double>& target = g.subset ? g.s : x;
        each([&](std::int64_t k) {
            target[k] += alpha * pv[k];
            r[k] -= alpha * q[k];
        });
        if (g.subset)
            g.x_valid = false;
        D.push_back(std::move(pv));
        Q.push_back(q);
    };
    // x = M⁻¹ s after subset solves; after a warm start x = x₀ + M⁻¹ s, s = Σ α w (x₀ is not
    // solved again: the round-off of the factor's updates since would then enter x₀'s part).
    auto materialize = [&] {
        if (g.x_valid)
            return;
        solver_.solve(g.s, x);
        if (g.warm)
            for (std::int64_t k = 0; k < nf; ++k)
                x[k] += g.x0[k];
        g.x_valid = true;
    };
    // The true residual; after a failed check the full operator is used from then on.
    auto confirm = [&] {
        materialize();
        op(x, q);
        for (std::int64_t k = 0; k < nf; ++k)
            r[k] = b[k] - q[k];
        const double norm = std::sqrt(dot(r, r));
        const bool ok = norm <= tol;
        // The iteration's residual was below tol (done()): a true one far above it is the
        // factor's error, which only a fresh factorisation removes (for the next solves).
        if (!ok && !g.full_op && opt_.refactor_drift > 0 && norm > opt_.refactor_drift * tol)
            refactor_due_ = true;
        if (!ok && std::getenv("MCAFRAC_QS_DEBUG"))
            std::fprintf(stderr, "qs: confirm failed: |r| = %.3g of tol %.3g (full op %d)\n", norm,
                         tol, int(g.full_op));
        if (!ok && !g.full_op) {
            g.full_op = true;
            g.subset = false; // full directions from here on (x is materialised)
            P.clear();        // their images were taken with M, not A
            Q.clear();
            W.clear();
        }
        return ok;
    };
    auto done = [&] { return std::sqrt(idot(r, r)) <= tol && (!tight || confirm()); };
    std::vector<double> z, rhs;
    if (!resume && !warm) {
        if (g.subset) {
            solver_.solve_subset(b, subset_of(b), z);
            image(z, b, true);
            g.s = b;
            g.x_valid = false;
        } else {
            solver_.solve(b, x);
            image(x, b, true);
        }
        double norm = 0;
        for (std::int64_t k = 0; k < nf; ++k) {
            r[k] = b[k] - q[k];
            norm += r[k] * r[k];
        }
        if (g.subset)
            warm_.cold_r0 = std::sqrt(norm);
    }
    bool converged = done();
    const bool trace = std::getenv("MCAFRAC_QS_DEBUG") != nullptr;
    if (trace)
        std::fprintf(stderr, "qs: |r0| %.3e of the load, set %zu%s\n", std::sqrt(idot(r, r)) / load,
                     cset.size(), warm ? ", warm" : "");
    while (!converged && g.iterations < opt_.max_refinement_iterations) {
        rhs = r;
        if (g.subset) {
            solver_.solve_subset(rhs, cset, z); // = subset_of(rhs): r is zero outside cset
            image(z, rhs, false);
            add_direction(std::move(rhs));
        } else {
            solver_.solve(rhs, z);
            image(z, rhs, false);
            add_direction(std::move(z));
        }
        z = {};
        rhs = {};
        ++g.iterations;
        converged = done();
        if (trace)
            std::fprintf(stderr, "qs:   iteration %d, |r| %.3e of the load\n", g.iterations,
                         std::sqrt(idot(r, r)) / load);
    }
    materialize();
    g.tight = tight;
    g.open = true;
    if (opt_.warm_start) { // the next solve may start here: x with M x = s known exactly
        warm_.valid = !g.full_op && (g.subset || g.iterations == 0);
        if (warm_.valid) {
            warm_.x = x;
            warm_.s = g.subset ? g.s : b;
            if (g.warm)
                for (std::int64_t k = 0; k < nf; ++k)
                    warm_.s[k] += g.s0[k];
        }
        warm_.delta.assign(std::size_t(nf), 0.0);
    }
    if (!converged && tight)
        ++unconverged_solves_;
    if (trace)
        std::fprintf(stderr, "qs: linear solve, %d GCR iterations, %zu sliding faces%s%s%s%s\n",
                     g.iterations, slip_faces_.size(),
                     g.subset ? (warm ? ", subset, warm" : ", subset") : "", tight ? "" : ", loose",
                     g.full_op ? ", full operator" : "", converged ? "" : " (not converged)");
    if (cond_) {
        // The state of the zone only (it depends on u within T); the rest after the active set.
        for (std::int64_t k = 0; k < nf; ++k)
            u_[tdofs_.global[k]] = x[k];
        const ScopeTimer timer(times_.state);
        model_.evaluate(u_, state_, &state_region_);
        model_.element_tensors(state_, tensors_, &state_region_);
        return;
    }
    std::vector<double> u = u1;
    for (std::int64_t k = 0; k < nf; ++k)
        u[free_.global[k]] = x[k];
    u_ = std::move(u);
    const ScopeTimer timer(times_.state);
    model_.evaluate(u_, state_);
    model_.element_tensors(state_, tensors_);
    reactions();
}

void Sla::prepare_friction() {
    // Every face starts as stick (bonded) or open, and only change_face changes it: the sliding
    // faces are among changed_faces_ (ascending, as a scan of all pairs would find them).
    std::vector<int> slip;
    for (const int p : changed_faces_)
        if (model_.face(std::size_t(p)) == Face::slip)
            slip.push_back(p);
    if (slip == slip_faces_) // the region of these faces is built (none is needed for none)
        return;
    slip_faces_ = std::move(slip);
    std::vector<std::uint8_t> core(model_.elements(), 0);
    for (const int p : slip_faces_)
        core[model_.pair_i(p)] = core[model_.pair_j(p)] = 1;
    slip_region_ = model_.make_region(core);
    if (friction_work_.sigma.size() != model_.pairs())
        model_.evaluate(zero_u_.size() == model_.dofs() ? zero_u_ : driven_unit(), friction_work_);
}

void Sla::friction(const std::vector<double>& v, std::vector<double>& out) {
    const ScopeTimer timer(times_.friction);
    const FreeDofs& space = cond_ ? tdofs_ : free_;
    out.assign(std::size_t(space.size()), 0.0);
    if (slip_faces_.empty())
        return;
    if (zero_u_.size() != model_.dofs())
        zero_u_.assign(model_.dofs(), 0.0);
    for (const int e : slip_region_.touched)
        for (int c = 0; c < 3; ++c) {
            const std::int64_t k = space.index[3 * e + c];
            zero_u_[3 * e + c] = k >= 0 ? v[k] : 0.0;
        }
    model_.evaluate(zero_u_, friction_work_, &slip_region_);
    for (const int e : slip_region_.touched)
        for (int c = 0; c < 3; ++c)
            zero_u_[3 * e + c] = 0.0;
    model_.add_friction(friction_work_, slip_faces_, [&](int dof, double value) {
        const std::int64_t k = space.index[dof];
        if (k >= 0)
            out[k] += value;
    });
}

double Sla::support_reaction(const StaticModel& m, const LinearState& st) const {
    // Σ over the support elements of their internal force component: only the pairs incident
    // to them contribute.
    const int comp = static_cast<int>(opt_.driven);
    double sum = 0;
    for (const int e : opt_.support_elements)
        for (const int* q = m.incident_begin(e); q != m.incident_end(e); ++q) {
            const std::size_t p = std::size_t(*q);
            if (m.face(p) == Face::open)
                continue;
            const ops::FaceForce ff = ops::face_force(st.sigma_t[p], 0.0, st.tau_t[p], 0.0, m.nx(p),
                                                      m.ny(p), m.model().S);
            const double fc = comp == 0 ? ff.fx : ff.fy;
            sum += m.pair_i(p) == e ? fc : -fc;
        }
    return sum;
}

void Sla::reactions(const Region* r) {
    // The driven row's reaction from the state of the region's core (the zone) when given, so
    // that it does not depend on when the deferred check runs; the support's from the full
    // state only.
    const int comp = static_cast<int>(opt_.driven);
    // With a region only its E1 entries are written (zeroed first) and read: the work vector is
    // kept between calls.
    std::vector<double> full;
    std::vector<double>& f = r ? react_f_ : full;
    if (r && f.size() != model_.dofs())
        f.assign(model_.dofs(), 0.0);
    model_.internal_forces(state_, f, r);
    force_ = 0;
    for (const int e : opt_.driven_elements)
        force_ -= f[3 * e + comp];
    support_ = r ? NAN : support_reaction(model_, state_);
}

void Sla::finish_zone_solve() {
    // The solution on the zone's T DOFs (with an inner zone: from the inner T solution by the
    // inner condensation's back substitution) and the state of the zone.
    const Level* zone_level = outer_.cond ? &outer_ : nullptr;
    const FreeDofs& t1 = zone_level ? zone_level->tdofs : tdofs_;
    const Region& region = zone_level ? zone_level->state_region : state_region_;
    std::vector<double> x1(std::size_t(t1.size()));
    if (zone_level) {
        const std::int64_t nt = tdofs_.size();
        std::vector<double> xt(static_cast<std::size_t>(nt));
        for (std::int64_t k = 0; k < nt; ++k)
            xt[k] = u_[tdofs_.global[k]];
        {
            const ScopeTimer timer(times_.inner_expand);
            cond_->expand(xt, x1);
        }
        for (std::int64_t k = 0; k < t1.size(); ++k)
            u_[t1.global[k]] = x1[k];
        const ScopeTimer timer(times_.state);
        model_.evaluate(u_, state_, &region);
        model_.element_tensors(state_, tensors_, &region);
        // An open face of the zone outside the inner zone that closes: the inner zone grows.
        for (const int q : zone_level->variable_list) {
            const std::size_t p = std::size_t(q);
            if (!variable_[p] && !model_.bonded(p) && model_.face(p) == Face::open &&
                state_.sigma[p] < 0.0)
                throw ZoneTooSmall(p, true, "an open face outside the inner zone closes");
        }
    } else {
        for (std::int64_t k = 0; k < t1.size(); ++k)
            x1[k] = u_[t1.global[k]];
    }
    reactions(&region); // the driven body is in the zone
    ++solutions_;
    if (!check_model_) { // the faces from now on are replayed on it for the checks
        check_model_ = std::make_unique<StaticModel>(model_);
        face_log_.clear();
    }
    pending_.push_back({std::move(x1), -1.0, solutions_, std::move(face_log_)});
    face_log_.clear();
    if (opt_.check_batch <= 1)
        check(); // the full state now; critical() compares the pairs outside at once
}

Sla::Outside Sla::judge_outside(const StaticModel& m, double fmax, const LinearState& st,
                                const std::vector<Stress>& tensors,
                                const std::vector<std::uint8_t>& zone) const {
    std::size_t best = m.pairs();
    double fbest = 0.0;
    for (std::size_t p = 0; p < m.pairs(); ++p) {
        if (zone[p] || !m.bonded(p) || (opt_.rule.interface_only && !interface_[p]))
            continue;
        const double f = m.failure_index(st, tensors, p, opt_.rule);
        if (f > fbest)
            best = p, fbest = f;
    }
    Outside out{m.pairs(), m.pairs()};
    if (!(fmax > 0.0) || best == m.pairs())
        return out;
    if (fbest >= fmax * (1.0 - opt_.tie))
        out.breaks = best;
    else if (opt_.zone_warning > 0.0 && fbest >= opt_.zone_warning * fmax)
        out.warn = best;
    return out;
}

Sla::Checked Sla::run_checks(std::vector<Pending> batch, const std::vector<std::uint8_t>& zone,
                             Condensation* c1, Checked c) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<const std::vector<double>*> xs;
    for (const Pending& q : batch)
        xs.push_back(&q.x);
    std::vector<std::vector<double>>& xf = check_xf_; // one check at a time
    c1->expand(xs, xf);                               // one back substitution for all
    // Each solution on the faces it was solved with: the changes since the previous one are
    // replayed on check_model_ (the pairs outside the zone never change, but the tensors of the
    // zone's elements next to them do).
    StaticModel& m = *check_model_;
    std::vector<double>& u = c.u;
    if (u.size() != u1_.size())
        u = u1_; // the prescribed DOFs (the unit displacement); the free ones are set below
    for (std::size_t k = 0; k < batch.size(); ++k) {
        for (const FaceChange& ch : batch[k].changes) {
            if (ch.unbond)
                m.unbond(ch.p, ch.face);
            else
                m.set_face(ch.p, ch.face);
            m.set_slip_sign(ch.p, ch.sign);
        }
        for (std::int64_t q = 0; q < free_.size(); ++q)
            u[free_.global[q]] = xf[k][q];
        m.evaluate(u, c.state);
        m.element_tensors(c.state, c.tensors);
        std::size_t bad = m.pairs();
        for (std::size_t p = 0; p < m.pairs(); ++p)
            if (!zone[p] && !m.bonded(p) && m.face(p) == Face::open && c.state.sigma[p] < 0.0) {
                bad = p;
                c.closes = true;
                break;
            }
        if (bad == m.pairs() && batch[k].fmax > 0.0) {
            const Outside o = judge_outside(m, batch[k].fmax, c.state, c.tensors, zone);
            bad = o.breaks;
            if (c.warn_pair >= m.pairs())
                c.warn_pair = o.warn;
        }
        if (bad < m.pairs()) { // check_model_ is behind now: resynchronised by apply_checked
            c.violation = true;
            c.bad_id = batch[k].id;
            c.pair = bad;
            break;
        }
        c.ids.push_back(batch[k].id);
        c.support.push_back(support_reaction(m, c.state));
    }
    c.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return c;
}

void Sla::resync_check_model() {
    if (check_model_)
        *check_model_ = model_;
    face_log_.clear();
}

void Sla::apply_checked(Checked& c) {
    times_.check += c.seconds;
    for (std::size_t k = 0; k < c.ids.size(); ++k)
        checked_supports_.push_back({c.ids[k], c.support[k]});
    if (c.violation) {
        // One in the last solve can be mended in place (nothing has been done since); in an
        // earlier one, the breaks after it were decided without it.
        pending_.clear();
        resync_check_model();
        last_.ids.clear();
        throw ZoneTooSmall(c.pair, false,
                           c.closes ? "an open face outside the breaking zone closes"
                                    : "a pair outside the breaking zone is the next to break",
                           c.bad_id < solutions_);
    }
    if (c.warn_pair < model_.pairs() && warned_ >= model_.pairs())
        warned_ = c.warn_pair;
    if (!c.ids.empty())
        std::swap(last_, c);
}

Sla::Checked Sla::spare_state() {
    Checked c;
    c.u.swap(last_.u);
    std::swap(c.state, last_.state);
    c.tensors.swap(last_.tensors);
    last_.ids.clear();
    return c;
}

void Sla::wait_check() {
    if (!job_.valid())
        return;
    const ScopeTimer timer(times_.check_wait);
    waited_ = std::make_unique<Checked>(job_.get());
}

void Sla::collect(bool wait) {
    if (waited_) {
        const std::unique_ptr<Checked> c = std::move(waited_);
        apply_checked(*c);
    }
    if (!job_.valid())
        return;
    if (!wait && job_.wait_for(std::chrono::seconds(0)) != std::future_status::ready)
        return;
    Checked c;
    {
        const ScopeTimer timer(times_.check_wait);
        c = job_.get();
    }
    apply_checked(c);
}

void Sla::check() {
    if (!cond_)
        return;
    collect(true);
    if (!pending_.empty()) {
        Checked c = run_checks(std::move(pending_), zone_pairs(), zone_cond().get(), spare_state());
        pending_.clear();
        apply_checked(c);
    }
    // The full state of the last solve.
    if (!last_.ids.empty() && last_.ids.back() == solutions_) {
        u_.swap(last_.u);
        std::swap(state_, last_.state);
        tensors_.swap(last_.tensors);
        support_ = last_.support.back();
        last_.ids.clear();
    }
}

std::vector<std::pair<long, double>> Sla::take_checked_supports() {
    std::vector<std::pair<long, double>> out;
    out.swap(checked_supports_);
    return out;
}

Sla::ActiveSet Sla::judge_active_set(int round) const {
    // Contact active set (docs/quasi_static.md §3.2): a face is closed while its law stress is
    // compressive; a closed face sticks while |τ| ≤ μ|σ|, else it slides frictionless.
    // With a zone only its pairs may change (variable_list_, ascending as the scan of all pairs).
    ActiveSet as;
    const std::size_t count = cond_ ? variable_list_.size() : model_.pairs();
    for (std::size_t q = 0; q < count; ++q) {
        const std::size_t p = cond_ ? std::size_t(variable_list_[q]) : q;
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
        const bool flip = want == Face::slip && cur == Face::slip && sign != model_.slip_sign(p);
        const bool tightens = int(want) > int(cur) || flip;
        // A face the cycle guard held in an earlier solve stays held while its law stresses
        // have not doubled since (hysteresis): otherwise every later solve would repeat the
        // same cycle before the guard ends it again.
        const float size = float(std::abs(s) + std::abs(t));
        if (tightens && held_[p] > 0.0f) {
            if (size <= opt_.hold_growth * held_[p]) {
                ++as.violations;
                continue;
            }
            as.released.push_back(p);
        }
        // After a few rounds only constraints are released (stick → slip → open), so that
        // the iteration cannot cycle; what is left violated is counted, and the face held.
        if (round > opt_.free_active_set_iterations && tightens) {
            ++as.violations;
            if (opt_.hold_growth > 0.0f)
                as.held.push_back({p, size});
            continue;
        }
        if (want != cur || flip)
            as.changes.push_back({p, want, sign});
    }
    return as;
}

void Sla::stick_mechanism(ActiveSet& as) {
    // The load is a unit driven displacement: a DOF moved (rotations times R) kMechanismReach
    // times that is a mechanism (docs/quasi_static.md §3.4).
    if (!opt_.stick_mechanisms)
        return;
    const std::vector<int>& dofs = cond_ ? tdofs_.global : free_.global;
    const double R = model_.model().R;
    auto size = [&](int g) { return dof_motion(u_[std::size_t(g)], g, R); };
    double most = 0;
    for (const int g : dofs)
        most = std::max(most, size(g));
    if (!(most > kMechanismReach))
        return;
    std::vector<std::uint8_t> moving(model_.elements(), 0);
    for (const int g : dofs)
        if (size(g) > kMechanismShare * most)
            moving[std::size_t(g / 3)] = 1;
    std::vector<std::size_t> faces; // ascending (slip_faces_ is)
    for (const int p : slip_faces_)
        if (moving[model_.pair_i(std::size_t(p))] || moving[model_.pair_j(std::size_t(p))])
            faces.push_back(std::size_t(p));
    if (std::getenv("MCAFRAC_QS_DEBUG"))
        std::fprintf(stderr, "qs: mechanism in solution %ld: a DOF moved %.3g, %zu sliding faces\n",
                     solutions_ + 1, most, faces.size());
    if (faces.empty()) {
        ++mechanisms_unresolved_;
        return;
    }
    // These faces' judgement (on a solution the regularisation set) is replaced.
    std::erase_if(as.changes, [&](const auto& c) {
        return std::binary_search(faces.begin(), faces.end(), std::get<0>(c));
    });
    for (const std::size_t p : faces) {
        if (std::find(mech_stuck_.begin(), mech_stuck_.end(), p) == mech_stuck_.end()) {
            as.changes.push_back({p, Face::stick, model_.slip_sign(p)});
            mech_stuck_.push_back(p);
            ++mechanism_sticks_;
        } else { // stuck before in this solve, judged to slip, a mechanism again: open, held
            as.changes.push_back({p, Face::open, model_.slip_sign(p)});
            as.held.push_back({p, float(std::abs(state_.sigma[p]) + std::abs(state_.tau[p]))});
            ++mechanism_opens_;
        }
    }
    std::sort(as.changes.begin(), as.changes.end());
}

void Sla::commit_active_set(const ActiveSet& as) {
    active_set_violations_ += as.violations;
    for (const std::size_t p : as.released) {
        held_[p] = 0.0f;
        ++hold_releases_;
    }
    for (const auto& [p, size] : as.held) {
        if (held_[p] == 0.0f)
            ++holds_;
        held_[p] = size;
    }
}

int Sla::solve() {
    if (held_.size() != model_.pairs())
        held_.assign(model_.pairs(), 0.0f);
    int it = 0;
    active_set_converged_ = false;
    mech_stuck_.clear();
    // The active set is judged on a loose solution first; once that asks for no change, the same
    // iteration goes on to the tight tolerance and the faces are judged again.
    const bool loose = opt_.active_set_tolerance > opt_.refinement_tolerance;
    while (it < opt_.max_active_set_iterations) {
        ++it;
        linear_solve(!loose);
        ActiveSet as = judge_active_set(it);
        if (loose && !gcr_.tight && as.changes.empty()) { // (a warm solve is tight already)
            linear_solve(true);
            as = judge_active_set(it);
        }
        stick_mechanism(as);
        commit_active_set(as);
        const auto& changes = as.changes;
        if (std::getenv("MCAFRAC_QS_DEBUG"))
            std::fprintf(stderr, "qs: active set iteration %d, %zu changes\n", it, changes.size());
        if (changes.empty()) {
            active_set_converged_ = true;
            break;
        }
        gcr_.open = false; // the operator changes (faces, slip directions)
        for (const auto& [p, f, sign] : changes) {
            model_.set_slip_sign(p, sign);
            if (f != model_.face(p))
                change_face(p, f, false);
            else if (check_model_) // a slip reversal
                face_log_.push_back({p, f, std::int8_t(sign), false});
        }
        apply_face_changes();
        contact_changes_ += long(changes.size());
    }
    if (cond_) {
        finish_zone_solve();
    } else { // the full state is at hand: checked
        ++solutions_;
        checked_supports_.push_back({solutions_, support_});
    }
    return it;
}

double Sla::failure_index(std::size_t p) const {
    return model_.failure_index(state_, tensors_, p, opt_.rule);
}

double Sla::critical(std::vector<std::size_t>& pairs) {
    pairs.clear();
    if (!opt_.rule.enabled())
        return 0.0;
    double fmax = 0.0;
    {
        const ScopeTimer timer(times_.criteria);
        // The pairs of the zone (all without one); those outside are compared by check().
        // (zone_pair_list(): the zone's pairs, ascending as the scan of all pairs).
        const std::vector<int>* zone = cond_ ? &zone_pair_list() : nullptr;
        const std::size_t count = zone ? zone->size() : model_.pairs();
        std::vector<std::pair<std::size_t, double>> f; // the evaluated pairs (others: 0)
        for (std::size_t q = 0; q < count; ++q) {
            const std::size_t p = zone ? std::size_t((*zone)[q]) : q;
            if (!model_.bonded(p) || (opt_.rule.interface_only && !interface_[p]))
                continue;
            f.push_back({p, failure_index(p)});
            fmax = std::max(fmax, f.back().second);
        }
        if (fmax > 0.0)
            for (const auto& [p, fp] : f)
                if (fp >= fmax * (1.0 - opt_.tie)) {
                    if (cond_ && !variable_[p]) // in the zone, outside the inner zone
                        throw ZoneTooSmall(p, true,
                                           "a pair outside the inner zone is the next to break");
                    pairs.push_back(p);
                }
    }
    if (cond_) {
        if (pending_.empty()) { // checked at the solve: the state is the full one
            const ScopeTimer timer(times_.criteria);
            const Outside o = judge_outside(model_, fmax, state_, tensors_, zone_pairs());
            if (o.breaks < model_.pairs()) {
                pairs.clear();
                throw ZoneTooSmall(o.breaks, false,
                                   "a pair outside the breaking zone is the next to break");
            }
            if (o.warn < model_.pairs())
                warned_ = o.warn;
        } else {
            pending_.back().fmax = fmax;
            if (beside_) {
                collect(false); // a violation found by the check beside the solves
                if (std::int64_t(pending_.size()) >= opt_.check_batch) {
                    collect(true); // one check at a time
                    Condensation* c1 = zone_cond().get();
                    job_ = std::async(std::launch::async, [this, c1, zone = zone_pairs(),
                                                           buffers = spare_state(),
                                                           batch = std::move(pending_)]() mutable {
                        return run_checks(std::move(batch), zone, c1, std::move(buffers));
                    });
                    pending_.clear();
                }
            } else if (std::int64_t(pending_.size()) >= opt_.check_batch) {
                check();
            }
        }
        // A pair outside the zone near its threshold in a checked solve: the zone grows in
        // place now, once every solve so far is checked (a violation among them is late).
        if (warned_ < model_.pairs()) {
            const std::size_t p = warned_;
            pairs.clear();
            check();
            warned_ = ~std::size_t(0);
            throw ZoneTooSmall(p, false, "a pair outside the breaking zone nears its threshold");
        }
    }
    return fmax > 0.0 ? fmax : 0.0;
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
    apply_face_changes();
}

bool Sla::interface_open() const {
    return qs::interface_open(model_, interface_list_);
}

} // namespace mcafrac::qs

namespace mcafrac::qs {

void write_state(const Sla& sla, double lambda, Simulation& sim) {
    write_static_state(sla.model(), sla.displacement(), sla.state(), sla.tensors(), lambda, sim);
}

} // namespace mcafrac::qs

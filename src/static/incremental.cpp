#include "static/incremental.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>

namespace mcafrac::qs {

namespace {

double dot(const std::vector<double>& a, const std::vector<double>& b) {
    double s = 0;
    for (std::size_t k = 0; k < a.size(); ++k)
        s += a[k] * b[k];
    return s;
}

Stress axpy(const Stress& a, double t, const Stress& b) {
    return {a.xx + t * b.xx, a.yy + t * b.yy, a.xy + t * b.xy, a.zz + t * b.zz};
}

} // namespace

IncrementalPath::IncrementalPath(const Simulation& sim, IncrementalOptions opt)
    : opt_(std::move(opt)), model_(sim), free_(model_), solver_(opt_.solver) {
    interface_ = sim.pr.interface;
    interface_list_ = flagged_pairs(interface_);
    const Model& md = model_.model();
    bond_stiffness_ = bond_stiffness(md);
    reg_ = bond_stiffness(md, opt_.regularization);
    const std::size_t n = model_.elements(), m = model_.pairs();
    u1_.assign(model_.dofs(), 0.0);
    const int comp = static_cast<int>(opt_.driven);
    for (const int e : opt_.driven_elements)
        u1_[3 * e + comp] = 1.0;
    u_.assign(model_.dofs(), 0.0);
    sig_.assign(m, 0.0);
    tau_.assign(m, 0.0);
    toff_.assign(m, 0.0);
    flips_.assign(m, 0);
    released_.assign(m, 0);
    spin_.assign(n, 0);
    for (std::size_t e = 0; e < n; ++e)
        spin_[e] = loose(e);
    // A rotational spring of one bond's stiffness at the element radius (N·m/m per rad).
    R_ = md.R;
    spin_stiffness_ = bond_stiffness_ * md.R * md.R;
    cur_.vol.assign(n, 0.0);
    refactorize();
    refresh();
    // The elastic stiffness and the scale of the load's right-hand side.
    const std::vector<double> b = rhs();
    std::vector<double> x;
    load_norm_ = std::sqrt(dot(b, b));
    solve(b, x);
    LinearState r;
    model_.evaluate(expand(x, 1.0), r);
    double sup = 0;
    reactions(r, k0_, sup);
}

IncrementalPath::~IncrementalPath() = default;

void IncrementalPath::refactorize() {
    SparseUpper k = assemble(model_, free_, reg_);
    for (std::int64_t c = 0; c < free_.size(); ++c) // the diagonal is the column's last entry
        if (locked(free_.global[std::size_t(c)]))
            k.val[std::size_t(k.col_ptr[std::size_t(c) + 1] - 1)] += spin_stiffness_;
    solver_.factorize(k);
    changes_since_factor_ = 0;
}

bool IncrementalPath::loose(std::size_t e) const {
    if (model_.prescribed(e) & dof_theta)
        return false;
    for (const int* it = model_.incident_begin(e); it != model_.incident_end(e); ++it)
        if (model_.bonded(std::size_t(*it)))
            return false;
    return true;
}

void IncrementalPath::change_face(std::size_t p, Face f, bool unbond) {
    std::vector<RankOne> added, removed;
    change_face_terms(model_, p, f, unbond, added, removed);
    for (const int e : {model_.pair_i(p), model_.pair_j(p)}) {
        if (spin_[std::size_t(e)] == 2)
            continue; // locked for a mechanism: stays locked
        const bool now = loose(std::size_t(e));
        if (now == bool(spin_[std::size_t(e)]))
            continue;
        spin_[std::size_t(e)] = now;
        RankOne lock;
        lock.coef = spin_stiffness_;
        lock.add(3 * e + 2, 1.0);
        (now ? added : removed).push_back(lock);
    }
    if (++changes_since_factor_ > opt_.refactor_every) {
        refactorize();
        return;
    }
    try {
        solver_.modify(added, removed, free_);
    } catch (const std::runtime_error&) {
        refactorize(); // a downdate that lost positive definiteness to round-off
    }
}

bool IncrementalPath::breakable(std::size_t p) const {
    return opt_.rule.enabled() && model_.bonded(p) && (!opt_.rule.interface_only || interface_[p]);
}

void IncrementalPath::reactions(const std::vector<double>& f, double& driven,
                                double& support) const {
    const int comp = static_cast<int>(opt_.driven);
    driven = support = 0;
    for (const int e : opt_.driven_elements)
        driven -= f[std::size_t(3 * e + comp)];
    for (const int e : opt_.support_elements)
        support += f[std::size_t(3 * e + comp)];
}

void IncrementalPath::reactions(const LinearState& s, double& driven, double& support) const {
    std::vector<double> f;
    model_.internal_forces(s, f);
    reactions(f, driven, support);
}

void IncrementalPath::refresh() {
    const std::size_t m = model_.pairs();
    cur_.sigma = sig_;
    cur_.tau = tau_;
    cur_.sigma_t.resize(m);
    cur_.tau_t.resize(m);
    stress_scale_ = 0;
    for (std::size_t p = 0; p < m; ++p) {
        const Face f = model_.face(p);
        if (released_[p] && sig_[p] >= 0)
            released_[p] = 0; // the fragment's face has separated: it may close again
        cur_.sigma_t[p] = f == Face::open ? 0.0 : sig_[p];
        cur_.tau_t[p] = f == Face::stick  ? tau_[p] - toff_[p]
                        : f == Face::slip ? model_.slip_traction(p, sig_[p])
                                          : 0.0;
        stress_scale_ = std::max(stress_scale_, std::abs(sig_[p]) + std::abs(tau_[p]));
    }
    model_.element_tensors(cur_, tensors_);
    model_.internal_forces(cur_, fint_);
    reactions(fint_, force_, support_);
}

std::vector<double> IncrementalPath::expand(const std::vector<double>& x, double drive) const {
    std::vector<double> full(model_.dofs(), 0.0);
    for (std::size_t k = 0; k < x.size(); ++k)
        full[std::size_t(free_.global[k])] = x[k];
    if (drive != 0.0)
        for (std::size_t d = 0; d < full.size(); ++d)
            full[d] += drive * u1_[d];
    return full;
}

std::vector<double> IncrementalPath::rhs() const {
    const std::int64_t nf = free_.size();
    std::vector<double> out(static_cast<std::size_t>(nf));
    if (pending_) { // the residual: K δ = f_int brings the internal forces to zero at t = 1
        for (std::int64_t k = 0; k < nf; ++k)
            out[std::size_t(k)] = fint_[std::size_t(free_.global[std::size_t(k)])];
    } else { // the load: −K u₁
        std::vector<double> ku;
        model_.apply(u1_, ku);
        for (std::int64_t k = 0; k < nf; ++k)
            out[std::size_t(k)] = -ku[std::size_t(free_.global[std::size_t(k)])];
    }
    // A locked DOF's force is reacted by its lock, not released or driven.
    for (std::int64_t k = 0; k < nf; ++k)
        if (locked(free_.global[std::size_t(k)]))
            out[std::size_t(k)] = 0.0;
    return out;
}

void IncrementalPath::apply_free(const std::vector<double>& x, std::vector<double>& ax) const {
    std::vector<double> ku;
    model_.apply(expand(x, 0.0), ku);
    ax.resize(x.size());
    for (std::size_t k = 0; k < x.size(); ++k)
        ax[k] = ku[std::size_t(free_.global[k])];
    add_locks(x, ax);
}

void IncrementalPath::solve(const std::vector<double>& b, std::vector<double>& x,
                            const std::vector<double>* guess) {
    // GCR right-preconditioned by the factor M of the symmetric part, on the full operator A
    // (Coulomb tractions of the sliding faces included): docs/quasi_static.md §3.2. From a guess
    // (the previous direction, a few faces ago) it iterates on the correction only.
    const std::size_t nf = b.size();
    x.assign(nf, 0.0);
    ++counters_.linear_solves;
    const double bn = std::sqrt(dot(b, b));
    if (bn == 0.0)
        return;
    std::vector<double> r = b, p, q;
    if (guess && guess->size() == nf) {
        x = *guess;
        apply_free(x, q);
        for (std::size_t k = 0; k < nf; ++k)
            r[k] -= q[k];
        if (std::sqrt(dot(r, r)) <= opt_.tolerance * bn)
            return;
    }
    std::vector<std::vector<double>> P, Q;
    for (int it = 0; it < opt_.max_iterations; ++it) {
        solver_.solve(r, p);
        ++counters_.iterations;
        apply_free(p, q);
        for (std::size_t j = 0; j < Q.size(); ++j) { // modified Gram–Schmidt
            const double beta = dot(Q[j], q);
            for (std::size_t k = 0; k < nf; ++k) {
                q[k] -= beta * Q[j][k];
                p[k] -= beta * P[j][k];
            }
        }
        const double qn = std::sqrt(dot(q, q));
        if (qn == 0.0)
            break;
        for (std::size_t k = 0; k < nf; ++k) {
            q[k] /= qn;
            p[k] /= qn;
        }
        const double alpha = dot(q, r);
        for (std::size_t k = 0; k < nf; ++k) {
            x[k] += alpha * p[k];
            r[k] -= alpha * q[k];
        }
        if (std::sqrt(dot(r, r)) <= opt_.tolerance * bn)
            return;
        P.push_back(p);
        Q.push_back(q);
    }
    ++counters_.unconverged;
}

bool IncrementalPath::locked(int g) const {
    return g % 3 == 2 && spin_[std::size_t(g / 3)];
}

void IncrementalPath::add_locks(const std::vector<double>& x, std::vector<double>& ax) const {
    for (std::size_t k = 0; k < x.size(); ++k) {
        const int g = free_.global[k];
        if (locked(g))
            ax[k] += spin_stiffness_ * x[k];
    }
}

double IncrementalPath::index_of(std::size_t p, const Stress& a, const Stress& b, double sigma,
                                 double tau) const {
    const Stress ps = opt_.rule.face_tensor
                          ? face_frame_stress(a, b, sigma, tau, model_.nx(p), model_.ny(p))
                          : pair_stress(a, b);
    return failure_index(ps, sigma, opt_.rule.params);
}

double IncrementalPath::index_at(std::size_t p, const LinearState& r, const std::vector<Stress>& tr,
                                 double t) const {
    const std::size_t i = std::size_t(model_.pair_i(p)), j = std::size_t(model_.pair_j(p));
    return index_of(p, axpy(tensors_[i], t, tr[i]), axpy(tensors_[j], t, tr[j]),
                    cur_.sigma_t[p] + t * r.sigma_t[p], cur_.tau_t[p] + t * r.tau_t[p]);
}

void IncrementalPath::set_contact(std::size_t p, Face f, int sign) {
    // The transmitted shear stress stays what it is: a face that sticks keeps its τ (0 when it
    // closes), a face at the edge of stick starts sliding at the same τ = ±μ|σ|.
    if (f == Face::stick)
        toff_[p] = tau_[p] - (model_.face(p) == Face::open ? 0.0 : cur_.tau_t[p]);
    if (f == Face::slip)
        model_.set_slip_sign(p, sign);
    change_face(p, f, false);
    ++counters_.face_changes;
    if (flips_[p] == 0)
        flipped_.push_back(p);
    flips_[p] = std::uint8_t(std::min(flips_[p] + 1, 255));
}

std::vector<std::tuple<std::size_t, Face, int>>
IncrementalPath::rate_changes(const LinearState& r, bool release_only) const {
    std::vector<std::tuple<std::size_t, Face, int>> out;
    const std::size_t m = model_.pairs();
    const double mu = opt_.friction;
    // Edges of a state within 10⁻⁹ of the largest stress (the event search puts a face there to
    // the last bits); rates compared with 10⁻⁶ of the largest rate: a direction's solve leaves
    // a residual of 10⁻¹⁰ of its right-hand side, which the conditioning of K (10⁵–10⁶) makes
    // an error of that order in the rates. A face that changed state twice at this point is
    // only released (opened, or set sliding) until the path moves on: a face grazing at σ = 0
    // with a normal rate at the noise level would otherwise close, slide and open for ever.
    double rate_scale = 0;
    for (std::size_t p = 0; p < m; ++p)
        if (!model_.bonded(p))
            rate_scale = std::max(rate_scale, std::abs(r.sigma[p]) + std::abs(r.tau[p]));
    const double tol = 1e-9 * stress_scale_, rtol = 1e-6 * rate_scale;
    for (std::size_t p = 0; p < m; ++p) {
        if (model_.bonded(p))
            continue;
        const double s0 = sig_[p], t0 = cur_.tau_t[p], sv = r.sigma[p], tv = r.tau[p];
        const bool tighten = !release_only && flips_[p] < 2;
        switch (model_.face(p)) {
        case Face::open:
            if (tighten && !released_[p] && s0 <= tol && sv < -rtol)
                out.emplace_back(p, Face::stick, 0);
            break;
        case Face::stick: {
            if (s0 >= -tol && sv > rtol) { // at σ = 0 and pulled
                out.emplace_back(p, Face::open, 0);
                break;
            }
            int best = 0;
            double best_rate = rtol;
            for (const int s : {1, -1})
                if (s * t0 + mu * s0 >= -tol && s * tv + mu * sv > best_rate)
                    best = s, best_rate = s * tv + mu * sv;
            if (best != 0)
                out.emplace_back(p, Face::slip, best);
            break;
        }
        case Face::slip: {
            const int s = model_.slip_sign(p);
            if (s0 >= -tol && sv > rtol)
                out.emplace_back(p, Face::open, 0);
            else if (s * tv + mu * sv < -rtol) {
                // The slip would reverse: the face sticks, or at σ = 0 (no cone) slides the
                // other way.
                if (s0 >= -tol)
                    out.emplace_back(p, Face::slip, -s);
                else if (tighten)
                    out.emplace_back(p, Face::stick, 0);
            }
            break;
        }
        }
    }
    return out;
}

IncrementalPath::Fragments IncrementalPath::fragments() const {
    // Elements joined by bonded or sticking faces; anchored: with a prescribed DOF; held: with a
    // sliding face to another fragment.
    const std::size_t n = model_.elements(), m = model_.pairs();
    Fragments f;
    f.root.resize(n);
    for (std::size_t e = 0; e < n; ++e)
        f.root[e] = int(e);
    auto find = [&](int e) {
        while (f.root[std::size_t(e)] != e)
            e = f.root[std::size_t(e)] = f.root[std::size_t(f.root[std::size_t(e)])];
        return e;
    };
    for (std::size_t p = 0; p < m; ++p)
        if (model_.face(p) == Face::stick)
            f.root[std::size_t(find(model_.pair_i(p)))] = find(model_.pair_j(p));
    for (std::size_t e = 0; e < n; ++e)
        f.root[e] = find(int(e));
    f.anchored.assign(n, 0);
    f.held.assign(n, 0);
    for (std::size_t e = 0; e < n; ++e)
        if (model_.prescribed(e))
            f.anchored[std::size_t(f.root[e])] = 1;
    for (std::size_t p = 0; p < m; ++p) {
        const int a = f.root[std::size_t(model_.pair_i(p))],
                  b = f.root[std::size_t(model_.pair_j(p))];
        if (model_.face(p) == Face::slip && a != b)
            f.held[std::size_t(a)] = f.held[std::size_t(b)] = 1;
    }
    return f;
}

void IncrementalPath::clear_free_fragments(const Fragments& f, std::vector<double>& x) const {
    for (std::size_t k = 0; k < x.size(); ++k) {
        const int r = f.root[std::size_t(free_.global[k] / 3)];
        if (!f.anchored[std::size_t(r)] && !f.held[std::size_t(r)])
            x[k] = 0.0;
    }
}

IncrementalPath::Moved IncrementalPath::most_moved(const std::vector<double>& x,
                                                   double rotation_scale) const {
    Moved m;
    for (std::size_t k = 0; k < x.size(); ++k) {
        const double v = dof_motion(x[k], free_.global[k], rotation_scale);
        if (v > m.size)
            m = {k, v};
    }
    return m;
}

int IncrementalPath::lock_mechanism(const std::vector<double>& x) {
    const auto [kmax, best] = most_moved(x, R_); // rotations times R
    const int g = free_.global[kmax];
    const std::size_t e = std::size_t(g / 3);
    if (g % 3 != 2) {
        // A translation: the sliding faces of the elements that move with it (by more than 10⁻³
        // of it), whose friction drives the mechanism, open. A lock would anchor the load to the
        // ground.
        std::vector<std::uint8_t> moving(model_.elements(), 0);
        for (std::size_t k = 0; k < x.size(); ++k)
            if (free_.global[k] % 3 != 2 && std::abs(x[k]) > kMechanismShare * best)
                moving[std::size_t(free_.global[k] / 3)] = 1;
        int opened = 0;
        for (std::size_t p = 0; p < model_.pairs(); ++p)
            if (model_.face(p) == Face::slip &&
                (moving[std::size_t(model_.pair_i(p))] || moving[std::size_t(model_.pair_j(p))])) {
                set_contact(p, Face::open, 0);
                released_[p] = 1;
                ++opened;
            }
        return opened > 0 ? 2 : 0;
    }
    if (spin_[e])
        return 0;
    spin_[e] = 2; // a rotation: locked (its moment is the lock's; no force goes to the ground)
    RankOne lock;
    lock.coef = spin_stiffness_;
    lock.add(g, 1.0);
    try {
        solver_.modify({lock}, {}, free_);
    } catch (const std::runtime_error&) {
        refactorize();
    }
    return 1;
}

bool IncrementalPath::release_fragment(const Fragments& f, const std::vector<double>& x) {
    const int frag = f.root[std::size_t(free_.global[most_moved(x, 1.0).k] / 3)];
    if (f.anchored[std::size_t(frag)] || !f.held[std::size_t(frag)])
        return false;
    for (std::size_t p = 0; p < model_.pairs(); ++p)
        if (model_.face(p) == Face::slip && (f.root[std::size_t(model_.pair_i(p))] == frag ||
                                             f.root[std::size_t(model_.pair_j(p))] == frag)) {
            set_contact(p, Face::open, 0);
            released_[p] = 1;
        }
    ++counters_.fragments;
    return true;
}

bool IncrementalPath::interface_open() const {
    return qs::interface_open(model_, interface_list_);
}

PathSegment IncrementalPath::advance(double u_limit) {
    PathSegment seg;
    seg.release = pending_;
    const double drive = pending_ ? 0.0 : 1.0;
    const double t_max = pending_ ? 1.0 : u_limit - U_;
    if (!pending_ && t_max <= 0) {
        seg.complete = true;
        return seg;
    }
    ++counters_.segments;
    if (pending_)
        ++counters_.releases;
    // The rate problem: faces at the edge of their state take the state their rates agree with.
    std::vector<double> b = rhs(), x, v;
    if (pending_ && std::sqrt(dot(b, b)) <= 1e-12 * load_norm_ * U_) {
        pending_ = false; // nothing to release (the break kept its tractions)
        seg.complete = true;
        return seg;
    }
    LinearState r;
    std::vector<std::uint8_t> stuck(model_.pairs(), 0); // faces left inconsistent by the guard
    for (int round = 0;; ++round) {
        const long failed = counters_.unconverged;
        // Warm start: the previous round's direction, or the last loading direction.
        const std::vector<double>* guess = round > 0 ? &x : pending_ ? nullptr : &load_x_;
        const std::vector<double> start = guess ? *guess : std::vector<double>{};
        solve(b, x, guess ? &start : nullptr);
        // A free fragment (all its faces open) has no load: its direction is zero, and what the
        // solve gives there is round-off amplified by the regularisation.
        const Fragments frags = fragments();
        clear_free_fragments(frags, x);
        // A mechanism: the solve fails, or a displacement (rotations times R) is 10³ times what
        // the load can do in an elastic structure (a unit driven displacement; a residual force
        // over one bond's stiffness).
        const double xmax = most_moved(x, R_).size;
        double bmax = 0;
        for (const double bi : b)
            bmax = std::max(bmax, std::abs(bi));
        const double reach = pending_ ? bmax / bond_stiffness_ : 1.0;
        const bool mechanism = counters_.unconverged > failed || xmax > kMechanismReach * reach;
        if (mechanism && release_fragment(frags, x)) {
            // The fragment it moved has come loose and falls out, which drops its tractions;
            // they are released before the path goes on.
            refresh();
            pending_ = true;
            seg.face_changes = 1;
            return seg;
        }
        const int fix = mechanism ? lock_mechanism(x) : 0;
        if (fix == 2) { // sliding faces opened: their tractions drop, released next
            ++counters_.fragments;
            refresh();
            pending_ = true;
            seg.face_changes = 1;
            return seg;
        }
        if (fix == 1) {
            ++counters_.mechanism_locks;
            b = rhs();
            continue; // the same round again, without the mechanism
        }
        v = expand(x, drive);
        model_.evaluate(v, r);
        const auto changes = rate_changes(r, 2 * round >= opt_.max_rate_rounds);
        if (changes.empty())
            break;
        if (round + 1 >= opt_.max_rate_rounds) {
            counters_.rate_violations += long(changes.size());
            for (const auto& c : changes)
                stuck[std::get<0>(c)] = 1;
            break;
        }
        for (const auto& [p, f, s] : changes)
            set_contact(p, f, s);
        ++counters_.rate_rounds;
        refresh();
        b = rhs(); // the load's right-hand side depends on the faces too
    }
    if (!pending_)
        load_x_ = x;
    std::vector<Stress> tr;
    model_.element_tensors(r, tr);
    double fv = 0, sv_support = 0;
    reactions(r, fv, sv_support);

    // The first event along u + t v, t ∈ (0, t_max].
    const std::size_t m = model_.pairs();
    const double mu = opt_.friction;
    const double inf = INFINITY;
    struct Event {
        double t;
        std::size_t p;
        Face face; ///< new face (stick/slip/open); for a break, the face it breaks to is decided
                   ///< later
        int sign;
        bool brk;
    };
    std::vector<Event> events;
    double t_first = inf;
    auto add = [&](double t, std::size_t p, Face f, int s, bool brk) {
        t = std::max(t, 0.0);
        events.push_back({t, p, f, s, brk});
        t_first = std::min(t_first, t);
    };
    for (std::size_t p = 0; p < m; ++p) {
        if (model_.bonded(p) || stuck[p])
            continue;
        const double s0 = sig_[p], t0 = cur_.tau_t[p], sv = r.sigma[p], tv = r.tau[p];
        switch (model_.face(p)) {
        case Face::open:
            if (sv < 0 && !released_[p]) {
                // A face the cycle guard keeps open closes once it is pressed by 10⁻⁶ of the
                // largest stress, at a later point (where the guard has started afresh).
                const double pressed = flips_[p] < 2 ? 0.0 : 1e-6 * stress_scale_;
                add((s0 + pressed) / -sv, p, Face::stick, 0, false);
            }
            break;
        case Face::stick:
            if (sv > 0)
                add(-s0 / sv, p, Face::open, 0, false);
            for (const int s : {1, -1}) {
                const double g0 = s * t0 + mu * s0, g1 = s * tv + mu * sv;
                if (g1 > 0)
                    add(-g0 / g1, p, Face::slip, s, false);
            }
            break;
        case Face::slip:
            if (sv > 0)
                add(-s0 / sv, p, Face::open, 0, false);
            break;
        }
    }
    // Breaks: every criterion is convex and positively homogeneous in the stress
    // (criteria.hpp), so f(Σ₀ + tΣ_v) ≤ f(Σ₀) + t f(Σ_v): no pair breaks before
    // t_lb = (1 − f₀)/f_v, and after it the first crossing of 1 is bracketed and bisected.
    struct Candidate {
        double t_lb;
        std::size_t p;
    };
    std::vector<Candidate> cand;
    for (std::size_t p = 0; p < m; ++p) {
        if (!breakable(p))
            continue;
        const double f0 = index_at(p, r, tr, 0.0);
        if (f0 >= 1.0 - opt_.tie) {
            add(0.0, p, Face::open, 0, true);
            continue;
        }
        const double fv1 = index_of(p, tr[std::size_t(model_.pair_i(p))],
                                    tr[std::size_t(model_.pair_j(p))], r.sigma_t[p], r.tau_t[p]);
        if (fv1 > 0)
            cand.push_back({(1.0 - f0) / fv1, p});
    }
    std::sort(cand.begin(), cand.end(),
              [](const Candidate& x1, const Candidate& x2) { return x1.t_lb < x2.t_lb; });
    for (const Candidate& c : cand) {
        if (c.t_lb > std::min(t_first, t_max) * (1.0 + 2 * opt_.tie))
            break;
        double lo = 0.0, hi = c.t_lb;
        const double limit = std::min(t_first, t_max) * (1.0 + 2 * opt_.tie);
        bool found = true;
        while (index_at(c.p, r, tr, hi) < 1.0) {
            lo = hi;
            hi *= 2.0;
            if (lo > limit) {
                found = false;
                break;
            }
        }
        if (!found)
            continue;
        for (int k = 0; k < 200 && hi - lo > 1e-14 * hi; ++k) {
            const double mid = 0.5 * (lo + hi);
            (index_at(c.p, r, tr, mid) < 1.0 ? lo : hi) = mid;
        }
        add(hi, c.p, Face::open, 0, true);
    }

    // Move to the event (or to the end of the segment).
    const double t = std::min(t_first, t_max);
    const bool complete = !(t_first < t_max);
    for (std::size_t d = 0; d < u_.size(); ++d)
        u_[d] += t * v[d];
    U_ += t * drive;
    work_ += drive * t * (force_ + 0.5 * t * fv);
    for (std::size_t p = 0; p < m; ++p) {
        sig_[p] += t * r.sigma[p];
        tau_[p] += t * r.tau[p];
    }
    for (std::size_t e = 0; e < cur_.vol.size(); ++e)
        cur_.vol[e] += t * r.vol[e];
    refresh();
    seg.length = t;
    seg.force_before = force_;
    seg.support_before = support_;
    // The path has moved on (beyond the tie margin): the cycle guard starts afresh.
    if (t > opt_.tie * (seg.release ? 1.0 : U_)) {
        for (const std::size_t p : flipped_)
            flips_[p] = 0;
        flipped_.clear();
    }
    if (complete) {
        seg.complete = true;
        if (pending_)
            pending_ = false; // released: equilibrium at the new states
        return seg;
    }
    // Events within the tie margin of the first happen together. Breaks of mirror-image pairs
    // differ by the solve's error in the load, so their margin in a loading segment is relative
    // to the load. A contact change made early is a jump of its traction (a face closed in
    // tension), and the rates can be large (a stiff punch, a fragment nearly loose), so the
    // margin of contact events, and of everything in a release, is relative to the step.
    const double window = t + opt_.tie * t;
    const double break_window = t + opt_.tie * (seg.release ? t : U_);
    std::sort(events.begin(), events.end(),
              [](const Event& x1, const Event& x2) { return x1.t < x2.t; });
    std::vector<std::uint8_t> done(m, 0);
    for (const Event& e : events) {
        if (e.t > (e.brk ? break_window : window) || done[e.p])
            continue;
        done[e.p] = 1;
        if (e.brk) {
            seg.broken.push_back(e.p);
            seg.broken_index.push_back(index_at(e.p, r, tr, 0.0));
        } else {
            set_contact(e.p, e.face, e.sign);
            ++seg.face_changes;
        }
    }
    // Breaks: the explicit rule (σ* = σ, τ* = τ; open if σ ≥ 0, else stick while |τ| ≤ μ|σ|).
    // A face that opens or slides drops part of its traction: the residual is released next.
    for (const std::size_t p : seg.broken) {
        const double s = sig_[p], ta = tau_[p];
        Face f = Face::open;
        if (s < 0) {
            f = std::abs(ta) <= mu * -s ? Face::stick : Face::slip;
            if (f == Face::slip)
                model_.set_slip_sign(p, ta < 0 ? -1 : 1);
        }
        toff_[p] = 0.0;
        change_face(p, f, true);
        if (f != Face::stick)
            pending_ = true;
    }
    if (!seg.broken.empty() || seg.face_changes > 0) {
        refresh();
        // A face changed within the tie margin of its edge, or closed pressed (the cycle guard),
        // leaves a small residual: released like a break's.
        if (!pending_ && residual_norm() > 1e-9 * load_norm_ * U_)
            pending_ = true;
    }
    return seg;
}

double IncrementalPath::residual_norm() const {
    double s = 0;
    for (std::int64_t k = 0; k < free_.size(); ++k) {
        const int g = free_.global[std::size_t(k)];
        if (locked(g))
            continue; // a locked DOF's force is the lock's
        s += fint_[std::size_t(g)] * fint_[std::size_t(g)];
    }
    return std::sqrt(s);
}

} // namespace mcafrac::qs

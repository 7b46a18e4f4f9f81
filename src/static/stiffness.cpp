#include "static/stiffness.hpp"

#include "core/pair_law.hpp"
#include "core/step_ops.hpp"

#include <algorithm>
#include <cmath>

namespace mcafrac::qs {

// The law's std::fma (step_ops.hpp, pair_law.hpp) is a call into libm on the baseline x86-64;
// the hot loops below are also compiled with the FMA instruction and chosen when the program
// loads. Both round once (fma is exact before its rounding), so the results are the same bits.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define MCAFRAC_FMA_CLONES __attribute__((target_clones("fma", "default")))
#else
#define MCAFRAC_FMA_CLONES
#endif

double free_face_factor(double occupancy, const LawConstants& law) {
    double vol = 0, dvol = 0, a = 0;
    ops::predictor_element(1.0, occupancy, law, vol, dvol, a);
    return vol;
}

StaticModel::StaticModel(const Simulation& sim) : model_(sim.model()) {
    n_ = sim.el.n;
    m_ = sim.pr.m;
    material_ = sim.el.material;
    prescribed_ = sim.el.prescribed;
    i_ = sim.pr.i;
    j_ = sim.pr.j;
    nx_ = sim.pr.nx;
    ny_ = sim.pr.ny;
    qi_ = sim.pr.qi;
    qj_.resize(m_);
    k_.resize(m_);
    bonded_ = sim.pr.bonded;
    face_.resize(m_);
    slip_sign_.assign(m_, 1);
    occ_.assign(n_, 0.0);
    adj_ptr_.assign(n_ + 1, 0);
    for (std::size_t p = 0; p < m_; ++p) {
        qj_[p] = sim.pr.r[p] - qi_[p];
        k_[p] = model_.pair_constants(material_[i_[p]], material_[j_[p]]);
        face_[p] = bonded_[p] ? Face::stick : Face::open;
        if (face_[p] != Face::open) {
            occ_[i_[p]] += model_.w;
            occ_[j_[p]] += model_.w;
        }
        ++adj_ptr_[i_[p] + 1];
        ++adj_ptr_[j_[p] + 1];
    }
    for (std::size_t e = 0; e < n_; ++e)
        adj_ptr_[e + 1] += adj_ptr_[e];
    adj_.resize(adj_ptr_[n_]);
    std::vector<int> fill(adj_ptr_.begin(), adj_ptr_.end() - 1);
    for (std::size_t p = 0; p < m_; ++p) { // ascending pair order per element
        adj_[fill[i_[p]]++] = int(p);
        adj_[fill[j_[p]]++] = int(p);
    }
}

void StaticModel::set_face(std::size_t p, Face f) {
    const double before = face_[p] != Face::open ? model_.w : 0.0;
    const double after = f != Face::open ? model_.w : 0.0;
    occ_[i_[p]] += after - before;
    occ_[j_[p]] += after - before;
    face_[p] = f;
}

void StaticModel::unbond(std::size_t p, Face f) {
    bonded_[p] = 0;
    set_face(p, f);
}

void StaticModel::pair_motion(const std::vector<double>& u, std::size_t p, double& dr,
                              double& dl) const {
    const int i = i_[p], j = j_[p];
    const double dx = u[3 * j] - u[3 * i], dy = u[3 * j + 1] - u[3 * i + 1];
    // Linearisation of ops::pair_motion at r = d: r_new − r ≈ n·δ, ½(r + r_new)Δφ ≈ t·δ,
    // t = (−n_y, n_x).
    dr = nx_[p] * dx + ny_[p] * dy;
    dl = -ny_[p] * dx + nx_[p] * dy - (qi_[p] * u[3 * i + 2] + qj_[p] * u[3 * j + 2]);
}

namespace {

/// Calls f(k) for every index of `list`, or for 0 … n−1 without a list.
template <class F> void for_each_index(const std::vector<int>* list, std::size_t n, F&& f) {
    if (list)
        for (const int k : *list)
            f(std::size_t(k));
    else
        for (std::size_t k = 0; k < n; ++k)
            f(k);
}

} // namespace

MCAFRAC_FMA_CLONES void StaticModel::evaluate(const std::vector<double>& u, LinearState& s,
                                              const Region* r) const {
    if (!r) {
        s.vol.assign(n_, 0.0);
        s.a.assign(n_, 0.0);
        s.sigma.resize(m_);
        s.tau.resize(m_);
        s.sigma_t.resize(m_);
        s.tau_t.resize(m_);
        s.dr.resize(m_);
        s.dl.resize(m_);
        s.theta.assign(n_, 0.0);
    } else {
        for (const int e : r->touched)
            s.theta[e] = 0.0;
    }
    // MS-PRED (total form) from the zero state: X_p = Δσ⁰, Θ_k = Σ w X_p/(2G_k) over active faces.
    for_each_index(r ? &r->kin_pairs : nullptr, m_, [&](std::size_t p) {
        pair_motion(u, p, s.dr[p], s.dl[p]);
        if (face_[p] == Face::open)
            return;
        const PairConstants& k = k_[p];
        const double wx =
            ops::predictor_term(s.dr[p], 0.0, 0.0, 0.0, k.inv_c, k.cl_i, k.cl_j, model_.w);
        s.theta[i_[p]] += wx * model_.law[material_[i_[p]]].inv_two_g;
        s.theta[j_[p]] += wx * model_.law[material_[j_[p]]].inv_two_g;
    });
    for_each_index(r ? &r->elements : nullptr, n_, [&](std::size_t e) {
        double dvol = 0;
        s.vol[e] = 0.0; // the increment from the zero state (vol is the predictor's old value)
        ops::predictor_element(s.theta[e], occ_[e], model_.law[material_[e]], s.vol[e], dvol,
                               s.a[e]);
    });
    for_each_index(r ? &r->pairs : nullptr, m_, [&](std::size_t p) {
        const PairConstants& k = k_[p];
        const BondedLaw inc =
            BondedLaw::evaluate(s.dr[p], s.dl[p], k.ci, k.cj, k.inv_c, s.a[i_[p]], s.a[j_[p]]);
        s.sigma[p] = inc.d_sigma;
        s.tau[p] = inc.d_tau;
        s.sigma_t[p] = face_[p] == Face::open ? 0.0 : inc.d_sigma;
        s.tau_t[p] = face_[p] == Face::stick  ? inc.d_tau
                     : face_[p] == Face::slip ? slip_traction(p, inc.d_sigma)
                                              : 0.0;
    });
}

MCAFRAC_FMA_CLONES void StaticModel::internal_forces(const LinearState& s, std::vector<double>& f,
                                                     const Region* r) const {
    if (!r)
        f.assign(3 * n_, 0.0);
    else
        for (const int e : r->elements)
            f[3 * e] = f[3 * e + 1] = f[3 * e + 2] = 0.0;
    for_each_index(r ? &r->pairs : nullptr, m_, [&](std::size_t p) {
        if (face_[p] == Face::open)
            return;
        const ops::FaceForce ff =
            ops::face_force(s.sigma_t[p], 0.0, s.tau_t[p], 0.0, nx_[p], ny_[p], model_.S);
        const int i = i_[p], j = j_[p];
        f[3 * i] += ff.fx;
        f[3 * i + 1] += ff.fy;
        f[3 * i + 2] += qi_[p] * ff.ft;
        f[3 * j] -= ff.fx;
        f[3 * j + 1] -= ff.fy;
        f[3 * j + 2] += qj_[p] * ff.ft;
    });
}

void StaticModel::apply(const std::vector<double>& u, std::vector<double>& ku) const {
    LinearState s;
    evaluate(u, s);
    internal_forces(s, ku);
    for (double& v : ku)
        v = -v;
}

void StaticModel::apply(const std::vector<double>& u, std::vector<double>& ku, LinearState& s,
                        const Region& r) const {
    evaluate(u, s, &r);
    internal_forces(s, ku, &r);
    for (const int e : r.elements)
        for (int c = 0; c < 3; ++c)
            ku[3 * e + c] = -ku[3 * e + c];
}

MCAFRAC_FMA_CLONES void StaticModel::element_tensors(const LinearState& s, std::vector<Stress>& out,
                                                     const Region* r) const {
    if (!r)
        out.assign(n_, Stress{});
    else
        for (const int e : r->elements)
            out[e] = Stress{};
    for_each_index(r ? &r->pairs : nullptr, m_, [&](std::size_t p) {
        if (face_[p] == Face::open)
            return;
        const ops::FaceTensor t =
            ops::face_tensor(s.sigma_t[p], s.tau_t[p], nx_[p], ny_[p], model_.w);
        for (const int e : {i_[p], j_[p]}) {
            out[e].xx += t.xx;
            out[e].yy += t.yy;
            out[e].xy += t.xy;
        }
    });
    for_each_index(r ? &r->core : nullptr, n_, [&](std::size_t e) {
        out[e].zz = model_.law[material_[e]].zz_factor * (out[e].xx + out[e].yy);
    });
}

Region StaticModel::make_region(const std::vector<std::uint8_t>& core) const {
    // Sorted, duplicate-free lists built from the region's own entries (no pass over every pair
    // or element beyond reading `core`: a region of a few sliding faces is rebuilt per round).
    Region r;
    auto sort_unique = [](std::vector<int>& v) {
        std::sort(v.begin(), v.end());
        v.erase(std::unique(v.begin(), v.end()), v.end());
    };
    auto incident_pairs = [&](const std::vector<int>& els, std::vector<int>& out) {
        for (const int e : els)
            out.insert(out.end(), incident_begin(e), incident_end(e));
        sort_unique(out);
    };
    auto endpoints = [&](const std::vector<int>& prs, std::vector<int>& out) {
        out.reserve(2 * prs.size());
        for (const int p : prs) {
            out.push_back(i_[p]);
            out.push_back(j_[p]);
        }
        sort_unique(out);
    };
    for (std::size_t e = 0; e < n_; ++e)
        if (core[e])
            r.core.push_back(int(e));
    incident_pairs(r.core, r.pairs);
    endpoints(r.pairs, r.elements);
    // An isolated core element has no pair but is its own endpoint.
    r.elements.insert(r.elements.end(), r.core.begin(), r.core.end());
    sort_unique(r.elements);
    incident_pairs(r.elements, r.kin_pairs);
    endpoints(r.kin_pairs, r.touched);
    return r;
}

double StaticModel::failure_index(const LinearState& s, const std::vector<Stress>& tensors,
                                  std::size_t p, const FractureRule& rule) const {
    const Stress& a = tensors[i_[p]];
    const Stress& b = tensors[j_[p]];
    const Stress t = rule.face_tensor
                         ? face_frame_stress(a, b, s.sigma_t[p], s.tau_t[p], nx_[p], ny_[p])
                         : pair_stress(a, b);
    return mcafrac::failure_index(t, s.sigma_t[p], rule.params);
}

int StaticModel::pair_terms(std::size_t p, RankOne out[2]) const {
    if (face_[p] == Face::open)
        return 0;
    const int i = i_[p], j = j_[p];
    const double coef = model_.S * k_[p].inv_c; // S/C_p
    RankOne& r = out[0];
    r = RankOne{};
    r.coef = coef;
    r.add(3 * i, -nx_[p]);
    r.add(3 * i + 1, -ny_[p]);
    r.add(3 * j, nx_[p]);
    r.add(3 * j + 1, ny_[p]);
    if (face_[p] != Face::stick)
        return 1;
    RankOne& l = out[1];
    l = RankOne{};
    l.coef = coef;
    l.add(3 * i, ny_[p]);
    l.add(3 * i + 1, -nx_[p]);
    l.add(3 * i + 2, -qi_[p]);
    l.add(3 * j, -ny_[p]);
    l.add(3 * j + 1, nx_[p]);
    l.add(3 * j + 2, -qj_[p]);
    return 2;
}

int StaticModel::element_terms(std::size_t k, RankOne out[1]) const {
    const LawConstants& law = model_.law[material_[k]];
    if (law.lambda_eff == 0.0)
        return 0;
    RankOne& h = out[0];
    h = RankOne{};
    // h_k = Σ b_r,p/C_p over the active faces: the entry of element k accumulates, the
    // neighbours' entries are distinct.
    double hx = 0, hy = 0;
    for (const int* it = incident_begin(k); it != incident_end(k); ++it) {
        const int p = *it;
        if (face_[p] == Face::open)
            continue;
        const double g = k_[p].inv_c;
        const int other = i_[p] == int(k) ? j_[p] : i_[p];
        const double sgn = i_[p] == int(k) ? 1.0 : -1.0; // b_r: −n at i, +n at j
        hx -= sgn * g * nx_[p];
        hy -= sgn * g * ny_[p];
        h.add(3 * other, sgn * g * nx_[p]);
        h.add(3 * other + 1, sgn * g * ny_[p]);
    }
    if (h.size == 0)
        return 0;
    h.add(3 * int(k), hx);
    h.add(3 * int(k) + 1, hy);
    const double wg = model_.w * law.inv_two_g;
    h.coef = model_.V * law.lambda_eff * wg * wg * free_face_factor(occ_[k], law);
    return 1;
}

std::vector<int> flagged_pairs(const std::vector<std::uint8_t>& flags) {
    std::vector<int> out;
    for (std::size_t p = 0; p < flags.size(); ++p)
        if (flags[p])
            out.push_back(int(p));
    return out;
}

bool interface_open(const StaticModel& m, const std::vector<int>& interface_pairs) {
    for (const int p : interface_pairs)
        if (m.bonded(std::size_t(p)) || m.face(std::size_t(p)) != Face::open)
            return false;
    return !interface_pairs.empty();
}

void change_face_terms(StaticModel& m, std::size_t p, Face f, bool unbond,
                       std::vector<RankOne>& added, std::vector<RankOne>& removed) {
    // Only the pair's own springs and the many-body terms of its two elements depend on its state.
    auto collect = [&](std::vector<RankOne>& out) {
        RankOne t[2];
        for (int k = 0, n = m.pair_terms(p, t); k < n; ++k)
            out.push_back(t[k]);
        for (const int e : {m.pair_i(p), m.pair_j(p)})
            for (int k = 0, n = m.element_terms(std::size_t(e), t); k < n; ++k)
                out.push_back(t[k]);
    };
    collect(removed);
    if (unbond)
        m.unbond(p, f);
    else
        m.set_face(p, f);
    collect(added);
    // Terms the change leaves as they were (a closed face that starts or stops sliding keeps its
    // normal spring and its elements' many-body terms) would be added and removed again:
    // dropped, which is exact and saves their updates.
    for (std::size_t a = 0; a < removed.size();) {
        const auto same = std::find_if(added.begin(), added.end(), [&](const RankOne& t) {
            const RankOne& o = removed[a];
            return t.coef == o.coef && t.size == o.size &&
                   std::equal(t.dof, t.dof + t.size, o.dof) &&
                   std::equal(t.val, t.val + t.size, o.val);
        });
        if (same == added.end()) {
            ++a;
            continue;
        }
        added.erase(same);
        removed.erase(removed.begin() + std::ptrdiff_t(a));
    }
}

void write_static_state(const StaticModel& m, const std::vector<double>& u, const LinearState& s,
                        const std::vector<Stress>& t, double lambda, Simulation& sim) {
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

std::vector<std::vector<int>> StaticModel::coupling(const std::vector<std::uint8_t>* only) const {
    auto neighbours = [&](std::size_t e) {
        std::vector<int> nb{int(e)};
        for (const int* it = incident_begin(e); it != incident_end(e); ++it)
            nb.push_back(i_[*it] == int(e) ? j_[*it] : i_[*it]);
        return nb;
    };
    std::vector<std::vector<int>> out(n_);
    for (std::size_t e = 0; e < n_; ++e) {
        if (only && !(*only)[e])
            continue;
        auto& c = out[e];
        for (const int k : neighbours(e)) {
            const auto nk = neighbours(std::size_t(k));
            c.insert(c.end(), nk.begin(), nk.end());
        }
        std::sort(c.begin(), c.end());
        c.erase(std::unique(c.begin(), c.end()), c.end());
    }
    return out;
}

} // namespace mcafrac::qs

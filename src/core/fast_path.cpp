#include "core/fast_path.hpp"

#include "core/step_ops.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace mcafrac {

namespace {

int thread_id() {
#ifdef _OPENMP
    return omp_get_thread_num();
#else
    return 0;
#endif
}

/// Iterations (elements or pairs) a thread takes at a time from a loop of n: at most 2048, and
/// at least 8 chunks per thread. Dynamic scheduling, because the threads of a virtual machine
/// do not run at equal speeds; every iteration's result is independent of the thread that
/// computes it, so the results depend neither on the schedule nor on the chunk size.
[[maybe_unused]] long chunk(std::size_t n, int threads) {
    const long per = static_cast<long>(n) / (8L * threads);
    return std::clamp(per, 16L, 2048L);
}

/// Signed loop bound for OpenMP.
long count(std::size_t n) {
    return static_cast<long>(n);
}

} // namespace

int FastPath::default_threads() {
#ifdef _OPENMP
    return std::getenv("OMP_NUM_THREADS") != nullptr ? omp_get_max_threads() : 1;
#else
    return 1;
#endif
}

void FastPath::set_threads(int threads) {
    threads_ = threads > 0 ? threads : default_threads();
#ifndef _OPENMP
    threads_ = 1;
#endif
    if (thread_breaks_.size() < static_cast<std::size_t>(threads_))
        thread_breaks_.resize(static_cast<std::size_t>(threads_));
}

void FastPath::build(const Model& model, const ElementStore& el, const PairStore& pr) {
    n_ = el.n;
    m_ = pr.m;
    const std::size_t nm = model.law.size();
    if (nm * nm > 65536)
        throw std::invalid_argument("fast path: more than 256 materials");
    class_constants_.resize(nm * nm);
    for (std::size_t a = 0; a < nm; ++a)
        for (std::size_t b = 0; b < nm; ++b)
            class_constants_[a * nm + b] =
                model.pair_constants(static_cast<int>(a), static_cast<int>(b));
    pair_class_.resize(m_);
    for (std::size_t p = 0; p < m_; ++p)
        pair_class_[p] =
            static_cast<std::uint16_t>(el.material[pr.i[p]] * nm + el.material[pr.j[p]]);
    // Adjacency: each element's incident pairs in ascending pair order, which is the order in
    // which the reference loops add them into the element.
    adj_begin_.assign(n_ + 1, 0);
    for (std::size_t p = 0; p < m_; ++p) {
        ++adj_begin_[pr.i[p] + 1];
        ++adj_begin_[pr.j[p] + 1];
    }
    for (std::size_t e = 0; e < n_; ++e)
        adj_begin_[e + 1] += adj_begin_[e];
    adj_.resize(2 * m_);
    std::vector<int> fill(adj_begin_.begin(), adj_begin_.end() - 1);
    for (std::size_t p = 0; p < m_; ++p) {
        const auto code = static_cast<std::uint32_t>(p) << 1;
        adj_[fill[pr.i[p]]++] = code;
        adj_[fill[pr.j[p]]++] = code | 1u;
    }
    inv_mass_.resize(n_);
    inv_inertia_.resize(n_);
    for (std::size_t e = 0; e < n_; ++e) {
        inv_mass_[e] = 1.0 / el.mass[e];
        inv_inertia_[e] = 1.0 / el.inertia[e];
    }
    wx_.assign(m_, 0.0);
    q_.assign(n_, 0.0);
    counts_.assign(m_, 0);
    thread_breaks_.resize(static_cast<std::size_t>(threads_));
}

std::size_t FastPath::memory_bytes() const {
    std::size_t b =
        adj_begin_.capacity() * sizeof(int) + adj_.capacity() * sizeof(std::uint32_t) +
        pair_class_.capacity() * sizeof(std::uint16_t) +
        class_constants_.capacity() * sizeof(PairConstants) +
        (inv_mass_.capacity() + inv_inertia_.capacity() + wx_.capacity() + q_.capacity()) *
            sizeof(double) +
        counts_.capacity();
    for (const auto& t : thread_breaks_)
        b += t.capacity() * sizeof(BreakEvent);
    return b;
}

void FastPath::kick_drift(ElementStore& el, double dt, double mass_damping) const {
    const double h = 0.5 * dt;
    const double keep = mass_damping > 0 ? std::exp(-mass_damping * h) : 1.0;
    double* __restrict x = el.x.data();
    double* __restrict y = el.y.data();
    double* __restrict th = el.theta.data();
    double* __restrict vx = el.vx.data();
    double* __restrict vy = el.vy.data();
    double* __restrict om = el.omega.data();
    const double* __restrict fx = el.fx.data();
    const double* __restrict fy = el.fy.data();
    const double* __restrict tq = el.torque.data();
    const double* __restrict im = inv_mass_.data();
    const double* __restrict ij = inv_inertia_.data();
#pragma omp parallel for schedule(dynamic, chunk(n_, threads_))                                    \
    num_threads(threads_) if (parallel())
    for (long e = 0; e < count(n_); ++e) {
        vx[e] = ops::kick(vx[e], fx[e], im[e], h, keep);
        vy[e] = ops::kick(vy[e], fy[e], im[e], h, keep);
        om[e] = ops::kick(om[e], tq[e], ij[e], h, keep);
        x[e] += dt * vx[e];
        y[e] += dt * vy[e];
        th[e] += dt * om[e];
    }
}

void FastPath::half_kick(ElementStore& el, double dt, double mass_damping) const {
    const double h = 0.5 * dt;
    const double keep = mass_damping > 0 ? std::exp(-mass_damping * h) : 1.0;
    double* __restrict vx = el.vx.data();
    double* __restrict vy = el.vy.data();
    double* __restrict om = el.omega.data();
    const double* __restrict fx = el.fx.data();
    const double* __restrict fy = el.fy.data();
    const double* __restrict tq = el.torque.data();
    const double* __restrict im = inv_mass_.data();
    const double* __restrict ij = inv_inertia_.data();
#pragma omp parallel for schedule(dynamic, chunk(n_, threads_))                                    \
    num_threads(threads_) if (parallel())
    for (long e = 0; e < count(n_); ++e) {
        vx[e] = ops::kick(vx[e], fx[e], im[e], h, keep);
        vy[e] = ops::kick(vy[e], fy[e], im[e], h, keep);
        om[e] = ops::kick(om[e], tq[e], ij[e], h, keep);
    }
}

void FastPath::kinematics(const Box& box, const Model& model, ElementStore& el, PairStore& pr) {
    const int* __restrict pi = pr.i.data();
    const int* __restrict pj = pr.j.data();
    const double* __restrict x = el.x.data();
    const double* __restrict y = el.y.data();
    const double* __restrict th = el.theta.data();
    const double* __restrict th_old = el.theta_old.data();
    const double* __restrict vol = el.vol.data();
    double* __restrict r = pr.r.data();
    double* __restrict nx = pr.nx.data();
    double* __restrict ny = pr.ny.data();
    const double* __restrict qi = pr.qi.data();
    const double* __restrict sigma = pr.sigma.data();
    const std::uint8_t* __restrict bonded = pr.bonded.data();
    double* __restrict dr = pr.dr.data();
    double* __restrict dl = pr.dl.data();
    double* __restrict wx = wx_.data();
    std::uint8_t* __restrict counts = counts_.data();
    const std::uint16_t* __restrict cls = pair_class_.data();
    const PairConstants* __restrict table = class_constants_.data();
    const double w = model.w;
    const bool periodic = box.periodic_x || box.periodic_y;
    // Scalar on purpose: vectorised variants (sqrt and 1/r in a separate vector loop, or the
    // Δφ series in every lane with atan2 fixed up afterwards) measured slower on the reference
    // machine (docs/performance.md).
#pragma omp parallel for schedule(dynamic, chunk(m_, threads_))                                    \
    num_threads(threads_) if (parallel())
    for (long p = 0; p < count(m_); ++p) {
        const int i = pi[p], j = pj[p];
        double dx = x[j] - x[i], dy = y[j] - y[i];
        if (periodic) {
            const Vec2 d = box.delta({x[i], y[i]}, {x[j], y[j]});
            dx = d.x;
            dy = d.y;
        }
        const ops::PairMotion mo = ops::pair_motion(dx, dy, r[p], nx[p], ny[p], qi[p],
                                                    th[i] - th_old[i], th[j] - th_old[j]);
        dr[p] = mo.dr;
        dl[p] = mo.dl;
        r[p] = mo.r_new;
        nx[p] = mo.nx;
        ny[p] = mo.ny;
        const PairConstants& c = table[cls[p]];
        wx[p] = ops::predictor_term(mo.dr, sigma[p], vol[i], vol[j], c.inv_c, c.cl_i, c.cl_j, w);
        counts[p] = ops::predictor_counts(mo.dr, sigma[p], bonded[p] != 0, c.inv_c);
    }
}

void FastPath::mean_stress(const Model& model, ElementStore& el) const {
    const int* __restrict begin = adj_begin_.data();
    const std::uint32_t* __restrict adj = adj_.data();
    const double* __restrict wx = wx_.data();
    const std::uint8_t* __restrict counts = counts_.data();
    const int* __restrict material = el.material.data();
    const double* __restrict th = el.theta.data();
    double* __restrict th_old = el.theta_old.data();
    double* __restrict vol = el.vol.data();
    double* __restrict dvol = el.dvol.data();
    double* __restrict a = el.a.data();
    double* __restrict occ = el.occupancy.data();
    const LawConstants* __restrict law = model.law.data();
    const double w = model.w;
#pragma omp parallel for schedule(dynamic, chunk(n_, threads_))                                    \
    num_threads(threads_) if (parallel())
    for (long e = 0; e < count(n_); ++e) {
        const LawConstants& l = law[material[e]];
        double sum = 0.0, o = 0.0;
        for (int k = begin[e]; k < begin[e + 1]; ++k) {
            const std::uint32_t p = adj[k] >> 1;
            if (counts[p]) {
                sum += wx[p] * l.inv_two_g;
                o += w;
            }
        }
        ops::predictor_element(sum, o, l, vol[e], dvol[e], a[e]);
        occ[e] = o;
        th_old[e] = th[e];
    }
}

void FastPath::pair_update(const Model& model, double dt, const ElementStore& el, PairStore& pr) {
    const int* __restrict pi = pr.i.data();
    const int* __restrict pj = pr.j.data();
    const double* __restrict a = el.a.data();
    const double* __restrict dr = pr.dr.data();
    const double* __restrict dl = pr.dl.data();
    const double* __restrict eta = pr.eta.data();
    const std::uint8_t* __restrict bonded = pr.bonded.data();
    double* __restrict sigma = pr.sigma.data();
    double* __restrict tau = pr.tau.data();
    double* __restrict sv = pr.sigma_v.data();
    double* __restrict tv = pr.tau_v.data();
    double* __restrict qi = pr.qi.data();
    const std::uint16_t* __restrict cls = pair_class_.data();
    const PairConstants* __restrict table = class_constants_.data();
    const double visc_scale = 1.0 / (dt * model.d);
    const double friction = model.friction;
#pragma omp parallel for schedule(dynamic, chunk(m_, threads_))                                    \
    num_threads(threads_) if (parallel())
    for (long p = 0; p < count(m_); ++p)
        ops::pair_stress_update(dr[p], dl[p], a[pi[p]], a[pj[p]], table[cls[p]], eta[p], visc_scale,
                                friction, bonded[p] != 0, sigma[p], tau[p], sv[p], tv[p], qi[p]);
}

void FastPath::tensors_forces(const Model& model, const FractureRule& rule, ElementStore& el,
                              const PairStore& pr) {
    const int* __restrict begin = adj_begin_.data();
    const std::uint32_t* __restrict adj = adj_.data();
    const std::uint8_t* __restrict bonded = pr.bonded.data();
    const double* __restrict sigma = pr.sigma.data();
    const double* __restrict tau = pr.tau.data();
    const double* __restrict sv = pr.sigma_v.data();
    const double* __restrict tv = pr.tau_v.data();
    const double* __restrict nx = pr.nx.data();
    const double* __restrict ny = pr.ny.data();
    const double* __restrict r = pr.r.data();
    const double* __restrict qi = pr.qi.data();
    const int* __restrict material = el.material.data();
    double* __restrict sxx = el.sxx.data();
    double* __restrict syy = el.syy.data();
    double* __restrict sxy = el.sxy.data();
    double* __restrict szz = el.szz.data();
    double* __restrict fx = el.fx.data();
    double* __restrict fy = el.fy.data();
    double* __restrict tq = el.torque.data();
    double* __restrict q = q_.data();
    const LawConstants* __restrict law = model.law.data();
    const double w = model.w, S = model.S;
    bound_ = von_mises_bound(rule);
    const bool bound = bound_ > 0;
    const double q_safe = bound_;
    bool hot = false;
#pragma omp parallel for schedule(dynamic, chunk(n_, threads_)) reduction(||                       \
                                                                          : hot)                   \
    num_threads(threads_) if (parallel())
    for (long e = 0; e < count(n_); ++e) {
        double xx = 0.0, yy = 0.0, xy = 0.0, sx = 0.0, sy = 0.0, sm = 0.0;
        for (int k = begin[e]; k < begin[e + 1]; ++k) {
            const std::uint32_t code = adj[k], p = code >> 1;
            if (!ops::face_active(bonded[p] != 0, sigma[p]))
                continue;
            const ops::FaceTensor t = ops::face_tensor(sigma[p], tau[p], nx[p], ny[p], w);
            xx += t.xx;
            yy += t.yy;
            xy += t.xy;
            const ops::FaceForce f =
                ops::face_force(sigma[p], sv[p], tau[p], tv[p], nx[p], ny[p], S);
            if (code & 1u) { // e is j: −F, lever arm q_j = r − q_i
                sx -= f.fx;
                sy -= f.fy;
                sm += (r[p] - qi[p]) * f.ft;
            } else {
                sx += f.fx;
                sy += f.fy;
                sm += qi[p] * f.ft;
            }
        }
        const double zz = law[material[e]].zz_factor * (xx + yy);
        sxx[e] = xx;
        syy[e] = yy;
        sxy[e] = xy;
        szz[e] = zz;
        fx[e] = sx;
        fy[e] = sy;
        tq[e] = sm;
        if (bound) {
            q[e] = ops::von_mises_sq(xx, yy, xy, zz);
            hot = hot || !(q[e] < q_safe); // NaN counts as hot
        }
    }
    any_hot_ = hot;
}

double FastPath::von_mises_bound(const FractureRule& rule) {
    const double Y = rule.params.tensile_strength;
    if (rule.params.kind != CriterionKind::von_mises || rule.face_tensor || !std::isfinite(Y) ||
        !(Y > 0))
        return 0.0;
    return (0.99 * Y) * (0.99 * Y);
}

void FastPath::criteria(const FractureRule& rule, const ElementStore& el, const PairStore& pr,
                        std::vector<BreakEvent>& out) {
    if (!rule.enabled())
        return;
    // von Mises on the pair tensor Σ = ½(σ̄_i + σ̄_j): f = √q(Σ)/Y with q = von_mises_sq, a
    // positive semi-definite quadratic form, so q(Σ) ≤ ½(q(σ̄_i) + q(σ̄_j)). The gather has
    // stored q per element; a pair with ½(q_i + q_j) < (0.99 Y)² has f < 1 beyond any rounding,
    // and when no element reaches (0.99 Y)² no pair can break. The exact index (the shared
    // evaluator, as in the reference) is computed for the other pairs, so the breaking pairs and
    // their indices are those of the reference.
    const bool bound = bound_ > 0 && bound_ == von_mises_bound(rule);
    if (bound && !any_hot_)
        return;
    if (thread_breaks_.size() < static_cast<std::size_t>(threads_))
        thread_breaks_.resize(static_cast<std::size_t>(threads_));
    const int* __restrict pi = pr.i.data();
    const int* __restrict pj = pr.j.data();
    const std::uint8_t* __restrict bonded = pr.bonded.data();
    const std::uint8_t* __restrict interface = pr.interface.data();
    const double* __restrict sigma = pr.sigma.data();
    const double* __restrict tau = pr.tau.data();
    const double* __restrict nx = pr.nx.data();
    const double* __restrict ny = pr.ny.data();
    const double* __restrict sxx = el.sxx.data();
    const double* __restrict syy = el.syy.data();
    const double* __restrict sxy = el.sxy.data();
    const double* __restrict szz = el.szz.data();
    const double* __restrict q = q_.data();
    const double q_safe = bound_;
    int used = 1;
#pragma omp parallel num_threads(threads_) if (parallel())
    {
        std::vector<BreakEvent>& buf = thread_breaks_[thread_id()];
        buf.clear();
#ifdef _OPENMP
#pragma omp single
        used = omp_get_num_threads();
#endif
#pragma omp for schedule(dynamic, chunk(m_, threads_))
        for (long p = 0; p < count(m_); ++p) {
            if (!bonded[p] || (rule.interface_only && !interface[p]))
                continue;
            const int i = pi[p], j = pj[p];
            if (bound && 0.5 * (q[i] + q[j]) < q_safe)
                continue;
            const Stress si{sxx[i], syy[i], sxy[i], szz[i]};
            const Stress sj{sxx[j], syy[j], sxy[j], szz[j]};
            const Stress t = rule.face_tensor
                                 ? face_frame_stress(si, sj, sigma[p], tau[p], nx[p], ny[p])
                                 : pair_stress(si, sj);
            const double f = failure_index(t, sigma[p], rule.params);
            if (f >= 1.0)
                buf.push_back({static_cast<int>(p), f});
        }
    }
    // The threads' lists, merged and sorted: pair order whatever the number of threads and the
    // schedule (each pair appears once).
    const std::size_t first = out.size();
    for (int t = 0; t < used; ++t)
        out.insert(out.end(), thread_breaks_[t].begin(), thread_breaks_[t].end());
    std::sort(out.begin() + static_cast<long>(first), out.end(),
              [](const BreakEvent& a, const BreakEvent& b) { return a.pair < b.pair; });
}

} // namespace mcafrac

#include "core/fast_path.hpp"

#include "core/step_ops.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string_view>

#ifdef _OPENMP
#include <omp.h>
#endif

// The kernels below are written once, as always-inline bodies, and instantiated for three
// instruction sets with GCC's target attribute; build() picks one set through a table of function
// pointers. Without GCC on x86-64 only the generic set exists.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define MCAFRAC_MULTI_ISA 1
#define MCAFRAC_INLINE [[gnu::always_inline]] inline
#else
#define MCAFRAC_MULTI_ISA 0
#define MCAFRAC_INLINE inline
#endif

namespace mcafrac {

// ---- Arguments of the kernels (plain pointers into the stores and the fast path's arrays) ----

struct FastPath::KickArgs {
    double *x, *y, *th, *vx, *vy, *om;
    const double *fx, *fy, *tq, *im, *ij;
    double h, keep, dt;
};

struct FastPath::KinArgs {
    const int *pi, *pj;
    const double *x, *y, *th, *th_old, *vol;
    double *r, *nx, *ny;
    const double *qi, *sigma;
    const std::uint8_t* bonded;
    double *dr_out, *dl_out; ///< pr.dr, pr.dl, or null (not recorded)
    /// The committed geometry r, n is read from the store, or, with old_from_positions,
    /// recomputed from the positions of the last commit xp, yp; it is written to the work
    /// arrays, and to the store too with store_geom.
    const double *xp, *yp;
    bool old_from_positions, store_geom;
    const std::uint16_t* cls;
    const PairConstants* table;
    double w;
    const Box* box;
    const int* indexed;
    /// Per pair segment (index from `segments`): 1 if the run's pairs are all bonded (set here).
    std::uint8_t* run_bonded;
    const FastPath::PairSegment* segments;
};

struct FastPath::UpdateArgs {
    const int *pi, *pj;
    const double* eta; ///< a comes from the element work arrays
    double *sigma, *tau, *qi;
    double *sv_out, *tv_out; ///< pr.sigma_v, pr.tau_v, or null (not recorded)
    const std::uint16_t* cls;
    const PairConstants* table;
    double visc_scale, friction;
    double w, S; ///< Model::w, Model::S (face terms)
    const int* indexed;
    const std::uint8_t* run_bonded; ///< per pair segment, set by the kinematics (KinArgs)
    const FastPath::PairSegment* segments;
};

struct FastPath::GatherArgs {
    const LawConstants* law;
    /// Indexed element segments: element seg.ix + t has faces ix_face[ix_begin[x] ..
    /// ix_begin[x + 1]) and material ix_law[x] (FastPath::ix_begin_ …).
    const int* ix_begin;
    const FastPath::IndexedFace* ix_face;
    const int* ix_law;
    const FastPath::SubRange* subs; ///< the sub-ranges of the element runs (FastPath::sub_ranges_)
    // mean_stress
    const double* th;
    double *th_old, *vol, *dvol, *a, *occ; ///< dvol, a: el.dvol, el.a, or null (not recorded)
    /// occ null (fields not stored): the occupancy goes to occ_out only for a segment with an
    /// element whose faces do not all count (occupancy ≠ occ_full[degree]).
    double* occ_out;
    const double* occ_full;
    /// xp, yp = x, y (the positions of this step's commit) when set (FastPath::xp_, yp_).
    const double *x, *y;
    double *xp, *yp;
    // tensors_forces (from the face terms in the work arrays)
    double *sxx, *syy, *sxy, *szz, *fx, *fy, *tq; ///< sxx … szz null: σ̄ not stored
    bool bound;
    double q_safe;
};

/// Double work arrays per slot (PairWork).
constexpr int work_doubles = 7;
/// Elements per block of the fused sweep (segments never cross a block boundary).
constexpr int block_elements = 384;

/// The work arrays of one block's pairs (FastPath::work_d_, work_i_). The kinematics writes
/// Δr, Δl, the predictor's terms, r, n and the bonded flags; the mean-stress gather reads the
/// predictor's terms; the pair update reads Δr, Δl, r, n and the flags of a pair and writes its
/// face terms (ops::face_terms) in the place of the seven doubles (no later item reads them),
/// which keeps the ring small; the tensors-and-forces gather reads the face terms.
struct FastPath::PairWork {
    double *dr, *dl;
    double *wx, *cw;        ///< predictor: w·X and w when the face counts, both 0 when it does not
    double *rn, *nxn, *nyn; ///< the step's r, n (committed)
    /// Face terms, in the arrays of dr, dl, wx, cw, rn, nxn, nyn (in this order).
    double *fx, *fy, *txx, *tyy, *txy, *mi, *mj;
    std::int64_t* bonded;
    /// a = λ_eff Δϑ of the elements of the block (block_elements entries, element e at
    /// e mod block_elements): written by the mean-stress gather, read by the pair update.
    double* a;
};

/// Where the work arrays of each block are, for one thread.
struct FastPath::WorkMap {
    double* d;
    std::int64_t* i;
    double* e;       ///< the element work arrays (block_elements per slot)
    long P;          ///< entries per array and slot
    const int* slot; ///< block_slot_: own slot ≥ 0, or −1 − (block mod ring)
    int ring, base;  ///< ring slots per thread, this thread's first ring slot
    /// The slot of a block's work arrays.
    long slot_of(int block) const {
        const int own = slot[block]; // −1 − (block mod ring) for the blocks of the ring
        return own >= 0 ? own : base - 1 - own;
    }
    /// The first work array (Δr, then fx) of a block; array c is at + c·P.
    double* pairs(int block) const { return d + slot_of(block) * work_doubles * P; }
    PairWork at(int block) const {
        const long s = slot_of(block);
        double* x = d + s * work_doubles * P;
        double* A[work_doubles];
        for (int k = 0; k < work_doubles; ++k)
            A[k] = x + k * P;
        return {A[0], A[1], A[2], A[3], A[4], A[5], A[6],      A[0],
                A[1], A[2], A[3], A[4], A[5], A[6], i + s * P, e + s * block_elements};
    }
};

/// The interior of a hex lattice (build_lattice's pair order): an element is the j of at most
/// 3 pairs, so a block's pairs fill at most hex_stride entries of each work array (work_p_ is
/// rounded up to it), and a degree-6 element's slots 0, 2, 4 are those where it is the j.
constexpr long hex_stride = 3 * block_elements;
constexpr int hex_side = 0b010101;

/// block_elements zeros: the predictor terms of an unused slot of an element run.
alignas(64) constexpr double zeros[block_elements] = {};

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

/// Longest indexed pair segment.
constexpr int max_segment = 1024;
/// Shortest run worth a vector loop; shorter ones join indexed segments.
constexpr int min_run = 8;

using PairSegment = FastPath::PairSegment;
using ElementSegment = FastPath::ElementSegment;

using KickArgs = FastPath::KickArgs;
using KinArgs = FastPath::KinArgs;
using UpdateArgs = FastPath::UpdateArgs;
using GatherArgs = FastPath::GatherArgs;
using PairWork = FastPath::PairWork;
using WorkMap = FastPath::WorkMap;
using IndexedFace = FastPath::IndexedFace;

// ---- Kernel bodies ----

/// Half kick of elements [e0, e1), with the drift when `drift` (kick_drift) or alone (kick_bc);
/// 1/m and 1/J per element or, without PerElement, im_run and ij_run for all.
template <bool PerElement>
MCAFRAC_INLINE void kick_range(const KickArgs& k, long e0, long e1, bool drift, double im_run,
                               double ij_run) {
    double* __restrict vx = k.vx;
    double* __restrict vy = k.vy;
    double* __restrict om = k.om;
    const double* __restrict fx = k.fx;
    const double* __restrict fy = k.fy;
    const double* __restrict tq = k.tq;
    const double* __restrict im = k.im;
    const double* __restrict ij = k.ij;
    const double h = k.h, keep = k.keep, dt = k.dt;
    auto kick = [&](long e) {
        const double im_e = PerElement ? im[e] : im_run, ij_e = PerElement ? ij[e] : ij_run;
        vx[e] = ops::kick(vx[e], fx[e], im_e, h, keep);
        vy[e] = ops::kick(vy[e], fy[e], im_e, h, keep);
        om[e] = ops::kick(om[e], tq[e], ij_e, h, keep);
    };
    if (!drift) {
#pragma omp simd
        for (long e = e0; e < e1; ++e)
            kick(e);
        return;
    }
    double* __restrict x = k.x;
    double* __restrict y = k.y;
    double* __restrict th = k.th;
#pragma omp simd
    for (long e = e0; e < e1; ++e) {
        kick(e);
        x[e] = ops::drift(x[e], vx[e], dt);
        y[e] = ops::drift(y[e], vy[e], dt);
        th[e] = ops::drift(th[e], om[e], dt);
    }
}

/// The kick of an element segment: its masses and inertias from the segment when they are
/// uniform in it (no per-element loads).
MCAFRAC_INLINE void kick_body(const KickArgs& k, const ElementSegment& seg, bool drift) {
    const long e0 = seg.e0, e1 = seg.e0 + seg.len;
    if (seg.mass_uniform)
        kick_range<false>(k, e0, e1, drift, seg.inv_mass, seg.inv_inertia);
    else
        kick_range<true>(k, e0, e1, drift, 0.0, 0.0);
}

/// Kinematics of one pair through the indices (indexed segments, periodic boxes); its work
/// values go to index s of w.
inline void kinematics_pair(const KinArgs& k, long p, bool periodic, const PairWork& w, long s) {
    const int i = k.pi[p], j = k.pj[p];
    double dx = k.x[j] - k.x[i], dy = k.y[j] - k.y[i];
    if (periodic) {
        const Vec2 d = k.box->delta({k.x[i], k.y[i]}, {k.x[j], k.y[j]});
        dx = d.x;
        dy = d.y;
    }
    double r0, nx0, ny0;
    if (k.old_from_positions) {
        double ox = k.xp[j] - k.xp[i], oy = k.yp[j] - k.yp[i];
        if (periodic) {
            const Vec2 d = k.box->delta({k.xp[i], k.yp[i]}, {k.xp[j], k.yp[j]});
            ox = d.x;
            oy = d.y;
        }
        ops::pair_axis(ox, oy, r0, nx0, ny0);
    } else {
        r0 = k.r[p], nx0 = k.nx[p], ny0 = k.ny[p];
    }
    const ops::PairMotion mo = ops::pair_motion(dx, dy, r0, nx0, ny0, k.qi[p],
                                                k.th[i] - k.th_old[i], k.th[j] - k.th_old[j]);
    w.dr[s] = mo.dr;
    w.dl[s] = mo.dl;
    w.rn[s] = mo.r_new;
    w.nxn[s] = mo.nx;
    w.nyn[s] = mo.ny;
    if (k.store_geom) {
        k.r[p] = mo.r_new;
        k.nx[p] = mo.nx;
        k.ny[p] = mo.ny;
    }
    const PairConstants& c = k.table[k.cls[p]];
    const bool counts = ops::predictor_counts(mo.dr, k.sigma[p], k.bonded[p] != 0, c.inv_c);
    const double wx =
        ops::predictor_term(mo.dr, k.sigma[p], k.vol[i], k.vol[j], c.inv_c, c.cl_i, c.cl_j, k.w);
    w.wx[s] = counts ? wx : 0.0;
    w.cw[s] = counts ? k.w : 0.0;
    w.bonded[s] = k.bonded[p];
    if (k.dr_out) {
        k.dr_out[p] = mo.dr;
        k.dl_out[p] = mo.dl;
    }
}

/// Kinematics of a run of pairs in one vector loop, with the Δφ series; returns whether some
/// pair needs atan2 instead (the caller then recomputes its Δl). FromPositions: the committed
/// geometry from the positions of the last commit (bit for bit what it wrote), else from the
/// store.
template <bool FromPositions, bool AllBonded>
MCAFRAC_INLINE long kinematics_run(const KinArgs& k, const PairConstants& c, const PairSegment& seg,
                                   const PairWork& wk) {
    const int n = seg.len;
    const long p = seg.p0, i = seg.i0, j = seg.j0, s = seg.w;
    const double w = k.w;
    const double* __restrict xi = k.x + i;
    const double* __restrict xj = k.x + j;
    const double* __restrict yi = k.y + i;
    const double* __restrict yj = k.y + j;
    const double* __restrict pxi = FromPositions ? k.xp + i : nullptr;
    const double* __restrict pxj = FromPositions ? k.xp + j : nullptr;
    const double* __restrict pyi = FromPositions ? k.yp + i : nullptr;
    const double* __restrict pyj = FromPositions ? k.yp + j : nullptr;
    const double* __restrict r_old = FromPositions ? nullptr : k.r + p;
    const double* __restrict nx_old = FromPositions ? nullptr : k.nx + p;
    const double* __restrict ny_old = FromPositions ? nullptr : k.ny + p;
    const double* __restrict ti = k.th + i;
    const double* __restrict tj = k.th + j;
    const double* __restrict toi = k.th_old + i;
    const double* __restrict toj = k.th_old + j;
    const double* __restrict vi = k.vol + i;
    const double* __restrict vj = k.vol + j;
    const double* __restrict qi = k.qi + p;
    const double* __restrict sigma = k.sigma + p;
    const std::uint8_t* __restrict bonded_in = k.bonded + p;
    std::int64_t* __restrict bonded = wk.bonded + s;
    double* __restrict r = wk.rn + s;
    double* __restrict nx = wk.nxn + s;
    double* __restrict ny = wk.nyn + s;
    double* __restrict dr = wk.dr + s;
    double* __restrict dl = wk.dl + s;
    double* __restrict wx = wk.wx + s;
    double* __restrict cw = wk.cw + s;
    // The bonded flags as 64-bit integers, the width of the doubles: a vector loop that mixes
    // bytes with doubles is much slower (GCC then picks 16-byte vectors). Not needed when all
    // are bonded: then no loop reads them (the pair update takes the run's flag).
    if constexpr (!AllBonded)
        for (int t = 0; t < n; ++t)
            bonded[t] = bonded_in[t];
    long large = 0;
#pragma omp simd reduction(| : large)
    for (int t = 0; t < n; ++t) {
        double r0, nx0, ny0;
        if constexpr (FromPositions) {
            ops::pair_axis(pxj[t] - pxi[t], pyj[t] - pyi[t], r0, nx0, ny0);
        } else {
            r0 = r_old[t];
            nx0 = nx_old[t];
            ny0 = ny_old[t];
        }
        const ops::PairMotion mo = ops::pair_motion_series(
            xj[t] - xi[t], yj[t] - yi[t], r0, nx0, ny0, qi[t], ti[t] - toi[t], tj[t] - toj[t]);
        dr[t] = mo.dr;
        dl[t] = mo.dl;
        r[t] = mo.r_new;
        nx[t] = mo.nx;
        ny[t] = mo.ny;
        const bool counts =
            ops::predictor_counts(mo.dr, sigma[t], AllBonded || bonded[t] != 0, c.inv_c);
        const double x =
            ops::predictor_term(mo.dr, sigma[t], vi[t], vj[t], c.inv_c, c.cl_i, c.cl_j, w);
        wx[t] = counts ? x : 0.0;
        cw[t] = counts ? w : 0.0;
        large |= mo.small ? 0 : 1;
    }
    return large;
}

/// Whether the n bytes b[0 .. n) are all nonzero, 8 at a time: a word v has a zero byte exactly
/// when (v − 0x01…01) & ~v & 0x80…80 ≠ 0.
MCAFRAC_INLINE bool all_nonzero(const std::uint8_t* b, int n) {
    constexpr std::uint64_t ones = 0x0101010101010101ull, highs = 0x8080808080808080ull;
    std::uint64_t zero = 0;
    int t = 0;
    for (; t + 8 <= n; t += 8) {
        std::uint64_t v;
        std::memcpy(&v, b + t, sizeof v);
        zero |= (v - ones) & ~v & highs;
    }
    bool all = zero == 0;
    for (; t < n; ++t)
        all = all && b[t] != 0;
    return all;
}

/// Kinematics of a segment. A run goes through a vector loop with the Δφ series; a run in which
/// some pair needs atan2 (rare: |Δφ| ≥ 1e-2) is done again by the exact per-pair code, which
/// gives the same values for everything but those pairs' Δl.
MCAFRAC_INLINE void kinematics_body(const KinArgs& k, const PairSegment& seg, bool periodic,
                                    const WorkMap& wm) {
    const PairWork wk = wm.at(seg.block);
    if (seg.i0 < 0) {
        for (long q = seg.p0; q < seg.p0 + seg.len; ++q)
            kinematics_pair(k, k.indexed[q], periodic, wk, seg.w + (q - seg.p0));
        return;
    }
    // Whether the run's pairs are all bonded (the usual case: few pairs break), for this loop
    // and the pair update: `bonded` is then a constant there, which drops selects.
    const unsigned all_bonded = all_nonzero(k.bonded + seg.p0, seg.len) ? 1u : 0u;
    k.run_bonded[&seg - k.segments] = static_cast<std::uint8_t>(all_bonded);
    if (periodic) {
        for (long p = seg.p0; p < seg.p0 + seg.len; ++p)
            kinematics_pair(k, p, true, wk, seg.w + (p - seg.p0));
        return;
    }
    const PairConstants c = k.table[seg.cls];
    const bool all = all_bonded != 0;
    const long large = k.old_from_positions ? (all ? kinematics_run<true, true>(k, c, seg, wk)
                                                   : kinematics_run<true, false>(k, c, seg, wk))
                                            : (all ? kinematics_run<false, true>(k, c, seg, wk)
                                                   : kinematics_run<false, false>(k, c, seg, wk));
    if (large) // some pair needs atan2 (rare: |Δφ| ≥ 1e-2): the run again, pair by pair
        for (long p = seg.p0; p < seg.p0 + seg.len; ++p)
            kinematics_pair(k, p, false, wk, seg.w + (p - seg.p0));
    if (k.store_geom) {
        std::memcpy(k.r + seg.p0, wk.rn + seg.w, sizeof(double) * seg.len);
        std::memcpy(k.nx + seg.p0, wk.nxn + seg.w, sizeof(double) * seg.len);
        std::memcpy(k.ny + seg.p0, wk.nyn + seg.w, sizeof(double) * seg.len);
    }
    if (k.dr_out) {
        std::memcpy(k.dr_out + seg.p0, wk.dr + seg.w, sizeof(double) * seg.len);
        std::memcpy(k.dl_out + seg.p0, wk.dl + seg.w, sizeof(double) * seg.len);
    }
}

/// Pair stress update of a run, then the face terms; the viscosity is `eta_run` or, with
/// PerPair, per pair; with Record, σ_v and τ_v go to u.sv_out, u.tv_out too; AllBonded: every
/// pair of the run is bonded (the usual case), which leaves out the contact law's selects.
/// Pairs t0 .. t1 − 1 of the run; a of their i at ai[t − t0], of their j at aj[t].
template <bool PerPair, bool Record, bool AllBonded>
MCAFRAC_INLINE void update_run(const UpdateArgs& u, const PairSegment& seg, const PairWork& wk,
                               const double* __restrict ai, const double* __restrict aj, int t0,
                               int t1) {
    const double vs = u.visc_scale, mu = u.friction, eta_run = seg.eta, w = u.w, S = u.S;
    const long p = seg.p0, s = seg.w;
    // Δr, Δl, r, n in, the face terms out, in place (one pointer per array: wk.fx == wk.dr, …).
    double* __restrict dr_fx = wk.dr + s;
    double* __restrict dl_fy = wk.dl + s;
    double* __restrict txx = wk.txx + s;
    double* __restrict tyy = wk.tyy + s;
    double* __restrict r_txy = wk.rn + s;
    double* __restrict nx_mi = wk.nxn + s;
    double* __restrict ny_mj = wk.nyn + s;
    const double* __restrict eta = u.eta + p;
    const std::int64_t* __restrict bonded = wk.bonded + s;
    double* __restrict sigma = u.sigma + p;
    double* __restrict tau = u.tau + p;
    double* __restrict qi = u.qi + p;
    double* __restrict sv_out = Record ? u.sv_out + p : nullptr;
    double* __restrict tv_out = Record ? u.tv_out + p : nullptr;
    const PairConstants c = u.table[seg.cls];
#pragma omp simd
    for (int t = t0; t < t1; ++t) {
        const bool b = AllBonded || bonded[t] != 0;
        double sv, tv;
        ops::pair_stress_update(dr_fx[t], dl_fy[t], ai[t - t0], aj[t], c,
                                PerPair ? eta[t] : eta_run, vs, mu, b, sigma[t], tau[t], sv, tv,
                                qi[t]);
        if constexpr (Record) {
            sv_out[t] = sv;
            tv_out[t] = tv;
        }
        const ops::FaceTerms f =
            ops::face_terms(b, sigma[t], tau[t], sv, tv, nx_mi[t], ny_mj[t], r_txy[t], qi[t], w, S);
        dr_fx[t] = f.fx;
        dl_fy[t] = f.fy;
        txx[t] = f.xx;
        tyy[t] = f.yy;
        r_txy[t] = f.xy;
        nx_mi[t] = f.mi;
        ny_mj[t] = f.mj;
    }
}

/// A run's update in its two parts: pairs 0 .. c − 1 (a of their i at ai) and c .. len − 1
/// (at ai2, the next element block), or in one loop when the next block's a follow in memory
/// (adjacent slots of the ring); no lambda here: it would not inherit the caller's ISA.
template <bool PerPair, bool Record>
MCAFRAC_INLINE void update_parts(const UpdateArgs& u, const PairSegment& seg, const PairWork& wk,
                                 const double* ai, const double* ai2, const double* aj, int c,
                                 bool all_bonded) {
    if (ai2 == ai + c)
        c = seg.len;
    if (all_bonded) {
        update_run<PerPair, Record, true>(u, seg, wk, ai, aj, 0, c);
        if (c < seg.len)
            update_run<PerPair, Record, true>(u, seg, wk, ai2, aj, c, seg.len);
    } else {
        update_run<PerPair, Record, false>(u, seg, wk, ai, aj, 0, c);
        if (c < seg.len)
            update_run<PerPair, Record, false>(u, seg, wk, ai2, aj, c, seg.len);
    }
}

/// a of element e (the element work arrays of its block).
MCAFRAC_INLINE double element_a(const WorkMap& wm, int e) {
    return wm.at(e / block_elements).a[e % block_elements];
}

/// Pair stress update and face terms of a segment.
MCAFRAC_INLINE void update_body(const UpdateArgs& u, const PairSegment& seg, const WorkMap& wm) {
    const PairWork wk = wm.at(seg.block);
    if (seg.i0 < 0) {
        const double vs = u.visc_scale, mu = u.friction;
        for (long q = seg.p0; q < seg.p0 + seg.len; ++q) {
            const long p = u.indexed[q], s = seg.w + (q - seg.p0);
            const bool b = wk.bonded[s] != 0;
            double sv, tv;
            ops::pair_stress_update(wk.dr[s], wk.dl[s], element_a(wm, u.pi[p]),
                                    element_a(wm, u.pj[p]), u.table[u.cls[p]], u.eta[p], vs, mu, b,
                                    u.sigma[p], u.tau[p], sv, tv, u.qi[p]);
            if (u.sv_out) {
                u.sv_out[p] = sv;
                u.tv_out[p] = tv;
            }
            const ops::FaceTerms f = ops::face_terms(b, u.sigma[p], u.tau[p], sv, tv, wk.nxn[s],
                                                     wk.nyn[s], wk.rn[s], u.qi[p], u.w, u.S);
            wk.fx[s] = f.fx;
            wk.fy[s] = f.fy;
            wk.txx[s] = f.xx;
            wk.tyy[s] = f.yy;
            wk.txy[s] = f.xy;
            wk.mi[s] = f.mi;
            wk.mj[s] = f.mj;
        }
        return;
    }
    // The j are in the pairs' block; the i may continue into the next element block at c.
    const int bi = seg.i0 / block_elements;
    const int c = std::min(seg.len, (bi + 1) * block_elements - seg.i0);
    const double* aj = wk.a + (seg.j0 - seg.block * block_elements);
    const double* ai = wm.at(bi).a + (seg.i0 - bi * block_elements);
    const double* ai2 = c < seg.len ? wm.at(bi + 1).a : ai;       // from pair c on
    const bool all_bonded = u.run_bonded[&seg - u.segments] != 0; // set by the kinematics
    if (u.sv_out && seg.eta_uniform)
        update_parts<false, true>(u, seg, wk, ai, ai2, aj, c, all_bonded);
    else if (u.sv_out)
        update_parts<true, true>(u, seg, wk, ai, ai2, aj, c, all_bonded);
    else if (seg.eta_uniform)
        update_parts<false, false>(u, seg, wk, ai, ai2, aj, c, all_bonded);
    else
        update_parts<true, false>(u, seg, wk, ai, ai2, aj, c, all_bonded);
}

/// The predictor gather's vector loop over n elements of a run (mean_stress_body); with
/// Stride > 0, slot k's w is at wx[k] + Stride (cw unused).
struct PredictorRange {
    const double* const* wx;
    const double* const* cw;
    const double* th;
    double *th_old, *vol, *dvol, *a, *occ;
    int n;
};
template <long Stride>
MCAFRAC_INLINE void predictor_range(const PredictorRange& r, const LawConstants& l) {
    const double* __restrict th = r.th;
    double* __restrict th_old = r.th_old;
    double* __restrict vol = r.vol;
    double* __restrict dvol = r.dvol;
    double* __restrict a = r.a;
    double* __restrict occ = r.occ;
    const double* const* wx = r.wx;
    const double* const* cw = r.cw;
#pragma omp simd
    for (int t = 0; t < r.n; ++t) {
        double sum = 0.0, o = 0.0;
#pragma GCC unroll 6
        for (int k = 0; k < 6; ++k) {
            sum += wx[k][t] * l.inv_two_g;
            o += (Stride > 0 ? wx[k] + Stride : cw[k])[t];
        }
        ops::predictor_element(sum, o, l, vol[t], dvol[t], a[t]);
        occ[t] = o;
        th_old[t] = th[t];
    }
}

/// Predictor gather of a segment: ϑ, Δϑ, a, occupancy; θ_old = θ. Returns whether the
/// segment's occupancy went to the store (always when g.occ is set).
MCAFRAC_INLINE bool mean_stress_body(const GatherArgs& g, const ElementSegment& seg,
                                     const WorkMap& wm) {
    double occ_tmp[block_elements]; // the occupancy when not stored (a segment is in one block)
    if (seg.deg < 0) {
        bool partial = false;
        for (long e = seg.e0, x = seg.ix; e < seg.e0 + seg.len; ++e, ++x) {
            const LawConstants& l = g.law[g.ix_law[x]];
            double sum = 0.0, o = 0.0;
            for (int k = g.ix_begin[x]; k < g.ix_begin[x + 1]; ++k) {
                const IndexedFace f = g.ix_face[k];
                const PairWork wk = wm.at(f.block);
                const int s = f.local_side >> 1;
                sum += wk.wx[s] * l.inv_two_g; // +0.0 when the face does not count
                o += wk.cw[s];
            }
            double dvol;
            double& a = wm.at(static_cast<int>(e / block_elements)).a[e % block_elements];
            ops::predictor_element(sum, o, l, g.vol[e], dvol, a);
            if (g.dvol)
                g.dvol[e] = dvol;
            if (g.a)
                g.a[e] = a;
            if (g.occ) {
                g.occ[e] = o;
            } else {
                const int deg = g.ix_begin[x + 1] - g.ix_begin[x];
                partial = partial || deg > 6 || o != g.occ_full[deg];
                occ_tmp[e - seg.e0] = o;
            }
            g.th_old[e] = g.th[e];
        }
        if (g.xp) {
            std::memcpy(g.xp + seg.e0, g.x + seg.e0, sizeof(double) * seg.len);
            std::memcpy(g.yp + seg.e0, g.y + seg.e0, sizeof(double) * seg.len);
        }
        if (g.occ)
            return true;
        if (partial)
            std::memcpy(g.occ_out + seg.e0, occ_tmp, sizeof(double) * seg.len);
        return partial;
    }
    const LawConstants l = g.law[seg.material];
    const int block = seg.e0 / block_elements;
    double unused[block_elements]; // Δϑ when it is not recorded (a segment is in one block)
    // The run's sub-ranges, in which every slot's work values are consecutive. A face that does
    // not count has w·X = 0 and w = 0 in the work arrays, and adds +0.0 (0·(1/2G) = +0.0),
    // which changes no sum; so do unused slots, from zeros.
    const long P = wm.P;
    double* const a_block = wm.at(block).a - block * block_elements;
    // With every slot used and the constant stride, w is at wx[k] + hex_stride (one base
    // register per slot).
    const bool constant = seg.deg == 6 && P == hex_stride;
    for (int q = seg.sub0; q < seg.sub0 + seg.nsub; ++q) {
        const FastPath::SubRange& sr = g.subs[q];
        const long e0 = seg.e0 + sr.t0;
        const double* wx[6];
        const double* cw[6];
        for (int k = 0; k < 6; ++k) {
            if (k >= seg.deg) {
                wx[k] = cw[k] = zeros;
                continue;
            }
            const double* f = wm.pairs(block + sr.dblock[k]) + sr.at[k];
            wx[k] = f + 2 * P;
            cw[k] = f + 3 * P;
        }
        const PredictorRange r{wx,           cw,
                               g.th + e0,    g.th_old + e0,
                               g.vol + e0,   g.dvol ? g.dvol + e0 : unused + sr.t0,
                               a_block + e0, g.occ ? g.occ + e0 : occ_tmp + sr.t0,
                               sr.n};
        if (constant)
            predictor_range<hex_stride>(r, l);
        else
            predictor_range<0>(r, l);
    }
    if (g.a)
        std::memcpy(g.a + seg.e0, wm.at(block).a + (seg.e0 - block * block_elements),
                    sizeof(double) * seg.len);
    if (g.xp) {
        std::memcpy(g.xp + seg.e0, g.x + seg.e0, sizeof(double) * seg.len);
        std::memcpy(g.yp + seg.e0, g.y + seg.e0, sizeof(double) * seg.len);
    }
    if (g.occ)
        return true;
    // Not stored: kept only when some face does not count (else update_fields knows it).
    const double full = g.occ_full[seg.deg];
    long partial = 0;
#pragma omp simd reduction(| : partial)
    for (int t = 0; t < seg.len; ++t)
        partial |= occ_tmp[t] != full ? 1 : 0;
    if (partial)
        std::memcpy(g.occ_out + seg.e0, occ_tmp, sizeof(double) * seg.len);
    return partial != 0;
}

/// Tensors and forces of elements 0 .. n − 1 of a sub-range of an element run of degree Deg,
/// all slots in registers: slot k's face terms are at f[k] + t + c·P (c = 0 … 4: fx, fy, txx,
/// tyy, txy; PairWork) and its torque at f[k] + t + m[k]; sign[k] = −1 when the elements are
/// the pairs' j (x + (−1·F) = x − F exactly). Each element adds its faces in ascending pair
/// order (slot order), starting from +0.0: an inactive face's zero terms change no sum (a sum
/// that starts at +0.0 is never −0.0). Returns the von Mises flags (hot).
template <int Deg, bool StoreSigma, int Side = -1, long PC = 0>
MCAFRAC_INLINE long gather_run(const GatherArgs& g, const double* const* f, const long* m_in,
                               const double* sign_in, long P_in, int n, long e0, double zz_factor) {
    // With Side ≥ 0 and PC > 0 (the interior of a hex lattice: hex_side, hex_stride) the
    // signs, the torque offsets and the stride are constants: every slot then needs one base
    // register (GCC 12 otherwise keeps the 36 addresses on the stack and reloads them).
    const long P = PC > 0 ? PC : P_in;
    double sign_c[6] = {};
    long m_c[6] = {};
    if constexpr (Side >= 0)
        for (int k = 0; k < Deg; ++k) {
            const bool j = ((Side >> k) & 1) != 0;
            sign_c[k] = j ? -1.0 : 1.0;
            m_c[k] = j ? 6 * P : 5 * P;
        }
    const double* sign = Side >= 0 ? sign_c : sign_in;
    const long* m = Side >= 0 ? m_c : m_in;
    const long P2 = 2 * P, P3 = 3 * P, P4 = 4 * P;
    double* __restrict fx = g.fx + e0;
    double* __restrict fy = g.fy + e0;
    double* __restrict tq = g.tq + e0;
    double* __restrict sxx = StoreSigma ? g.sxx + e0 : nullptr;
    double* __restrict syy = StoreSigma ? g.syy + e0 : nullptr;
    double* __restrict sxy = StoreSigma ? g.sxy + e0 : nullptr;
    double* __restrict szz = StoreSigma ? g.szz + e0 : nullptr;
    const bool bound = g.bound;
    const double q_safe = g.q_safe;
    long hot = 0;
#pragma omp simd reduction(| : hot)
    for (int t = 0; t < n; ++t) {
        double xx = 0.0, yy = 0.0, xy = 0.0, sx = 0.0, sy = 0.0, sm = 0.0;
#pragma GCC unroll 6
        for (int k = 0; k < Deg; ++k) {
            const double* ft = f[k] + t;
            sx = std::fma(sign[k], ft[0], sx); // sign = ±1: exact, sx ± F as in the reference
            sy = std::fma(sign[k], ft[P], sy);
            xx += ft[P2];
            yy += ft[P3];
            xy += ft[P4];
            sm += ft[m[k]];
        }
        const double zz = zz_factor * (xx + yy);
        fx[t] = sx;
        fy[t] = sy;
        tq[t] = sm;
        if constexpr (StoreSigma) {
            sxx[t] = xx;
            syy[t] = yy;
            sxy[t] = xy;
            szz[t] = zz;
        }
        // NaN counts as hot; no branch (a conditional reduction does not vectorize)
        hot |= bound & !(ops::von_mises_sq(xx, yy, xy, zz) < q_safe) ? 1 : 0;
    }
    return hot;
}

/// gather_run for a run of degree deg (1 … 6), σ̄ stored when g.sxx is set.
template <int Deg = 6>
MCAFRAC_INLINE long gather_degree(const GatherArgs& g, int deg, const double* const* f,
                                  const long* m, const double* sign, long P, int n, long e0,
                                  double zz_factor) {
    if constexpr (Deg > 1)
        if (deg < Deg)
            return gather_degree<Deg - 1>(g, deg, f, m, sign, P, n, e0, zz_factor);
    return g.sxx ? gather_run<Deg, true>(g, f, m, sign, P, n, e0, zz_factor)
                 : gather_run<Deg, false>(g, f, m, sign, P, n, e0, zz_factor);
}

/// Element tensors and forces of a segment, from the face terms of the pair update; returns
/// whether an element reached the von Mises bound (or is not finite).
MCAFRAC_INLINE bool tensors_forces_body(const GatherArgs& g, const ElementSegment& seg,
                                        const WorkMap& wm) {
    const double q_safe = g.q_safe;
    const bool bound = g.bound;
    long hot = 0;
    // An inactive face has zero terms and adds +0.0 or subtracts +0.0, which changes no sum (a
    // sum that starts at +0.0 is never −0.0); element j subtracts the force, x − F = x + (−F).
    if (seg.deg < 0) {
        for (long e = seg.e0, x = seg.ix; e < seg.e0 + seg.len; ++e, ++x) {
            double xx = 0.0, yy = 0.0, xy = 0.0, sx = 0.0, sy = 0.0, sm = 0.0;
            for (int k = g.ix_begin[x]; k < g.ix_begin[x + 1]; ++k) {
                const IndexedFace f = g.ix_face[k];
                const PairWork wk = wm.at(f.block);
                const int s = f.local_side >> 1;
                xx += wk.txx[s];
                yy += wk.tyy[s];
                xy += wk.txy[s];
                if (f.local_side & 1) { // e is j
                    sx -= wk.fx[s];
                    sy -= wk.fy[s];
                    sm += wk.mj[s];
                } else {
                    sx += wk.fx[s];
                    sy += wk.fy[s];
                    sm += wk.mi[s];
                }
            }
            const double zz = g.law[g.ix_law[x]].zz_factor * (xx + yy);
            if (g.sxx) {
                g.sxx[e] = xx;
                g.syy[e] = yy;
                g.sxy[e] = xy;
                g.szz[e] = zz;
            }
            g.fx[e] = sx;
            g.fy[e] = sy;
            g.tq[e] = sm;
            if (bound)
                hot |= !(ops::von_mises_sq(xx, yy, xy, zz) < q_safe); // NaN counts as hot
        }
        return hot != 0;
    }
    // A run: slot k of element e0 + t is pair base[k] + t, in one loop over its sub-ranges, in
    // which every slot's work values are consecutive.
    const int block = seg.e0 / block_elements;
    const double zz_factor = g.law[seg.material].zz_factor;
    const long P = wm.P;
    // The interior of a hex lattice: signs, torque offsets and stride are constants.
    const bool hex = seg.deg == 6 && seg.side == hex_side && P == hex_stride;
    long m[6];
    double sign[6];
    for (int k = 0; k < seg.deg; ++k) {
        const bool j = (seg.side >> k) & 1u;
        m[k] = (j ? 6 : 5) * P; // the torque of j (mj) or of i (mi), from fx
        sign[k] = j ? -1.0 : 1.0;
    }
    for (int q = seg.sub0; q < seg.sub0 + seg.nsub; ++q) {
        const FastPath::SubRange& sr = g.subs[q];
        const double* f[6];
        for (int k = 0; k < seg.deg; ++k)
            f[k] = wm.pairs(block + sr.dblock[k]) + sr.at[k];
        const long e0 = seg.e0 + sr.t0;
        if (hex)
            hot |= g.sxx ? gather_run<6, true, hex_side, hex_stride>(g, f, m, sign, P, sr.n, e0,
                                                                     zz_factor)
                         : gather_run<6, false, hex_side, hex_stride>(g, f, m, sign, P, sr.n, e0,
                                                                      zz_factor);
        else
            hot |= gather_degree(g, seg.deg, f, m, sign, P, sr.n, e0, zz_factor);
    }
    return hot != 0;
}

// ---- The kernel sets ----

struct Kernels {
    void (*kick)(const KickArgs&, const ElementSegment&, bool);
    void (*kinematics)(const KinArgs&, const PairSegment&, bool, const WorkMap&);
    void (*update)(const UpdateArgs&, const PairSegment&, const WorkMap&);
    bool (*mean_stress)(const GatherArgs&, const ElementSegment&, const WorkMap&);
    bool (*tensors_forces)(const GatherArgs&, const ElementSegment&, const WorkMap&);
};

#define MCAFRAC_KERNEL_SET(NAME, ATTR)                                                             \
    ATTR void kick_##NAME(const KickArgs& k, const ElementSegment& s, bool drift) {                \
        kick_body(k, s, drift);                                                                    \
    }                                                                                              \
    ATTR void kinematics_##NAME(const KinArgs& k, const PairSegment& s, bool periodic,             \
                                const WorkMap& wm) {                                               \
        kinematics_body(k, s, periodic, wm);                                                       \
    }                                                                                              \
    ATTR void update_##NAME(const UpdateArgs& u, const PairSegment& s, const WorkMap& wm) {        \
        update_body(u, s, wm);                                                                     \
    }                                                                                              \
    ATTR bool mean_stress_##NAME(const GatherArgs& g, const ElementSegment& s,                     \
                                 const WorkMap& wm) {                                              \
        return mean_stress_body(g, s, wm);                                                         \
    }                                                                                              \
    ATTR bool tensors_forces_##NAME(const GatherArgs& g, const ElementSegment& s,                  \
                                    const WorkMap& wm) {                                           \
        return tensors_forces_body(g, s, wm);                                                      \
    }                                                                                              \
    constexpr Kernels kernels_##NAME{kick_##NAME, kinematics_##NAME, update_##NAME,                \
                                     mean_stress_##NAME, tensors_forces_##NAME};

MCAFRAC_KERNEL_SET(generic, )
#if MCAFRAC_MULTI_ISA
MCAFRAC_KERNEL_SET(avx2, __attribute__((target("avx2,fma"))))
MCAFRAC_KERNEL_SET(avx512, __attribute__((target("avx512f,avx512vl,avx512dq,avx512bw,fma"))))
#endif
#undef MCAFRAC_KERNEL_SET

/// Index 0 = generic (SSE2), 1 = AVX2, 2 = AVX-512.
const Kernels& kernels(int index) {
#if MCAFRAC_MULTI_ISA
    if (index == 2)
        return kernels_avx512;
    if (index == 1)
        return kernels_avx2;
#endif
    (void)index;
    return kernels_generic;
}

/// The widest supported ISA not above `want` (VectorIsa::best: no limit).
int isa_index(VectorIsa want) {
    int limit = 2;
    if (want == VectorIsa::best) {
        if (const char* env = std::getenv("MCAFRAC_VECTOR_ISA")) {
            const std::string_view v(env);
            limit = v == "sse2" ? 0 : v == "avx2" ? 1 : 2;
        }
    } else {
        limit = want == VectorIsa::sse2 ? 0 : want == VectorIsa::avx2 ? 1 : 2;
    }
#if MCAFRAC_MULTI_ISA
    __builtin_cpu_init();
    int have = 0;
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))
        have = 1;
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
        __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw"))
        have = 2;
    return std::min(limit, have);
#else
    (void)limit;
    return 0;
#endif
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

void FastPath::set_vector_isa(VectorIsa isa) {
    isa_index_ = isa_index(isa);
    isa_ = isa_index_ == 2   ? VectorIsa::avx512
           : isa_index_ == 1 ? VectorIsa::avx2
                             : VectorIsa::sse2;
}

const char* FastPath::isa_name(VectorIsa isa) {
    switch (isa) {
    case VectorIsa::best:
        return "best";
    case VectorIsa::sse2:
        return "sse2";
    case VectorIsa::avx2:
        return "avx2";
    case VectorIsa::avx512:
        return "avx512";
    }
    return "?";
}

void FastPath::build(const Model& model, const ElementStore& el, const PairStore& pr) {
    n_ = el.n;
    m_ = pr.m;
    if (isa_ == VectorIsa::best)
        set_vector_isa(VectorIsa::best);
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
    thread_breaks_.resize(static_cast<std::size_t>(threads_));
    build_segments(el, pr);
    work_key_[0] = -1; // lay out the work arrays again at the next step
    // The occupancy of an element whose k faces all count: w added k times from +0.0, as in
    // the gathers (which add +0.0 for an unused slot).
    w_ = model.w;
    zz_factor_.resize(nm);
    for (std::size_t a = 0; a < nm; ++a)
        zz_factor_[a] = model.law[a].zz_factor;
    double o = 0.0;
    for (int k = 0; k <= 6; ++k) {
        occ_full_[k] = o;
        o += model.w;
    }
    hot_block_.assign(static_cast<std::size_t>(blocks_), 1);
    need_pairs_.assign(static_cast<std::size_t>(blocks_), 0);
    need_stress_.assign(static_cast<std::size_t>(blocks_), 0);
    occ_stored_.assign(element_segments_.size(), 1);
    sigma_stale_ = occ_stale_ = geom_lazy_ = false; // the stores hold the fields as given
    xp_.assign(n_, 0.0);
    yp_.assign(n_, 0.0);
}

void FastPath::build_segments(const ElementStore& el, const PairStore& pr) {
    const int n = static_cast<int>(n_), m = static_cast<int>(m_);
    const int shortest = use_runs_ ? min_run : std::numeric_limits<int>::max();
    blocks_ = (n + block_elements - 1) / block_elements;
    // Pairs belong to the block of their j (the larger element). Runs are cut where j crosses a
    // block boundary; the pairs outside runs are listed per block in indexed_pairs_.
    std::vector<std::vector<PairSegment>> runs(static_cast<std::size_t>(blocks_));
    std::vector<std::vector<int>> loose(static_cast<std::size_t>(blocks_));
    run_pairs_ = 0;
    reach_ = 0;
    for (int p = 0; p < m;) {
        int q = p + 1;
        while (q < m && pr.i[q] == pr.i[q - 1] + 1 && pr.j[q] == pr.j[q - 1] + 1 &&
               pair_class_[q] == pair_class_[p])
            ++q;
        if (q - p >= shortest) {
            for (int a = p; a < q;) {
                const int jb = pr.j[a] / block_elements;
                const int end = std::min(q, a + (jb + 1) * block_elements - pr.j[a]);
                PairSegment seg{a, end - a, pr.i[a], pr.j[a], pair_class_[a], jb};
                seg.eta = pr.eta[a];
                seg.eta_uniform = true;
                for (int b = a; b < end; ++b)
                    seg.eta_uniform = seg.eta_uniform && pr.eta[b] == seg.eta;
                runs[jb].push_back(seg);
                a = end;
            }
            run_pairs_ += static_cast<std::size_t>(q - p);
        } else {
            for (int a = p; a < q; ++a)
                loose[pr.j[a] / block_elements].push_back(a);
        }
        for (int a = p; a < q; ++a)
            reach_ = std::max(reach_, pr.j[a] - pr.i[a]);
        p = q;
    }
    pair_segments_.clear();
    indexed_pairs_.clear();
    pair_block_.assign(static_cast<std::size_t>(blocks_) + 1, 0);
    for (int b = 0; b < blocks_; ++b) {
        pair_segments_.insert(pair_segments_.end(), runs[b].begin(), runs[b].end());
        for (std::size_t k = 0; k < loose[b].size(); k += max_segment) {
            const int len =
                static_cast<int>(std::min<std::size_t>(max_segment, loose[b].size() - k));
            pair_segments_.push_back({static_cast<int>(indexed_pairs_.size()), len, -1, -1, 0, b});
            indexed_pairs_.insert(indexed_pairs_.end(), loose[b].begin() + static_cast<long>(k),
                                  loose[b].begin() + static_cast<long>(k) + len);
        }
        pair_block_[b + 1] = static_cast<int>(pair_segments_.size());
    }
    // Work arrays: a block's pairs in the order of its segments (its runs by ascending pair
    // index, then its indexed pairs), so that consecutive pairs of one block and one run, or of
    // adjacent runs, have consecutive work offsets.
    pair_local_.assign(static_cast<std::size_t>(m), 0);
    work_p_ = 0;
    for (int b = 0; b < blocks_; ++b) {
        int offset = 0;
        for (int s = pair_block_[b]; s < pair_block_[b + 1]; ++s) {
            PairSegment& seg = pair_segments_[s];
            seg.w = offset;
            for (int t = 0; t < seg.len; ++t)
                pair_local_[seg.i0 < 0 ? indexed_pairs_[seg.p0 + t] : seg.p0 + t] = offset + t;
            offset += seg.len;
        }
        work_p_ = std::max(work_p_, offset);
    }
    work_p_ = (work_p_ + 7) / 8 * 8; // 64-byte multiples
    if (work_p_ <= hex_stride)
        work_p_ = hex_stride; // the kernels' constant stride (hex_stride)
    run_bonded_.assign(pair_segments_.size(), 0);
    // Element runs: consecutive elements of one block and one material whose slots continue by
    // one pair.
    element_segments_.clear();
    sub_ranges_.clear();
    element_block_.assign(static_cast<std::size_t>(blocks_) + 1, 0);
    run_elements_ = 0;
    auto degree = [&](int e) { return adj_begin_[e + 1] - adj_begin_[e]; };
    auto pair_block = [&](std::uint32_t code) { return pr.j[code >> 1] / block_elements; };
    // Element e continues the run of e − 1 (whose slots in `crossed` have moved to the next
    // block of work arrays already; updated when e continues).
    auto continues = [&](int e, bool* crossed) {
        const int deg = degree(e);
        if (e % block_elements == 0 || deg != degree(e - 1) || el.material[e] != el.material[e - 1])
            return false;
        bool next[6];
        for (int s = 0; s < deg; ++s) {
            // The next pair, and the next work entry of the same block or, once per run, the
            // first one in the next block.
            const std::uint32_t code = adj_[adj_begin_[e] + s], prev = adj_[adj_begin_[e - 1] + s];
            next[s] = crossed[s];
            if (code != prev + 2u)
                return false;
            if (pair_block(code) == pair_block(prev)) {
                if (pair_local_[code >> 1] != pair_local_[prev >> 1] + 1)
                    return false;
            } else if (crossed[s] || pair_block(code) != pair_block(prev) + 1) {
                return false;
            } else {
                next[s] = true;
            }
        }
        std::copy(next, next + deg, crossed);
        return true;
    };
    for (int e = 0; e < n;) {
        const int deg = degree(e);
        int f = e + 1;
        bool crossed[6] = {};
        if (deg >= 1 && deg <= 6)
            while (f < n && continues(f, crossed))
                ++f;
        const int len = f - e;
        if (deg >= 1 && deg <= 6 && len >= shortest) {
            ElementSegment s;
            s.e0 = e;
            s.len = len;
            s.deg = deg;
            s.material = el.material[e];
            for (int k = 0; k < deg; ++k) {
                const std::uint32_t code = adj_[adj_begin_[e] + k];
                s.base[k] = static_cast<int>(code >> 1);
                s.side = static_cast<std::uint8_t>(s.side | ((code & 1u) << k));
            }
            // Sub-ranges: cut where some slot's pairs move to the next block's work arrays.
            s.sub0 = static_cast<int>(sub_ranges_.size());
            for (int t0 = 0; t0 < len;) {
                SubRange r;
                r.t0 = t0;
                int t1 = t0 + 1;
                auto code_at = [&](int t, int k) { return adj_[adj_begin_[e + t] + k]; };
                while (t1 < len) {
                    bool same = true;
                    for (int k = 0; k < deg; ++k)
                        same = same && pair_block(code_at(t1, k)) == pair_block(code_at(t0, k));
                    if (!same)
                        break;
                    ++t1;
                }
                r.n = t1 - t0;
                for (int k = 0; k < deg; ++k) {
                    const std::uint32_t code = code_at(t0, k);
                    r.dblock[k] = pair_block(code) - e / block_elements;
                    r.at[k] = pair_local_[code >> 1];
                }
                sub_ranges_.push_back(r);
                t0 = t1;
            }
            s.nsub = static_cast<int>(sub_ranges_.size()) - s.sub0;
            element_segments_.push_back(s);
            run_elements_ += static_cast<std::size_t>(len);
        } else if (!element_segments_.empty() && element_segments_.back().deg < 0 &&
                   element_segments_.back().e0 + element_segments_.back().len == e &&
                   e % block_elements != 0) {
            element_segments_.back().len += len;
        } else {
            ElementSegment s;
            s.e0 = e;
            s.len = len;
            element_segments_.push_back(s);
        }
        e = f;
        if (e % block_elements == 0 || e == n)
            element_block_[(e - 1) / block_elements + 1] =
                static_cast<int>(element_segments_.size());
    }
    // The faces of the elements of indexed segments, in one compact list in element order
    // (their adjacency, pair indices and materials are far apart in memory, between rows
    // that the runs cover): the gathers read it front to back.
    ix_begin_.assign(1, 0);
    ix_face_.clear();
    ix_law_.clear();
    for (ElementSegment& s : element_segments_) {
        if (s.deg >= 0)
            continue;
        s.ix = static_cast<int>(ix_begin_.size()) - 1;
        for (int e = s.e0; e < s.e0 + s.len; ++e) {
            for (int k = adj_begin_[e]; k < adj_begin_[e + 1]; ++k) {
                const std::uint32_t code = adj_[k];
                ix_face_.push_back(
                    {pair_block(code),
                     static_cast<int>((static_cast<std::uint32_t>(pair_local_[code >> 1]) << 1) |
                                      (code & 1u))});
            }
            ix_begin_.push_back(static_cast<int>(ix_face_.size()));
            ix_law_.push_back(el.material[e]);
        }
    }
    // Segments whose elements all have the same 1/m and 1/J (one material, as built): the
    // kicks take them from the segment.
    for (ElementSegment& s : element_segments_) {
        s.inv_mass = inv_mass_[s.e0];
        s.inv_inertia = inv_inertia_[s.e0];
        s.mass_uniform = true;
        for (int e = s.e0; e < s.e0 + s.len; ++e)
            s.mass_uniform =
                s.mass_uniform && inv_mass_[e] == s.inv_mass && inv_inertia_[e] == s.inv_inertia;
    }
}

double FastPath::run_fraction_elements() const {
    return n_ ? static_cast<double>(run_elements_) / static_cast<double>(n_) : 0.0;
}

double FastPath::run_fraction_pairs() const {
    return m_ ? static_cast<double>(run_pairs_) / static_cast<double>(m_) : 0.0;
}

std::size_t FastPath::memory_bytes() const {
    std::size_t b = adj_begin_.capacity() * sizeof(int) + adj_.capacity() * sizeof(std::uint32_t) +
                    pair_class_.capacity() * sizeof(std::uint16_t) +
                    class_constants_.capacity() * sizeof(PairConstants) +
                    (inv_mass_.capacity() + inv_inertia_.capacity() + work_d_.capacity() +
                     xp_.capacity() + yp_.capacity()) *
                        sizeof(double) +
                    work_i_.capacity() * sizeof(std::int64_t) +
                    work_e_.capacity() * sizeof(double) +
                    pair_segments_.capacity() * sizeof(PairSegment) +
                    element_segments_.capacity() * sizeof(ElementSegment) +
                    sub_ranges_.capacity() * sizeof(SubRange) +
                    (indexed_pairs_.capacity() + pair_block_.capacity() +
                     element_block_.capacity() + pair_local_.capacity() + block_slot_.capacity() +
                     ix_begin_.capacity() + ix_law_.capacity()) *
                        sizeof(int) +
                    ix_face_.capacity() * sizeof(IndexedFace) + run_bonded_.capacity();
    for (const auto& t : thread_breaks_)
        b += t.capacity() * sizeof(BreakEvent);
    return b;
}

FastPath::KickArgs FastPath::kick_args(ElementStore& el, double dt, double mass_damping) const {
    const double h = 0.5 * dt;
    return {el.x.data(),
            el.y.data(),
            el.theta.data(),
            el.vx.data(),
            el.vy.data(),
            el.omega.data(),
            el.fx.data(),
            el.fy.data(),
            el.torque.data(),
            inv_mass_.data(),
            inv_inertia_.data(),
            h,
            mass_damping > 0 ? std::exp(-mass_damping * h) : 1.0,
            dt};
}

void FastPath::kick(ElementStore& el, double dt, double mass_damping, bool drift) const {
    const KickArgs k = kick_args(el, dt, mass_damping);
    const Kernels& K = kernels(isa_index_);
    const ElementSegment* seg = element_segments_.data();
    const int* eblk = element_block_.data();
    // By blocks of block_elements elements: element segments do not cross them.
#pragma omp parallel for schedule(dynamic, 4) num_threads(threads_) if (parallel())
    for (int b = 0; b < blocks_; ++b)
        for (int s = eblk[b]; s < eblk[b + 1]; ++s)
            K.kick(k, seg[s], drift);
}

void FastPath::kick_drift(ElementStore& el, double dt, double mass_damping) const {
    kick(el, dt, mass_damping, true);
}

void FastPath::half_kick(ElementStore& el, double dt, double mass_damping) const {
    kick(el, dt, mass_damping, false);
}

FastPath::KinArgs FastPath::kin_args(const Box& box, const Model& model, ElementStore& el,
                                     PairStore& pr) {
    return {pr.i.data(),
            pr.j.data(),
            el.x.data(),
            el.y.data(),
            el.theta.data(),
            el.theta_old.data(),
            el.vol.data(),
            pr.r.data(),
            pr.nx.data(),
            pr.ny.data(),
            pr.qi.data(),
            pr.sigma.data(),
            pr.bonded.data(),
            record_work_ && pr.dr.size() == m_ ? pr.dr.data() : nullptr,
            record_work_ && pr.dl.size() == m_ ? pr.dl.data() : nullptr,
            xp_.data(),
            yp_.data(),
            geom_lazy_,
            true,
            pair_class_.data(),
            class_constants_.data(),
            model.w,
            &box,
            indexed_pairs_.data(),
            run_bonded_.data(),
            pair_segments_.data()};
}

FastPath::UpdateArgs FastPath::update_args(const Model& model, double dt, const ElementStore&,
                                           PairStore& pr) {
    // σ_v and τ_v go to the pair store too only when recorded.
    const bool record = record_work_ && pr.sigma_v.size() == m_ && pr.tau_v.size() == m_;
    UpdateArgs u{};
    u.pi = pr.i.data(), u.pj = pr.j.data(), u.eta = pr.eta.data();
    u.sigma = pr.sigma.data(), u.tau = pr.tau.data(), u.qi = pr.qi.data();
    u.sv_out = record ? pr.sigma_v.data() : nullptr;
    u.tv_out = record ? pr.tau_v.data() : nullptr;
    u.cls = pair_class_.data(), u.table = class_constants_.data();
    u.visc_scale = 1.0 / (dt * model.d), u.friction = model.friction;
    u.w = model.w, u.S = model.S;
    u.indexed = indexed_pairs_.data();
    u.run_bonded = run_bonded_.data();
    u.segments = pair_segments_.data();
    return u;
}

FastPath::GatherArgs FastPath::gather_args(const Model& model, const FractureRule* rule,
                                           ElementStore& el, bool store_sigma, bool store_occ) {
    GatherArgs g{};
    g.law = model.law.data();
    g.ix_begin = ix_begin_.data();
    g.ix_face = ix_face_.data();
    g.ix_law = ix_law_.data();
    g.subs = sub_ranges_.data();
    g.th = el.theta.data();
    g.th_old = el.theta_old.data();
    g.vol = el.vol.data();
    g.dvol = record_work_ && el.dvol.size() == n_ ? el.dvol.data() : nullptr;
    g.a = record_work_ && el.a.size() == n_ ? el.a.data() : nullptr;
    g.occ = store_occ ? el.occupancy.data() : nullptr;
    g.occ_out = el.occupancy.data();
    g.occ_full = occ_full_;
    g.x = el.x.data();
    g.y = el.y.data();
    g.xp = g.yp = nullptr;
    g.sxx = store_sigma ? el.sxx.data() : nullptr;
    g.syy = store_sigma ? el.syy.data() : nullptr;
    g.sxy = store_sigma ? el.sxy.data() : nullptr;
    g.szz = store_sigma ? el.szz.data() : nullptr;
    g.fx = el.fx.data();
    g.fy = el.fy.data();
    g.tq = el.torque.data();
    if (rule) {
        bound_ = von_mises_bound(*rule);
        g.bound = bound_ > 0;
        g.q_safe = bound_;
    }
    return g;
}

int FastPath::lag() const {
    return (reach_ + block_elements - 1) / block_elements;
}

int FastPath::sweep_regions(bool par) const {
    // 1 without threads, else about 4 per thread of at least 4L + 4 blocks.
    if (!par)
        return 1;
    return std::max(1, std::min(4 * threads_, blocks_ / (4 * lag() + 4)));
}

void FastPath::prepare_work(bool fused) {
    const bool par = parallel();
    const int team = par ? threads_ : 1;
    const int regions = fused ? sweep_regions(par) : 0;
    const int key[3] = {fused ? 1 : 0, fused ? team : 0, regions};
    if (std::equal(key, key + 3, work_key_))
        return;
    std::copy(key, key + 3, work_key_);
    block_slot_.assign(static_cast<std::size_t>(blocks_), -1);
    int slots = 0;
    if (!fused) {
        // Phase by phase: every block's values live from one phase to the next.
        for (int b = 0; b < blocks_; ++b)
            block_slot_[b] = slots++;
        ring_ = 1;
    } else {
        // A block's values are written by K(b) and U(b) and last read by F(b), 2L blocks later
        // in the sweep: a ring of 2L + 1 slots per thread. The blocks that the threaded sweep
        // leaves for after its barriers, and those whose values these read (the first and the
        // last 2L blocks of a region but at the ends of the sample), keep theirs.
        const int L = lag();
        for (int r = 0; r < regions; ++r) {
            const int S = static_cast<int>(static_cast<long>(blocks_) * r / regions);
            const int E = static_cast<int>(static_cast<long>(blocks_) * (r + 1) / regions);
            for (int b = S; b < E; ++b)
                if ((S != 0 && b < S + 2 * L) || (E != blocks_ && b >= E - 2 * L))
                    block_slot_[b] = slots++;
        }
        ring_ = std::max(1, std::min(2 * L + 1, blocks_));
        // The ring's blocks: −1 − (block mod ring), so that WorkMap::at needs no division.
        for (int b = 0; b < blocks_; ++b)
            if (block_slot_[b] < 0)
                block_slot_[b] = -1 - b % ring_;
    }
    ring_base_ = slots;
    slots += fused ? team * ring_ : 0;
    const std::size_t P = static_cast<std::size_t>(work_p_);
    work_d_.resize(static_cast<std::size_t>(slots) * work_doubles * P);
    work_i_.resize(static_cast<std::size_t>(slots) * P);
    work_e_.resize(static_cast<std::size_t>(slots) * block_elements);
}

FastPath::WorkMap FastPath::work_map(int thread) {
    return {work_d_.data(),
            work_i_.data(),
            work_e_.data(),
            work_p_,
            block_slot_.data(),
            ring_,
            ring_base_ + thread * ring_};
}

void FastPath::kinematics(const Box& box, const Model& model, ElementStore& el, PairStore& pr) {
    prepare_work(false);
    box_ = box;
    update_geometry(pr); // phase by phase, the committed geometry is in the store
    const KinArgs k = kin_args(box, model, el, pr);
    const bool periodic = box.periodic_x || box.periodic_y;
    const Kernels& K = kernels(isa_index_);
    const PairSegment* seg = pair_segments_.data();
    const WorkMap wm = work_map(0);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads_) if (parallel())
    for (long s = 0; s < count(pair_segments_.size()); ++s)
        K.kinematics(k, seg[s], periodic, wm);
}

void FastPath::mean_stress(const Model& model, ElementStore& el, const PairStore&) {
    prepare_work(false);
    const GatherArgs g = gather_args(model, nullptr, el);
    const Kernels& K = kernels(isa_index_);
    const ElementSegment* seg = element_segments_.data();
    const WorkMap wm = work_map(0);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads_) if (parallel())
    for (long s = 0; s < count(element_segments_.size()); ++s)
        K.mean_stress(g, seg[s], wm);
    occ_stale_ = false;
}

void FastPath::pair_update(const Model& model, double dt, const ElementStore& el, PairStore& pr) {
    prepare_work(false);
    const UpdateArgs u = update_args(model, dt, el, pr);
    const Kernels& K = kernels(isa_index_);
    const PairSegment* seg = pair_segments_.data();
    const WorkMap wm = work_map(0);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads_) if (parallel())
    for (long s = 0; s < count(pair_segments_.size()); ++s)
        K.update(u, seg[s], wm);
}

void FastPath::tensors_forces(const Model& model, const FractureRule& rule, ElementStore& el,
                              const PairStore&) {
    prepare_work(false);
    const GatherArgs g = gather_args(model, &rule, el);
    const Kernels& K = kernels(isa_index_);
    const ElementSegment* seg = element_segments_.data();
    const WorkMap wm = work_map(0);
    bool hot = false;
#pragma omp parallel for schedule(dynamic, 1) reduction(||                                         \
                                                        : hot)                                     \
    num_threads(threads_) if (parallel())
    for (long s = 0; s < count(element_segments_.size()); ++s)
        hot = K.tensors_forces(g, seg[s], wm) || hot;
    any_hot_ = hot;
    sigma_stale_ = false;
}

void FastPath::sweep(const Box& box, const Model& model, double dt, const FractureRule& rule,
                     ElementStore& el, PairStore& pr, double kick_damping, const Drift* drift) {
    // Block b's kinematics (K) needs only the positions. Its mean-stress gather (M) needs K of
    // the pairs of its elements, whose j lie in blocks b .. b + L (L = ⌈reach/block⌉); its pair
    // update (U) needs M of the elements of its pairs, in blocks b − L .. b; its tensors and
    // forces (F) need U of blocks b .. b + L. One pass k = 0, 1, … does K(k), M(k − L),
    // U(k − L), F(k − 2L): the data of a step is read from memory about once and reused from
    // the cache. With threads, the blocks are cut into regions that threads sweep in parallel
    // (dynamic schedule); the blocks whose dependencies cross a region boundary are done after
    // the sweep, phase by phase, between barriers. Every item is computed from the same inputs
    // as in the phase-by-phase loops, so the results are the same.
    // The pairs' work values of a block (Δr, Δl, the predictor's terms, σ_v, τ_v) go to a
    // ring of slots per thread that is reused every 2L + 1 blocks (prepare_work), so they are
    // not written to memory.
    prepare_work(true);
    const UpdateArgs u = update_args(model, dt, el, pr);
    // σ̄ is needed by criteria() every step unless the von Mises bound applies (which then
    // recomputes what it needs on a step with an element near the threshold).
    const bool store_sigma = store_fields_ || (rule.enabled() && !(von_mises_bound(rule) > 0));
    GatherArgs g = gather_args(model, &rule, el, store_sigma, store_fields_);
    // The committed r, n go to the store when σ̄ does (then every reader of the store has
    // them); else they are recomputed at the next step from the positions of this commit,
    // xp_ = x and yp_ = y, set by the mean-stress gather once the block's last pair is done.
    const bool store_geom = store_sigma;
    KinArgs k = kin_args(box, model, el, pr);
    k.store_geom = store_geom;
    if (!store_geom) {
        g.xp = xp_.data();
        g.yp = yp_.data();
    }
    box_ = box;
    char* const hot_block = hot_block_.data();
    char* const occ_stored = occ_stored_.data();
    const bool periodic = box.periodic_x || box.periodic_y;
    const Kernels& K = kernels(isa_index_);
    const PairSegment* pseg = pair_segments_.data();
    const ElementSegment* eseg = element_segments_.data();
    const int* pblk = pair_block_.data();
    const int* eblk = element_block_.data();
    const int nb = blocks_;
    const int L = lag();
    const bool par = parallel();
    const int regions = sweep_regions(par);
    auto region_begin = [&](int r) {
        return static_cast<int>(static_cast<long>(nb) * r / regions);
    };
    auto do_k = [&](int b, const WorkMap& wm) {
        for (int s = pblk[b]; s < pblk[b + 1]; ++s)
            K.kinematics(k, pseg[s], periodic, wm);
    };
    auto do_m = [&](int b, const WorkMap& wm) {
        for (int s = eblk[b]; s < eblk[b + 1]; ++s)
            occ_stored[s] = K.mean_stress(g, eseg[s], wm) ? 1 : 0;
    };
    auto do_u = [&](int b, const WorkMap& wm) {
        for (int s = pblk[b]; s < pblk[b + 1]; ++s)
            K.update(u, pseg[s], wm);
    };
    // With a drift, block b's first half kick, drift and imposed positions (D) come right
    // before K(b): K(b) reads the positions of blocks b − L .. b only.
    const KickArgs kd = kick_args(el, dt, drift ? drift->mass_damping : 0.0);
    auto do_d = [&](int b) {
        for (int s = eblk[b]; s < eblk[b + 1]; ++s)
            K.kick(kd, eseg[s], true);
        drift->constraints->impose_positions(
            drift->time, el, b * block_elements,
            std::min((b + 1) * block_elements, static_cast<int>(n_)));
    };
    const bool kick = kick_damping >= 0;
    const KickArgs ka = kick_args(el, dt, kick ? kick_damping : 0.0);
    auto do_f = [&](int b, const WorkMap& wm) {
        bool hot = false;
        for (int s = eblk[b]; s < eblk[b + 1]; ++s) {
            hot = K.tensors_forces(g, eseg[s], wm) || hot;
            if (kick) // the segment's forces are final
                K.kick(ka, eseg[s], false);
        }
        hot_block[b] = hot ? 1 : 0;
        return hot;
    };
    // Which items of region [S, E) its own sweep can do (the others wait for the barriers).
    struct Region {
        int S, E, nb, L;
        bool m_ok(int b) const { return b + L < E || E == nb; }
        bool low_ok(int b) const { return b - L >= S || S == 0; }
        bool u_ok(int b) const { return m_ok(b) && low_ok(b); }
        bool f_ok(int b) const { return low_ok(b) && m_ok(std::min(b + L, nb - 1)); }
        // D of the last L blocks is done before the sweep: the next region's K reads them.
        bool d_ok(int b) const { return b < E - L || E == nb; }
    };
    bool hot = false;
#pragma omp parallel num_threads(threads_) if (par)
    {
        // This thread's ring; the blocks left for after the barriers have their own slots.
        const WorkMap wm = work_map(thread_id());
        if (drift && regions > 1) {
#pragma omp for schedule(dynamic, 1)
            for (int r = 0; r < regions; ++r) {
                const Region R{region_begin(r), region_begin(r + 1), nb, L};
                for (int b = R.S; b < R.E; ++b)
                    if (!R.d_ok(b))
                        do_d(b);
            }
        }
#pragma omp for schedule(dynamic, 1) reduction(|| : hot)
        for (int r = 0; r < regions; ++r) {
            const Region R{region_begin(r), region_begin(r + 1), nb, L};
            for (int kb = R.S; kb < R.E + 2 * L; ++kb) {
                if (kb < R.E) {
                    if (drift && R.d_ok(kb))
                        do_d(kb);
                    do_k(kb, wm);
                }
                const int b1 = kb - L, b2 = kb - 2 * L;
                if (b1 >= R.S && b1 < R.E) {
                    if (R.m_ok(b1))
                        do_m(b1, wm);
                    if (R.u_ok(b1))
                        do_u(b1, wm);
                }
                if (b2 >= R.S && b2 < R.E && R.f_ok(b2))
                    hot = do_f(b2, wm) || hot;
            }
        }
        if (regions > 1) {
#pragma omp for schedule(dynamic, 1)
            for (int r = 0; r < regions; ++r) {
                const Region R{region_begin(r), region_begin(r + 1), nb, L};
                for (int b = R.S; b < R.E; ++b)
                    if (!R.m_ok(b))
                        do_m(b, wm);
            }
#pragma omp for schedule(dynamic, 1)
            for (int r = 0; r < regions; ++r) {
                const Region R{region_begin(r), region_begin(r + 1), nb, L};
                for (int b = R.S; b < R.E; ++b)
                    if (!R.u_ok(b))
                        do_u(b, wm);
            }
#pragma omp for schedule(dynamic, 1) reduction(|| : hot)
            for (int r = 0; r < regions; ++r) {
                const Region R{region_begin(r), region_begin(r + 1), nb, L};
                for (int b = R.S; b < R.E; ++b)
                    if (!R.f_ok(b))
                        hot = do_f(b, wm) || hot;
            }
        }
    }
    any_hot_ = hot;
    sigma_stale_ = !store_sigma;
    occ_stale_ = !store_fields_;
    geom_lazy_ = !store_geom;
}

void FastPath::update_geometry(PairStore& pr) {
    if (!geom_lazy_)
        return;
    // What the commit wrote: the plain difference in a box without periodic images (delta is
    // then exactly that), the minimum image otherwise.
    for (std::size_t p = 0; p < m_; ++p) {
        const int i = pr.i[p], j = pr.j[p];
        const Vec2 d = box_.delta({xp_[i], yp_[i]}, {xp_[j], yp_[j]});
        ops::pair_axis(d.x, d.y, pr.r[p], pr.nx[p], pr.ny[p]);
    }
    geom_lazy_ = false;
}

double FastPath::von_mises_bound(const FractureRule& rule) {
    const double Y = rule.params.tensile_strength;
    if (rule.params.kind != CriterionKind::von_mises || rule.face_tensor || !std::isfinite(Y) ||
        !(Y > 0))
        return 0.0;
    return (0.99 * Y) * (0.99 * Y);
}

void FastPath::element_stress(ElementStore& el, const PairStore& pr, int e0, int e1) const {
    // The faces in ascending pair order, inactive ones skipped: the sums of the gathers and of
    // the reference scatter (an inactive face adds +0.0 there, which changes no sum).
    const double w = w_;
    for (int e = e0; e < e1; ++e) {
        double xx = 0.0, yy = 0.0, xy = 0.0;
        for (int k = adj_begin_[e]; k < adj_begin_[e + 1]; ++k) {
            const std::uint32_t p = adj_[k] >> 1;
            if (!ops::face_active(pr.bonded[p] != 0, pr.sigma[p]))
                continue;
            double nx = 0, ny = 0;
            if (geom_lazy_) { // the normals of the last commit, from its positions
                const int i = pr.i[p], j = pr.j[p];
                const Vec2 d = box_.delta({xp_[i], yp_[i]}, {xp_[j], yp_[j]});
                double r = 0;
                ops::pair_axis(d.x, d.y, r, nx, ny);
            } else {
                nx = pr.nx[p];
                ny = pr.ny[p];
            }
            const ops::FaceTensor t = ops::face_tensor(pr.sigma[p], pr.tau[p], nx, ny, w);
            xx += t.xx;
            yy += t.yy;
            xy += t.xy;
        }
        el.sxx[e] = xx;
        el.syy[e] = yy;
        el.sxy[e] = xy;
        el.szz[e] = zz_factor_[el.material[e]] * (xx + yy);
    }
}

void FastPath::update_fields(ElementStore& el, PairStore& pr) {
    update_geometry(pr);
    if (sigma_stale_)
        element_stress(el, pr, 0, static_cast<int>(n_));
    if (occ_stale_) {
        for (std::size_t s = 0; s < element_segments_.size(); ++s) {
            if (occ_stored_[s])
                continue;
            const ElementSegment& seg = element_segments_[s];
            for (int e = seg.e0; e < seg.e0 + seg.len; ++e)
                el.occupancy[e] = occ_full_[adj_begin_[e + 1] - adj_begin_[e]];
        }
    }
    sigma_stale_ = occ_stale_ = false;
}

void FastPath::criteria(const FractureRule& rule, ElementStore& el, const PairStore& pr,
                        std::vector<BreakEvent>& out) {
    if (!rule.enabled())
        return;
    // von Mises on the pair tensor Σ = ½(σ̄_i + σ̄_j): f = √q(Σ)/Y with q = von_mises_sq, a
    // positive semi-definite quadratic form, so q(Σ) ≤ ½(q(σ̄_i) + q(σ̄_j)). The gather has
    // checked q of every element; a pair with ½(q_i + q_j) < (0.99 Y)² has f < 1 beyond any
    // rounding, and when no element reaches (0.99 Y)² no pair can break. The exact index (the
    // shared evaluator, as in the reference) is computed for the other pairs, so the breaking pairs
    // and their indices are those of the reference.
    const bool bound = bound_ > 0 && bound_ == von_mises_bound(rule);
    if (bound && !any_hot_)
        return;
    if (sigma_stale_ && bound) {
        // σ̄ was not stored by the sweep. A pair can break only if its i or j reached the bound
        // (q_i, q_j < (0.99 Y)² gives ½(q_i + q_j) < (0.99 Y)² in floating point too, and a
        // NaN counts as hot): the pairs of the blocks c with a hot block in c − L … c (a pair is
        // in the block of j, and i ≥ j − L·block). Their elements lie within L blocks of a hot
        // one; σ̄ is recomputed there (the faces are still as in the sweep: no break yet).
        const int L = lag();
        const std::size_t first = out.size();
        for (int c = 0; c < blocks_; ++c) {
            char a = 0, b = 0;
            for (int d = std::max(0, c - L); d <= c; ++d)
                a |= hot_block_[d];
            for (int d = std::max(0, c - L); d <= std::min(blocks_ - 1, c + L); ++d)
                b |= hot_block_[d];
            need_pairs_[c] = a;
            need_stress_[c] = b;
        }
        for (int c = 0; c < blocks_; ++c)
            if (need_stress_[c])
                element_stress(el, pr, c * block_elements,
                               std::min((c + 1) * block_elements, static_cast<int>(n_)));
        auto q = [&](int e) {
            return ops::von_mises_sq(el.sxx[e], el.syy[e], el.sxy[e], el.szz[e]);
        };
        auto pair = [&](int p) {
            if (!pr.bonded[p] || (rule.interface_only && !pr.interface[p]))
                return;
            const int i = pr.i[p], j = pr.j[p];
            if (0.5 * (q(i) + q(j)) < bound_)
                return;
            const Stress si{el.sxx[i], el.syy[i], el.sxy[i], el.szz[i]};
            const Stress sj{el.sxx[j], el.syy[j], el.sxy[j], el.szz[j]};
            const double f = failure_index(pair_stress(si, sj), pr.sigma[p], rule.params);
            if (f >= 1.0)
                out.push_back({p, f});
        };
        for (int c = 0; c < blocks_; ++c) {
            if (!need_pairs_[c])
                continue;
            for (int s = pair_block_[c]; s < pair_block_[c + 1]; ++s) {
                const PairSegment& seg = pair_segments_[s];
                for (int t = 0; t < seg.len; ++t)
                    pair(seg.i0 < 0 ? indexed_pairs_[seg.p0 + t] : seg.p0 + t);
            }
        }
        std::sort(out.begin() + static_cast<long>(first), out.end(),
                  [](const BreakEvent& x, const BreakEvent& y) { return x.pair < y.pair; });
        return;
    }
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
    const double q_safe = bound_;
    auto q = [&](int e) { return ops::von_mises_sq(sxx[e], syy[e], sxy[e], szz[e]); };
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
            if (bound && 0.5 * (q(i) + q(j)) < q_safe)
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

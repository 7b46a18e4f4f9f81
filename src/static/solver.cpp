#include "static/solver.hpp"

#include <suitesparse/cholmod.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

extern "C" void dsyrk_(const char* uplo, const char* trans, const int* n, const int* k,
                       const double* alpha, const double* a, const int* lda, const double* beta,
                       double* c, const int* ldc); // BLAS (OpenBLAS via CHOLMOD's dependency)

namespace mcafrac::qs {

namespace {

/// BLAS threads for the scope of a CHOLMOD call (OpenBLAS follows omp_get_max_threads()). One by
/// default: the solves of single vectors call BLAS-2 on small supernodes, where threads only add
/// synchronisation; a threaded factorisation sums in another order (results then depend on the
/// thread count at round-off); and threaded BLAS slows down by an order of magnitude as soon as
/// another process shares the cores (docs/quasi_static.md §4.2, "Threads"). The condensation's
/// large calls take run.blas_threads.
class BlasThreads {
public:
#ifdef _OPENMP
    explicit BlasThreads(int n = 1) : saved_(omp_get_max_threads()) {
        omp_set_num_threads(std::max(1, n));
    }
    ~BlasThreads() {
        omp_set_num_threads(saved_);
    }
#else
    explicit BlasThreads(int = 1) {}
#endif
    BlasThreads(const BlasThreads&) = delete;
    BlasThreads& operator=(const BlasThreads&) = delete;

private:
    int saved_ = 1;
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// A CHOLMOD view of compressed-column arrays (no copy).
cholmod_sparse sparse_view(std::size_t nrow, std::size_t ncol, const std::int64_t* p,
                           const std::int64_t* i, const double* x, std::size_t nz, int stype) {
    cholmod_sparse a{};
    a.nrow = nrow;
    a.ncol = ncol;
    a.nzmax = std::max<std::size_t>(1, nz);
    a.p = const_cast<std::int64_t*>(p);
    a.i = const_cast<std::int64_t*>(i);
    a.x = const_cast<double*>(x);
    a.stype = stype;
    a.itype = CHOLMOD_LONG;
    a.xtype = CHOLMOD_REAL;
    a.dtype = CHOLMOD_DOUBLE;
    a.sorted = 1;
    a.packed = 1;
    return a;
}

} // namespace

FreeDofs::FreeDofs(const StaticModel& m) {
    index.assign(m.dofs(), -1);
    for (std::size_t e = 0; e < m.elements(); ++e)
        for (int c = 0; c < 3; ++c)
            if (!(m.prescribed(e) & (1u << c))) {
                index[3 * e + c] = std::int64_t(global.size());
                global.push_back(int(3 * e + c));
            }
}

FreeDofs::FreeDofs(const StaticModel& m, const std::vector<std::uint8_t>& elements) {
    index.assign(m.dofs(), -1);
    for (std::size_t e = 0; e < m.elements(); ++e)
        if (elements[e])
            for (int c = 0; c < 3; ++c)
                if (!(m.prescribed(e) & (1u << c))) {
                    index[3 * e + c] = std::int64_t(global.size());
                    global.push_back(int(3 * e + c));
                }
}

double regularization(const StaticModel& m, const FreeDofs& f, std::int64_t k, double reg) {
    return f.global[k] % 3 == 2 ? reg * m.model().R * m.model().R : reg;
}

SparseUpper assemble(const StaticModel& m, const FreeDofs& f, double reg) {
    const std::size_t n = m.elements();
    // Two-hop neighbourhoods of the elements with a DOF in f only (f may be a subset).
    std::vector<std::uint8_t> has(n, 0);
    for (const int g : f.global)
        has[std::size_t(g / 3)] = 1;
    const auto two_hop = m.coupling(&has);
    SparseUpper a;
    a.n = f.size();
    a.col_ptr.assign(a.n + 1, 0);
    // Pattern: translations couple within two hops (the many-body terms), rotations with the
    // element and its direct neighbours (the tangential springs).
    auto one_hop = [&](std::size_t e, int other) {
        if (int(e) == other)
            return true;
        for (const int* it = m.incident_begin(e); it != m.incident_end(e); ++it)
            if (m.pair_i(*it) == other || m.pair_j(*it) == other)
                return true;
        return false;
    };
    auto rows_of = [&](std::size_t e, int c, std::int64_t col, auto&& emit) {
        for (const int o : two_hop[e]) {
            const bool near = one_hop(e, o);
            for (int c2 = 0; c2 < 3; ++c2) {
                if ((c == 2 || c2 == 2) && !near)
                    continue;
                const std::int64_t r = f.index[3 * o + c2];
                if (r >= 0 && r <= col)
                    emit(r);
            }
        }
    };
    for (std::size_t e = 0; e < n; ++e)
        for (int c = 0; c < 3; ++c) {
            const std::int64_t col = f.index[3 * e + c];
            if (col < 0)
                continue;
            std::int64_t count = 0;
            rows_of(e, c, col, [&](std::int64_t) { ++count; });
            a.col_ptr[col + 1] = count;
        }
    for (std::int64_t k = 0; k < a.n; ++k)
        a.col_ptr[k + 1] += a.col_ptr[k];
    a.row.resize(a.col_ptr[a.n]);
    a.val.assign(a.col_ptr[a.n], 0.0);
    for (std::size_t e = 0; e < n; ++e)
        for (int c = 0; c < 3; ++c) {
            const std::int64_t col = f.index[3 * e + c];
            if (col < 0)
                continue;
            std::int64_t pos = a.col_ptr[col];
            rows_of(e, c, col, [&](std::int64_t r) { a.row[pos++] = r; });
            std::sort(a.row.begin() + a.col_ptr[col], a.row.begin() + a.col_ptr[col + 1]);
        }
    auto add = [&](const RankOne& t) {
        for (int x = 0; x < t.size; ++x) {
            const std::int64_t col = f.index[t.dof[x]];
            if (col < 0)
                continue;
            for (int y = 0; y < t.size; ++y) {
                const std::int64_t r = f.index[t.dof[y]];
                if (r < 0 || r > col)
                    continue;
                const auto b = a.row.begin() + a.col_ptr[col],
                           e = a.row.begin() + a.col_ptr[col + 1];
                const auto it = std::lower_bound(b, e, r);
                if (it == e || *it != r)
                    throw std::logic_error("qs::assemble: entry outside the pattern");
                a.val[it - a.row.begin()] += t.coef * t.val[x] * t.val[y];
            }
        }
    };
    RankOne terms[2];
    for (std::size_t p = 0; p < m.pairs(); ++p)
        for (int k = 0, nt = m.pair_terms(p, terms); k < nt; ++k)
            add(terms[k]);
    for (std::size_t e = 0; e < n; ++e)
        for (int k = 0, nt = m.element_terms(e, terms); k < nt; ++k)
            add(terms[k]);
    if (reg > 0)
        for (std::int64_t col = 0; col < a.n; ++col) // the diagonal is its column's last row
            a.val[a.col_ptr[col + 1] - 1] += regularization(m, f, col, reg);
    return a;
}

SparseUpper restrict_upper(const SparseUpper& a, const std::vector<std::int64_t>& map,
                           std::int64_t size) {
    SparseUpper out;
    out.n = size;
    out.col_ptr.assign(size + 1, 0);
    for (std::int64_t col = 0; col < a.n; ++col) {
        if (map[col] < 0)
            continue;
        for (std::int64_t q = a.col_ptr[col]; q < a.col_ptr[col + 1]; ++q)
            if (map[a.row[q]] >= 0) {
                out.row.push_back(map[a.row[q]]);
                out.val.push_back(a.val[q]);
            }
        out.col_ptr[map[col] + 1] = std::int64_t(out.row.size());
    }
    for (std::int64_t k = 0; k < size; ++k)
        out.col_ptr[k + 1] = std::max(out.col_ptr[k + 1], out.col_ptr[k]);
    return out;
}

SparseUpper add_upper(const SparseUpper& a, double alpha, const SparseUpper& b, double beta) {
    SparseUpper out;
    out.n = a.n;
    out.col_ptr.assign(a.n + 1, 0);
    for (std::int64_t col = 0; col < a.n; ++col) {
        std::int64_t p = a.col_ptr[col], q = b.col_ptr[col];
        const std::int64_t pe = a.col_ptr[col + 1], qe = b.col_ptr[col + 1];
        while (p < pe || q < qe) {
            const std::int64_t ra = p < pe ? a.row[p] : a.n, rb = q < qe ? b.row[q] : a.n;
            const std::int64_t r = std::min(ra, rb);
            double v = 0;
            if (ra == r)
                v += alpha * a.val[p++];
            if (rb == r)
                v += beta * b.val[q++];
            out.row.push_back(r);
            out.val.push_back(v);
        }
        out.col_ptr[col + 1] = std::int64_t(out.row.size());
    }
    return out;
}

void multiply_upper(const SparseUpper& a, const std::vector<double>& x, std::vector<double>& y) {
    y.assign(a.n, 0.0);
    for (std::int64_t col = 0; col < a.n; ++col)
        for (std::int64_t q = a.col_ptr[col]; q < a.col_ptr[col + 1]; ++q) {
            const std::int64_t r = a.row[q];
            y[r] += a.val[q] * x[col];
            if (r != col)
                y[col] += a.val[q] * x[r];
        }
}

/// The most terms that CholmodSolver::Impl::updown applies in one pass over L.
constexpr int kUpdownWidth = 8;

struct CholmodSolver::Impl {
    cholmod_common c;
    cholmod_factor* symbolic = nullptr;
    cholmod_factor* L = nullptr;
    std::vector<std::int64_t> inv_perm;
    // Our solves with the updatable (simplicial LDLᵀ) factor (docs/quasi_static.md §4). Its
    // pattern never changes between factorisations (the intact lattice's pattern holds every
    // update), so it is described once per factorisation: consecutive columns whose patterns
    // nest (column c's rows are c + 1 and those of column c + 1) form a supernode, whose columns
    // share one set of rows below it, stored as runs of consecutive rows. A solve gathers a
    // supernode's shared rows once into a contiguous buffer and works on it four columns at a
    // time (and scatters it back in the forward solve), instead of gathering per column.
    struct Supernode {
        std::int64_t first, last;        ///< its columns first..last − 1
        std::int64_t run_begin, run_end; ///< its shared rows: runs[run_begin..run_end)
        std::int64_t parent;             ///< the smallest shared row (the etree parent), or −1
    };
    std::vector<Supernode> sn;       ///< empty = not built for the current factor
    std::vector<std::int64_t> sn_of; ///< per column: its supernode
    std::vector<std::int32_t> run_row, run_len;
    std::vector<std::int64_t> mark, reach; ///< solve_subset: marks per supernode, the reach
    std::int64_t stamp = 0;
    std::vector<double> y;                ///< work vector, by position
    std::vector<std::int64_t> all;        ///< every supernode, ascending
    std::int64_t max_shared = 0;          ///< the largest number of shared rows of a supernode
    std::vector<double> uw[kUpdownWidth]; ///< updown: the terms' work vectors, by position (zero)
    void prepare();
    /// L D Lᵀ ← L D Lᵀ + sign Σ_t c_t c_tᵀ for k ≤ kUpdownWidth columns c_t, given in uw[0..k) by
    /// position (uw is zero again on return). Returns false when an entry of D would not stay
    /// positive (L is then partly modified: factorise afresh). nz: the positions of the columns'
    /// nonzeros.
    bool updown(int k, double sign, const std::vector<std::int64_t>& nz);
    /// reach ← the supernodes of the positions that each_position(add) passes to add, and their
    /// ancestors (every row of a column is an ancestor; the parent of a supernode is that of its
    /// smallest shared row), ascending: descendants before ancestors.
    template <class Each> void find_reach(Each&& each_position) {
        ++stamp;
        reach.clear();
        each_position([&](std::int64_t j) {
            for (std::int64_t id = sn_of[j]; id >= 0 && mark[id] != stamp;) {
                mark[id] = stamp;
                reach.push_back(id);
                const Supernode& s = sn[std::size_t(id)];
                id = s.parent >= 0 ? sn_of[s.parent] : -1;
            }
        });
        std::sort(reach.begin(), reach.end());
    }
    /// t ← yv at the shared rows of s (in order); returns their number.
    std::int64_t gather(const double* yv, const Supernode& s, double* t) const {
        std::int64_t m = 0;
        for (std::int64_t r = s.run_begin; r < s.run_end; ++r) {
            const double* src = yv + run_row[r];
            for (std::int32_t k = 0; k < run_len[r]; ++k)
                t[m++] = src[k];
        }
        return m;
    }
    /// yv at the shared rows of s ← t.
    void scatter(const double* t, const Supernode& s, double* yv) const {
        for (std::int64_t r = s.run_begin; r < s.run_end; ++r) {
            double* dst = yv + run_row[r];
            for (std::int32_t k = 0; k < run_len[r]; ++k)
                dst[k] = *t++;
        }
    }
    /// yv ← D⁻¹ L⁻¹ yv over the supernodes ids (ascending).
    void forward(double* yv, const std::vector<std::int64_t>& ids) const;
    /// yv ← L⁻ᵀ yv over the supernodes ids, descending.
    void backward(double* yv, const std::vector<std::int64_t>& ids) const;

    Impl() { cholmod_l_start(&c); }
    ~Impl() {
        if (L)
            cholmod_l_free_factor(&L, &c);
        if (symbolic)
            cholmod_l_free_factor(&symbolic, &c);
        cholmod_l_finish(&c);
    }
};

void CholmodSolver::Impl::prepare() {
    if (!sn.empty())
        return;
    const auto n = std::int64_t(L->n);
    const auto* lp = static_cast<const std::int64_t*>(L->p);
    const auto* li = static_cast<const std::int64_t*>(L->i);
    const auto* lnz = static_cast<const std::int64_t*>(L->nz);
    // Column col + 1 continues the supernode of col when col's rows below the diagonal are col + 1
    // followed by exactly the rows of col + 1.
    auto nests = [&](std::int64_t col) {
        if (lnz[col] != lnz[col + 1] + 1 || lnz[col] < 2 || li[lp[col] + 1] != col + 1)
            return false;
        for (std::int64_t q = 2; q < lnz[col]; ++q)
            if (li[lp[col] + q] != li[lp[col + 1] + q - 1])
                return false;
        return true;
    };
    sn.clear();
    max_shared = 0;
    sn_of.assign(std::size_t(n), 0);
    run_row.clear();
    run_len.clear();
    for (std::int64_t j = 0; j < n;) {
        std::int64_t e = j + 1;
        while (e < n && nests(e - 1))
            ++e;
        // The shared rows: those of the last column, below the diagonal.
        Supernode s{j, e, std::int64_t(run_row.size()), 0, -1};
        const std::int64_t col = e - 1;
        for (std::int64_t q = lp[col] + 1; q < lp[col] + lnz[col]; ++q) {
            if (li[q] <= col)
                throw std::logic_error("CHOLMOD factor: a row above the diagonal");
            if (s.parent < 0 || li[q] < s.parent)
                s.parent = li[q];
            if (q > lp[col] + 1 && li[q] == li[q - 1] + 1)
                ++run_len.back();
            else {
                run_row.push_back(std::int32_t(li[q]));
                run_len.push_back(1);
            }
        }
        s.run_end = std::int64_t(run_row.size());
        max_shared = std::max(max_shared, lnz[col] - 1);
        for (std::int64_t k = j; k < e; ++k)
            sn_of[k] = std::int64_t(sn.size());
        sn.push_back(s);
        j = e;
    }
    mark.assign(sn.size(), 0);
    y.assign(std::size_t(n), 0.0);
    all.resize(sn.size());
    for (std::size_t t = 0; t < sn.size(); ++t)
        all[t] = std::int64_t(t);
    stamp = 0;
}

namespace {

// The kernels of our solves (CholmodSolver::Impl::forward, backward): four columns of a supernode
// at a time over m contiguous rows, the supernode's shared rows gathered into a buffer or its own
// rows below a group of four columns; column i's values v[i] are contiguous. Compiled twice (AVX2
// and the baseline, selected at load time): the same operations in the same order on four lanes, so
// both give the same bits. No multiply and add is fused: the AVX2 clone is not given FMA, and this
// file is compiled with -ffp-contract=off (CMakeLists.txt), which also holds for a build with
// -march flags that include FMA.
using V4 = double __attribute__((vector_size(32)));

// The kernels pass V4 by value to helpers that are internal to this file and inlined, so the
// note that this ABI differs with and without AVX does not apply.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"

inline V4 load4(const double* p) {
    V4 r;
    __builtin_memcpy(&r, p, sizeof r);
    return r;
}

inline void store4(double* p, V4 v) {
    __builtin_memcpy(p, &v, sizeof v);
}

/// t −= Σ_i v_i a_i over m contiguous rows (the forward solve's update of the gathered shared
/// rows of a supernode).
__attribute__((target_clones("avx2", "default"))) void
forward_rows(double* t, std::int64_t m, const double* const* vin, const double* a) {
    const double *v0 = vin[0], *v1 = vin[1], *v2 = vin[2], *v3 = vin[3];
    const V4 a0 = {a[0], a[0], a[0], a[0]}, a1 = {a[1], a[1], a[1], a[1]},
             a2 = {a[2], a[2], a[2], a[2]}, a3 = {a[3], a[3], a[3], a[3]};
    std::int64_t k = 0;
    for (; k + 4 <= m; k += 4)
        store4(t + k, load4(t + k) - ((load4(v0 + k) * a0 + load4(v1 + k) * a1) +
                                      (load4(v2 + k) * a2 + load4(v3 + k) * a3)));
    for (; k < m; ++k)
        t[k] -= (v0[k] * a[0] + v1[k] * a[1]) + (v2[k] * a[2] + v3[k] * a[3]);
}

/// sum_i = Σ_k v_i[k] t[k] over m contiguous rows (the backward solve's products with the
/// gathered shared rows). Row k goes to lane k mod 4; the lanes are added at the end,
/// (l0 + l1) + (l2 + l3).
__attribute__((target_clones("avx2", "default"))) void
backward_rows(const double* t, std::int64_t m, const double* const* vin, double* sum) {
    const double *v0 = vin[0], *v1 = vin[1], *v2 = vin[2], *v3 = vin[3];
    V4 s0 = {0, 0, 0, 0}, s1 = s0, s2 = s0, s3 = s0;
    std::int64_t k = 0;
    for (; k + 4 <= m; k += 4) {
        const V4 x = load4(t + k);
        s0 += load4(v0 + k) * x;
        s1 += load4(v1 + k) * x;
        s2 += load4(v2 + k) * x;
        s3 += load4(v3 + k) * x;
    }
    for (int l = 0; k < m; ++k, ++l) {
        s0[l] += v0[k] * t[k];
        s1[l] += v1[k] * t[k];
        s2[l] += v2[k] * t[k];
        s3[l] += v3[k] * t[k];
    }
    sum[0] = (s0[0] + s0[1]) + (s0[2] + s0[3]);
    sum[1] = (s1[0] + s1[1]) + (s1[2] + s1[3]);
    sum[2] = (s2[0] + s2[1]) + (s2[2] + s2[3]);
    sum[3] = (s3[0] + s3[1]) + (s3[2] + s3[3]);
}

/// The rank-one transformations of one column of L over m contiguous rows, for the K ≤ 8 terms
/// whose work vectors w[t] have a nonzero at the column (method C1, Impl::updown): per row, in
/// the order t = 0 … K − 1, with w the row's value before the term,
///   L_t = γ_t L_{t−1} + β_t w,   w ← w − p_t L_{t−1}    (γ_t = d/d̄ = 1 − β_t p_t).
/// That is C1's L += β (w − p L) with its factor 1 − β p taken exactly as d/d̄; the chain from
/// one term's L to the next is then one product and one sum instead of two of each, which is
/// what limits this loop (the rows are in cache).
template <int K>
[[gnu::always_inline]] inline void updown_rows_k(double* __restrict lv, std::int64_t m,
                                                 double* const* w, const double* p,
                                                 const double* beta, const double* gamma) {
    double* __restrict wt[K];
    V4 pv[K], bv[K], gv[K];
    for (int t = 0; t < K; ++t) {
        wt[t] = w[t];
        pv[t] = V4{p[t], p[t], p[t], p[t]};
        bv[t] = V4{beta[t], beta[t], beta[t], beta[t]};
        gv[t] = V4{gamma[t], gamma[t], gamma[t], gamma[t]};
    }
    std::int64_t q = 0;
    for (; q + 4 <= m; q += 4) {
        V4 l = load4(lv + q);
        for (int t = 0; t < K; ++t) {
            const V4 wv = load4(wt[t] + q);
            store4(wt[t] + q, wv - pv[t] * l);
            l = gv[t] * l + bv[t] * wv;
        }
        store4(lv + q, l);
    }
    for (; q < m; ++q) {
        double l = lv[q];
        for (int t = 0; t < K; ++t) {
            const double wv = wt[t][q];
            wt[t][q] = wv - p[t] * l;
            l = gamma[t] * l + beta[t] * wv;
        }
        lv[q] = l;
    }
}

/// updown_rows_k<k> for 1 ≤ k ≤ K (inlined into the caller's clone).
template <int K>
[[gnu::always_inline]] inline void updown_rows_upto(int k, double* lv, std::int64_t m,
                                                    double* const* w, const double* p,
                                                    const double* beta, const double* gamma) {
    if constexpr (K > 1)
        if (k < K)
            return updown_rows_upto<K - 1>(k, lv, m, w, p, beta, gamma);
    updown_rows_k<K>(lv, m, w, p, beta, gamma);
}

__attribute__((target_clones("avx2", "default"))) void
updown_rows(double* lv, std::int64_t m, double* const* w, const double* p, const double* beta,
            const double* gamma, int k) {
    updown_rows_upto<kUpdownWidth>(k, lv, m, w, p, beta, gamma);
}

#pragma GCC diagnostic pop

/// v[i] ← the values of column g + i of L from row `row` on (lp[ci] + row − ci), for the columns
/// g … ge − 1 of a group of at most four; the missing ones repeat the last (their factor or
/// product is not used).
void group_columns(const double* lx, const std::int64_t* lp, std::int64_t g, std::int64_t ge,
                   std::int64_t row, const double* v[4]) {
    for (int i = 0; i < 4; ++i) {
        const std::int64_t ci = std::min(g + i, ge - 1);
        v[i] = lx + lp[ci] + row - ci;
    }
}

} // namespace

SymmetricProduct::SymmetricProduct(const SparseUpper& a, std::int64_t dense_min) : n_(a.n) {
    // Nonzeros per row of the symmetric matrix (both triangles).
    std::vector<std::int64_t> count(std::size_t(n_), 0);
    for (std::int64_t col = 0; col < n_; ++col)
        for (std::int64_t q = a.col_ptr[col]; q < a.col_ptr[col + 1]; ++q)
            if (a.val[q] != 0.0) {
                ++count[std::size_t(col)];
                if (a.row[q] != col)
                    ++count[std::size_t(a.row[q])];
            }
    std::vector<std::int64_t> pos(std::size_t(n_), -1);
    for (std::int64_t k = 0; k < n_; ++k)
        if (count[std::size_t(k)] > dense_min) {
            pos[std::size_t(k)] = std::int64_t(dense_idx_.size());
            dense_idx_.push_back(k);
        }
    const std::int64_t nd = std::int64_t(dense_idx_.size());
    std::int64_t in_block = 0; // nonzeros of the block's upper triangle
    for (const std::int64_t col : dense_idx_)
        for (std::int64_t q = a.col_ptr[col]; q < a.col_ptr[col + 1]; ++q)
            in_block += a.val[q] != 0.0 && pos[std::size_t(a.row[q])] >= 0;
    if (2 * in_block < nd * (nd + 1) / 2) { // not dense enough: all sparse
        dense_idx_.clear();
        pos.assign(std::size_t(n_), -1);
    }
    packed_.assign(std::size_t(dense_idx_.size() * (dense_idx_.size() + 1) / 2), 0.0);
    rest_.n = n_;
    rest_.col_ptr.assign(std::size_t(n_ + 1), 0);
    for (std::int64_t col = 0; col < n_; ++col) {
        for (std::int64_t q = a.col_ptr[col]; q < a.col_ptr[col + 1]; ++q) {
            const double v = a.val[q];
            if (v == 0.0)
                continue;
            const std::int64_t i = pos[std::size_t(a.row[q])], j = pos[std::size_t(col)];
            if (i >= 0 && j >= 0) { // i ≤ j: the rows of a column are ≤ it, pos ascends
                packed_[std::size_t(j * (j + 1) / 2 + i)] = v;
            } else {
                rest_.row.push_back(a.row[q]);
                rest_.val.push_back(v);
            }
        }
        rest_.col_ptr[std::size_t(col + 1)] = std::int64_t(rest_.row.size());
    }
}

void SymmetricProduct::multiply(const std::vector<double>& x, std::vector<double>& y) const {
    multiply_upper(rest_, x, y);
    const std::int64_t nd = std::int64_t(dense_idx_.size());
    if (nd == 0)
        return;
    xd_.resize(std::size_t(nd));
    yd_.assign(std::size_t(nd), 0.0);
    for (std::int64_t k = 0; k < nd; ++k)
        xd_[std::size_t(k)] = x[std::size_t(dense_idx_[std::size_t(k)])];
    const double* xd = xd_.data();
    double* yd = yd_.data();
    const double* pk = packed_.data();
    auto column = [&](std::int64_t j) { return pk + j * (j + 1) / 2; };
    // Four columns g … g + 3 at a time: their rows above g (shared by all four) by the kernels,
    // yd[0, g) += Σ column·x (forward_rows with −x: exact negations) and yd[column] += the
    // column's product with xd[0, g); then their own triangle.
    for (std::int64_t g = 0; g < nd; g += 4) {
        const std::int64_t ge = std::min(g + 4, nd);
        if (g > 0) {
            const double* v[4];
            double a[4] = {0, 0, 0, 0}, sum[4];
            for (int i = 0; i < 4; ++i)
                v[i] = column(std::min(g + i, ge - 1));
            for (std::int64_t c = g; c < ge; ++c)
                a[c - g] = -xd[c];
            forward_rows(yd, g, v, a);
            backward_rows(xd, g, v, sum);
            for (std::int64_t c = g; c < ge; ++c)
                yd[c] += sum[c - g];
        }
        for (std::int64_t c = g; c < ge; ++c) {
            const double* col = column(c);
            for (std::int64_t r = g; r < c; ++r) {
                yd[r] += col[r] * xd[c];
                yd[c] += col[r] * xd[r];
            }
            yd[c] += col[c] * xd[c];
        }
    }
    for (std::int64_t k = 0; k < nd; ++k)
        y[std::size_t(dense_idx_[std::size_t(k)])] += yd[k];
}

void CholmodSolver::Impl::forward(double* yv, const std::vector<std::int64_t>& ids) const {
    const auto* lp = static_cast<const std::int64_t*>(L->p);
    const auto* lx = static_cast<const double*>(L->x);
    std::vector<double> tv(static_cast<std::size_t>(max_shared));
    double* t = tv.data();
    for (const std::int64_t id : ids) {
        const Supernode& s = sn[std::size_t(id)];
        // Within the supernode: column col's first last − 1 − col rows are col + 1 … last − 1.
        // In groups of four columns: the group's own triangle, then its rows below within the
        // supernode (row r of column ci is at lp[ci] + r − ci).
        for (std::int64_t g = s.first; g < s.last; g += 4) {
            const std::int64_t ge = std::min(g + 4, s.last);
            for (std::int64_t col = g; col + 1 < ge; ++col)
                for (std::int64_t r = col + 1; r < ge; ++r)
                    yv[r] -= lx[lp[col] + r - col] * yv[col];
            if (ge == s.last)
                break;
            const double* v[4];
            double a[4] = {0, 0, 0, 0};
            group_columns(lx, lp, g, ge, ge, v);
            for (std::int64_t ci = g; ci < ge; ++ci)
                a[ci - g] = yv[ci];
            forward_rows(yv + ge, s.last - ge, v, a);
        }
        // The shared rows, gathered once, then four columns at a time (each column's values
        // follow its rows within the supernode); nothing to add when the supernode's values are
        // all zero (a subset solve's zeros).
        bool nonzero = false;
        for (std::int64_t col = s.first; col < s.last; ++col)
            nonzero = nonzero || yv[col] != 0.0;
        if (nonzero) {
            const std::int64_t m = gather(yv, s, t);
            for (std::int64_t g = s.first; g < s.last; g += 4) {
                const std::int64_t ge = std::min(g + 4, s.last);
                const double* v[4];
                double a[4] = {0, 0, 0, 0};
                group_columns(lx, lp, g, ge, s.last, v);
                for (std::int64_t ci = g; ci < ge; ++ci)
                    a[ci - g] = yv[ci];
                if (a[0] == 0.0 && a[1] == 0.0 && a[2] == 0.0 && a[3] == 0.0)
                    continue;
                forward_rows(t, m, v, a);
            }
            scatter(t, s, yv);
        }
        for (std::int64_t col = s.first; col < s.last; ++col)
            yv[col] /= lx[lp[col]];
    }
}

void CholmodSolver::Impl::backward(double* yv, const std::vector<std::int64_t>& ids) const {
    const auto* lp = static_cast<const std::int64_t*>(L->p);
    const auto* lx = static_cast<const double*>(L->x);
    std::vector<double> tv(static_cast<std::size_t>(max_shared));
    double* t = tv.data();
    for (auto it = ids.rbegin(); it != ids.rend(); ++it) {
        const Supernode& s = sn[std::size_t(*it)];
        // The shared rows first, gathered once, then four columns at a time: y_c −= Σ_r L_rc x_r.
        const std::int64_t m = gather(yv, s, t);
        for (std::int64_t g = s.first; g < s.last; g += 4) {
            const std::int64_t ge = std::min(g + 4, s.last);
            const double* v[4];
            group_columns(lx, lp, g, ge, s.last, v);
            double sum[4];
            backward_rows(t, m, v, sum);
            for (std::int64_t ci = g; ci < ge; ++ci)
                yv[ci] -= sum[ci - g];
        }
        // Within the supernode, backwards, in the forward solve's groups of four columns: the
        // products with the rows below the group, then the group's own triangle.
        for (std::int64_t g = s.first + (s.last - 1 - s.first) / 4 * 4; g >= s.first; g -= 4) {
            const std::int64_t ge = std::min(g + 4, s.last);
            if (ge < s.last) {
                const double* v[4];
                group_columns(lx, lp, g, ge, ge, v);
                double sum[4];
                backward_rows(yv + ge, s.last - ge, v, sum);
                for (std::int64_t ci = g; ci < ge; ++ci)
                    yv[ci] -= sum[ci - g];
            }
            for (std::int64_t col = ge - 2; col >= g; --col)
                for (std::int64_t r = col + 1; r < ge; ++r)
                    yv[col] -= lx[lp[col] + r - col] * yv[r];
        }
    }
}

bool CholmodSolver::Impl::updown(int k, double sign, const std::vector<std::int64_t>& nz) {
    // Gill, Golub, Murray & Saunders' method C1 (the one of cholmod_updown), one column at a time
    // along the union of the terms' paths in the elimination tree (their reach by supernodes, as
    // in solve_subset), all terms at once per column so that L is read and written once: for a
    // term with p = w[col] ≠ 0,
    //   d̄ = d + α p²,  β = p α / d̄,  γ = d / d̄,  α ← α γ,  d ← d̄;
    //   below col: L ← γ L + β w, w ← w − p L (both with the old L and w; C1's L += β (w − p L)
    //   with 1 − β p = γ, updown_rows_k).
    // A column where p = 0 is left as it is (d̄ = d, β = 0, α unchanged: exactly the identity).
    // The pattern of L holds every update (that of the intact lattice), so w fills only rows
    // of L's columns on the reach.
    const auto* lp = static_cast<const std::int64_t*>(L->p);
    auto* lx = static_cast<double*>(L->x);
    find_reach([&](auto&& add) {
        for (const std::int64_t j : nz)
            add(j);
    });
    double alpha[kUpdownWidth];
    std::fill_n(alpha, kUpdownWidth, sign);
    std::vector<double> buf[kUpdownWidth];
    for (int t = 0; t < k; ++t)
        buf[t].resize(std::size_t(max_shared));
    bool ok = true;
    for (const std::int64_t id : reach) {
        const Supernode& s = sn[std::size_t(id)];
        std::int64_t m = 0;
        for (int t = 0; t < k; ++t)
            m = gather(uw[t].data(), s, buf[t].data());
        for (std::int64_t col = s.first; col < s.last && ok; ++col) {
            double p[kUpdownWidth], beta[kUpdownWidth], gamma[kUpdownWidth];
            double* wr[kUpdownWidth]; // the rows below col within the supernode
            double* ws[kUpdownWidth]; // the shared rows (gathered)
            int a = 0;
            double& d = lx[lp[col]];
            for (int t = 0; t < k; ++t) {
                const double pt = uw[t][col];
                if (pt == 0.0)
                    continue;
                const double dbar = d + alpha[t] * pt * pt;
                if (!(dbar > 0.0)) {
                    ok = false;
                    break;
                }
                beta[a] = pt * alpha[t] / dbar;
                gamma[a] = d / dbar;
                alpha[t] *= gamma[a];
                d = dbar;
                p[a] = pt;
                wr[a] = uw[t].data() + col + 1;
                ws[a] = buf[t].data();
                ++a;
            }
            if (!ok || a == 0)
                continue;
            double* v = lx + lp[col] + 1;
            updown_rows(v, s.last - 1 - col, wr, p, beta, gamma, a);
            updown_rows(v + (s.last - 1 - col), m, ws, p, beta, gamma, a);
        }
        for (int t = 0; t < k; ++t)
            scatter(buf[t].data(), s, uw[t].data());
        if (!ok)
            break;
    }
    // The work vectors back to zero: every row they filled is a column on the reach.
    for (const std::int64_t id : reach)
        for (int t = 0; t < k; ++t)
            std::fill(uw[t].begin() + sn[std::size_t(id)].first,
                      uw[t].begin() + sn[std::size_t(id)].last, 0.0);
    return ok;
}

CholmodSolver::CholmodSolver(SolverOptions opt) : impl_(new Impl), opt_(std::move(opt)) {
    cholmod_common& c = impl_->c;
    c.print = 0;
    c.supernodal = opt_.supernodal ? CHOLMOD_SUPERNODAL : CHOLMOD_SIMPLICIAL;
    if (opt_.ordering == "metis" || opt_.ordering == "amd") {
        c.nmethods = 1;
        c.method[0].ordering = opt_.ordering == "metis" ? CHOLMOD_METIS : CHOLMOD_AMD;
        c.postorder = 1;
    }
}

CholmodSolver::~CholmodSolver() = default;

void CholmodSolver::factorize(const SparseUpper& a) {
    cholmod_common& c = impl_->c;
    cholmod_sparse A = sparse_view(std::size_t(a.n), std::size_t(a.n), a.col_ptr.data(),
                                   a.row.data(), a.val.data(), a.row.size(), 1);
    auto t0 = std::chrono::steady_clock::now();
    if (!impl_->symbolic) {
        impl_->symbolic = cholmod_l_analyze(&A, &c);
        if (!impl_->symbolic)
            throw std::runtime_error("CHOLMOD analyze failed");
        stats_.analyze_s += seconds_since(t0);
        const auto* perm = static_cast<const std::int64_t*>(impl_->symbolic->Perm);
        impl_->inv_perm.resize(a.n);
        for (std::int64_t k = 0; k < a.n; ++k)
            impl_->inv_perm[perm[k]] = k;
    }
    t0 = std::chrono::steady_clock::now();
    if (impl_->L)
        cholmod_l_free_factor(&impl_->L, &c);
    impl_->L = cholmod_l_copy_factor(impl_->symbolic, &c);
    impl_->sn.clear(); // the description of the new factor is built on first use
    {
        const BlasThreads one;
        if (!cholmod_l_factorize(&A, impl_->L, &c) || c.status != CHOLMOD_OK)
            throw std::runtime_error(
                "CHOLMOD factorisation failed (matrix not positive definite?)");
    }
    stats_.flops = c.fl;
    stats_.nnz_factor = c.lnz;
    if (opt_.updatable)
        cholmod_l_change_factor(CHOLMOD_REAL, 0, 0, 0, 1, impl_->L, &c);
    stats_.factor_s += seconds_since(t0);
    ++stats_.factorizations;
    stats_.peak_bytes = std::max(stats_.peak_bytes, double(c.memory_usage));
}

void CholmodSolver::reset() {
    cholmod_common& c = impl_->c;
    if (impl_->L)
        cholmod_l_free_factor(&impl_->L, &c);
    if (impl_->symbolic)
        cholmod_l_free_factor(&impl_->symbolic, &c);
}

void CholmodSolver::solve(const std::vector<double>& b, std::vector<double>& x) {
    if (can_solve_subset()) { // the updatable factor: our own solve (Impl::prepare)
        const auto t0 = std::chrono::steady_clock::now();
        Impl& im = *impl_;
        const auto n = std::int64_t(im.L->n);
        im.prepare();
        const auto* perm = static_cast<const std::int64_t*>(im.L->Perm);
        double* y = im.y.data();
        for (std::int64_t j = 0; j < n; ++j)
            y[j] = b[perm[j]];
        im.forward(y, im.all);
        im.backward(y, im.all);
        x.resize(std::size_t(n));
        for (std::int64_t j = 0; j < n; ++j)
            x[perm[j]] = y[j];
        stats_.solve_s += seconds_since(t0);
        ++stats_.solves;
        return;
    }
    cholmod_common& c = impl_->c;
    const auto t0 = std::chrono::steady_clock::now();
    cholmod_dense B{};
    B.nrow = b.size();
    B.ncol = 1;
    B.nzmax = b.size();
    B.d = b.size();
    B.x = const_cast<double*>(b.data());
    B.xtype = CHOLMOD_REAL;
    B.dtype = CHOLMOD_DOUBLE;
    const BlasThreads one;
    cholmod_dense* X = cholmod_l_solve(CHOLMOD_A, impl_->L, &B, &c);
    if (!X)
        throw std::runtime_error("CHOLMOD solve failed");
    const double* xv = static_cast<const double*>(X->x);
    x.assign(xv, xv + b.size());
    cholmod_l_free_dense(&X, &c);
    stats_.solve_s += seconds_since(t0);
    ++stats_.solves;
    stats_.peak_bytes = std::max(stats_.peak_bytes, double(c.memory_usage));
}

bool CholmodSolver::can_solve_subset() const {
    return impl_->L && !impl_->L->is_super && !impl_->L->is_ll;
}

void CholmodSolver::solve_subset(const std::vector<double>& b, const std::vector<std::int64_t>& set,
                                 std::vector<double>& x) {
    if (!can_solve_subset())
        throw std::logic_error("solve_subset needs an updatable (simplicial LDLᵀ) factor");
    Impl& im = *impl_;
    const auto t0 = std::chrono::steady_clock::now();
    const auto n = std::int64_t(im.L->n);
    const auto* perm = static_cast<const std::int64_t*>(im.L->Perm);
    const auto* lnz = static_cast<const std::int64_t*>(im.L->nz);
    im.prepare();
    // The reach: the supernodes of the set's columns and their ancestors. Whole supernodes are
    // solved, in the full solve's order: on the reach the operations are those of the full
    // solve, which outside it only adds exact zeros.
    im.find_reach([&](auto&& add) {
        for (const std::int64_t k : set)
            add(im.inv_perm[k]);
    });
    double* y = im.y.data();
    for (const std::int64_t t : im.reach)
        for (std::int64_t c = im.sn[t].first; c < im.sn[t].last; ++c)
            y[c] = 0.0;
    for (const std::int64_t k : set)
        y[im.inv_perm[k]] = b[k];
    im.forward(y, im.reach);
    im.backward(y, im.reach);
    x.assign(std::size_t(n), 0.0);
    double work = 0;
    for (const std::int64_t t : im.reach)
        for (std::int64_t c = im.sn[t].first; c < im.sn[t].last; ++c) {
            x[perm[c]] = y[c];
            work += double(lnz[c]);
        }
    stats_.subset_s += seconds_since(t0);
    ++stats_.subset_solves;
    stats_.subset_work += work / std::max(1.0, stats_.nnz_factor);
}

void CholmodSolver::modify(const std::vector<RankOne>& add, const std::vector<RankOne>& remove,
                           const FreeDofs& f) {
    if (!can_solve_subset())
        throw std::logic_error("modify needs an updatable (simplicial LDLᵀ) factor");
    Impl& im = *impl_;
    const auto t0 = std::chrono::steady_clock::now();
    im.prepare();
    if (im.uw[0].size() != im.y.size())
        for (std::vector<double>& w : im.uw)
            w.assign(im.y.size(), 0.0);
    // Columns √|coef|·v in the factor's permuted numbering, grouped by direction, kUpdownWidth at a
    // time (Impl::updown); updates before downdates.
    std::vector<const RankOne*> up, down;
    for (const RankOne& t : add)
        (t.coef >= 0 ? up : down).push_back(&t);
    for (const RankOne& t : remove)
        (t.coef >= 0 ? down : up).push_back(&t);
    std::vector<std::int64_t> nz;
    auto apply = [&](const std::vector<const RankOne*>& cols, double sign) {
        for (std::size_t g = 0; g < cols.size(); g += kUpdownWidth) {
            const int k = int(std::min<std::size_t>(kUpdownWidth, cols.size() - g));
            nz.clear();
            for (int c = 0; c < k; ++c) {
                const RankOne& t = *cols[g + std::size_t(c)];
                const double s = std::sqrt(std::abs(t.coef));
                for (int q = 0; q < t.size; ++q)
                    if (const std::int64_t r = f.index[t.dof[q]]; r >= 0 && t.val[q] != 0.0) {
                        const std::int64_t j = im.inv_perm[r];
                        im.uw[c][std::size_t(j)] += s * t.val[q];
                        nz.push_back(j);
                    }
            }
            if (!im.updown(k, sign, nz))
                throw std::runtime_error("update/downdate: the factor lost positive definiteness");
            stats_.updates += k;
        }
    };
    apply(up, 1.0);
    apply(down, -1.0);
    stats_.update_s += seconds_since(t0);
}

namespace {

/// METIS order of the subgraph of the pattern of `k` on the DOFs with map[dof] ≥ 0 (map gives
/// the subset index, ascending with the dof). Returns the subset indices in elimination order.
std::vector<std::int64_t> metis_order(const SparseUpper& k, const std::vector<std::int64_t>& map,
                                      std::int64_t size, cholmod_common& c) {
    std::vector<std::int64_t> order(size);
    if (size <= 2) {
        for (std::int64_t q = 0; q < size; ++q)
            order[q] = q;
        return order;
    }
    std::vector<std::int64_t> cp(size + 1, 0), ri;
    for (std::int64_t col = 0; col < k.n; ++col) {
        if (map[col] < 0)
            continue;
        for (std::int64_t q = k.col_ptr[col]; q < k.col_ptr[col + 1]; ++q)
            if (map[k.row[q]] >= 0)
                ri.push_back(map[k.row[q]]);
        cp[map[col] + 1] = std::int64_t(ri.size());
    }
    for (std::int64_t q = 0; q < size; ++q) // columns without entries keep the running count
        cp[q + 1] = std::max(cp[q + 1], cp[q]);
    cholmod_sparse a = sparse_view(std::size_t(size), std::size_t(size), cp.data(), ri.data(),
                                   nullptr, ri.size(), 1);
    a.xtype = CHOLMOD_PATTERN;
    if (!cholmod_l_metis(&a, nullptr, 0, 1, order.data(), &c))
        throw std::runtime_error("CHOLMOD/METIS ordering of a condensation block failed");
    return order;
}

} // namespace

struct Condensation::Impl {
    cholmod_common c;
    cholmod_factor* L = nullptr;
    std::int64_t n = 0;                ///< free DOFs
    std::int64_t np = 0, nr = 0;       ///< DOFs of the factorised system R ∪ Γ, of R
    std::vector<std::int64_t> p_free;  ///< position (in L's order) → free index
    std::vector<std::int64_t> gamma_t; ///< position − nr → T index (the Γ DOFs)
    std::vector<double> z;             ///< L⁻¹ P b_P, by position
    std::vector<double> lgg;           ///< L_ΓΓ, dense column-major ng × ng (lower)
    /// expand()'s right-hand sides, solutions and CHOLMOD's workspaces, kept between calls (a
    /// batch of the zone's full vectors: allocating them afresh faulted in hundreds of MB per
    /// batch at 0.25 mm).
    cholmod_dense *V = nullptr, *W = nullptr, *Y = nullptr, *E = nullptr;
    std::vector<double> x1, t1; ///< expand_one()'s solution (by position) and gathered rows
    /// One T solution's R part: x1[0, nr) ← L_RR⁻ᵀ (z_R − L_ΓRᵀ x_Γ), with x1[nr, np) = x_Γ.
    void expand_one(const std::vector<double>& xt);
    Impl() { cholmod_l_start(&c); }
    ~Impl() {
        for (cholmod_dense** d : {&V, &W, &Y, &E})
            if (*d)
                cholmod_l_free_dense(d, &c);
        if (L)
            cholmod_l_free_factor(&L, &c);
        cholmod_l_finish(&c);
    }
};

Condensation::Condensation(const SparseUpper& k, const std::vector<std::uint8_t>& in_t,
                           const std::vector<double>& b, int blas_threads)
    : impl_(new Impl), threads_(std::max(1, blas_threads)) {
    Impl& im = *impl_;
    cholmod_common& c = im.c;
    c.print = 0;
    const std::int64_t n = k.n;
    im.n = n;
    std::vector<std::int64_t> rmap(n, -1), tmap(n, -1), r_free;
    for (std::int64_t q = 0; q < n; ++q) {
        if (in_t[q]) {
            tmap[q] = std::int64_t(t_free_.size());
            t_free_.push_back(q);
        } else {
            rmap[q] = std::int64_t(r_free.size());
            r_free.push_back(q);
        }
    }
    const std::int64_t nr = std::int64_t(r_free.size()), nt = t_size();
    im.nr = nr;
    // Γ: the T DOFs coupled to R in K. Only they feel R: S = K_TT except on Γ × Γ, where
    // S_ΓΓ = K_ΓΓ − K_ΓR K_RR⁻¹ K_RΓ.
    std::vector<std::uint8_t> in_gamma(n, 0);
    for (std::int64_t col = 0; col < n; ++col)
        for (std::int64_t q = k.col_ptr[col]; q < k.col_ptr[col + 1]; ++q) {
            const std::int64_t row = k.row[q];
            if (rmap[row] >= 0 && tmap[col] >= 0)
                in_gamma[col] = 1;
            else if (tmap[row] >= 0 && rmap[col] >= 0)
                in_gamma[row] = 1;
        }
    std::vector<std::int64_t> gmap(n, -1), g_free;
    for (std::int64_t q = 0; q < n; ++q)
        if (in_gamma[q]) {
            gmap[q] = std::int64_t(g_free.size());
            g_free.push_back(q);
        }
    const std::int64_t ng = std::int64_t(g_free.size());
    gamma_ = ng;
    auto t0 = std::chrono::steady_clock::now();
    // The system R ∪ Γ in ascending free order (its own numbering), factorised with R first
    // (METIS on the R graph) and Γ last (METIS on Γ): Γ is then closed under the elimination
    // tree's ancestors, and L_ΓΓ L_ΓΓᵀ = S_ΓΓ.
    std::vector<std::int64_t> sub(n, -1), sub_free;
    for (std::int64_t q = 0; q < n; ++q)
        if (rmap[q] >= 0 || in_gamma[q]) {
            sub[q] = std::int64_t(sub_free.size());
            sub_free.push_back(q);
        }
    const std::int64_t np = std::int64_t(sub_free.size());
    im.np = np;
    const SparseUpper kp = restrict_upper(k, sub, np);
    std::vector<std::int64_t> perm(np); // position → sub index
    {
        const auto ro = metis_order(k, rmap, nr, c);
        const auto go = metis_order(k, gmap, ng, c);
        for (std::int64_t q = 0; q < nr; ++q)
            perm[q] = sub[r_free[ro[q]]];
        im.gamma_t.resize(ng);
        for (std::int64_t q = 0; q < ng; ++q) {
            perm[nr + q] = sub[g_free[go[q]]];
            im.gamma_t[q] = tmap[g_free[go[q]]];
        }
    }
    im.p_free.resize(np);
    for (std::int64_t q = 0; q < np; ++q)
        im.p_free[q] = sub_free[perm[q]];
    cholmod_sparse A = sparse_view(std::size_t(np), std::size_t(np), kp.col_ptr.data(),
                                   kp.row.data(), kp.val.data(), kp.row.size(), 1);
    c.nmethods = 1;
    c.method[0].ordering = CHOLMOD_GIVEN;
    c.postorder = 0; // a postorder could interleave R and Γ
    c.supernodal = CHOLMOD_SUPERNODAL;
    im.L = cholmod_l_analyze_p(&A, perm.data(), nullptr, 0, &c);
    if (!im.L)
        throw std::runtime_error("CHOLMOD analyze of the condensation failed");
    const auto* lperm = static_cast<const std::int64_t*>(im.L->Perm);
    for (std::int64_t q = 0; q < np; ++q)
        if (lperm[q] != perm[q])
            throw std::logic_error("qs::Condensation: CHOLMOD did not keep the given order");
    analyze_s_ = seconds_since(t0);
    t0 = std::chrono::steady_clock::now();
    {
        const BlasThreads threads(threads_);
        if (!cholmod_l_factorize(&A, im.L, &c) || c.status != CHOLMOD_OK)
            throw std::runtime_error(
                "CHOLMOD factorisation failed (matrix not positive definite?)");
    }
    flops_ = c.fl;
    nnz_ = c.lnz;
    // z = L⁻¹ P b_P.
    cholmod_dense* B = cholmod_l_zeros(std::size_t(np), 1, CHOLMOD_REAL, &c);
    double* bx = static_cast<double*>(B->x);
    for (std::int64_t q = 0; q < np; ++q)
        bx[q] = b[im.p_free[q]];
    cholmod_dense* Z = nullptr;
    {
        const BlasThreads one;
        Z = cholmod_l_solve(CHOLMOD_L, im.L, B, &c);
    }
    if (!Z)
        throw std::runtime_error("CHOLMOD solve failed");
    const double* zx = static_cast<const double*>(Z->x);
    im.z.assign(zx, zx + np);
    cholmod_l_free_dense(&Z, &c);
    cholmod_l_free_dense(&B, &c);
    // L_ΓΓ (dense: Γ is one block of the filled graph) out of the supernodes of columns ≥ nr.
    const cholmod_factor& F = *im.L;
    const auto* super = static_cast<const std::int64_t*>(F.super);
    const auto* pi = static_cast<const std::int64_t*>(F.pi);
    const auto* px = static_cast<const std::int64_t*>(F.px);
    const auto* ls = static_cast<const std::int64_t*>(F.s);
    const auto* lxv = static_cast<const double*>(F.x);
    im.lgg.assign(std::size_t(ng) * std::size_t(ng), 0.0);
    for (std::size_t sn = 0; sn < F.nsuper; ++sn) {
        const std::int64_t k1 = super[sn], k2 = super[sn + 1], nrow = pi[sn + 1] - pi[sn];
        for (std::int64_t j = std::max(k1, nr); j < k2; ++j) {
            const std::int64_t jj = j - k1;
            for (std::int64_t r = jj; r < nrow; ++r)
                im.lgg[std::size_t(j - nr) * std::size_t(ng) + std::size_t(ls[pi[sn] + r] - nr)] =
                    lxv[px[sn] + jj * nrow + r];
        }
    }
    // S_ΓΓ = L_ΓΓ L_ΓΓᵀ (upper triangle, column-major) and b̃_Γ = L_ΓΓ z_Γ.
    std::vector<double> sgg(std::size_t(ng) * std::size_t(ng), 0.0);
    if (ng > 0) {
        const BlasThreads threads(threads_);
        const char uplo = 'U', trans = 'N';
        const int nn = int(ng), kk = int(ng);
        const double one_d = 1.0, zero_d = 0.0;
        dsyrk_(&uplo, &trans, &nn, &kk, &one_d, im.lgg.data(), &nn, &zero_d, sgg.data(), &nn);
    }
    bt_.assign(nt, 0.0);
    for (std::int64_t q = 0; q < nt; ++q)
        bt_[q] = b[t_free_[q]];
    for (std::int64_t i = 0; i < ng; ++i) {
        double sum = 0;
        for (std::int64_t j = 0; j <= i; ++j)
            sum += im.lgg[std::size_t(j) * std::size_t(ng) + std::size_t(i)] * im.z[nr + j];
        bt_[im.gamma_t[i]] = sum;
    }
    // S in the T numbering: K_TT with its Γ × Γ block replaced by S_ΓΓ.
    const SparseUpper ktt = restrict_upper(k, tmap, nt);
    std::vector<std::int64_t> t_to_g(nt, -1);
    for (std::int64_t q = 0; q < ng; ++q)
        t_to_g[im.gamma_t[q]] = q;
    std::vector<std::int64_t> g_by_t; // the T indices of Γ, ascending
    for (std::int64_t q = 0; q < nt; ++q)
        if (t_to_g[q] >= 0)
            g_by_t.push_back(q);
    schur_.n = nt;
    schur_.col_ptr.assign(nt + 1, 0);
    for (std::int64_t col = 0; col < nt; ++col) {
        const std::int64_t gc = t_to_g[col];
        if (gc < 0) {
            for (std::int64_t q = ktt.col_ptr[col]; q < ktt.col_ptr[col + 1]; ++q) {
                schur_.row.push_back(ktt.row[q]);
                schur_.val.push_back(ktt.val[q]);
            }
        } else {
            // Merge the interior rows of K_TT's column with every Γ row ≤ col (sorted).
            std::int64_t q = ktt.col_ptr[col];
            const std::int64_t qe = ktt.col_ptr[col + 1];
            auto g = g_by_t.begin();
            while (q < qe || (g != g_by_t.end() && *g <= col)) {
                while (q < qe && t_to_g[ktt.row[q]] >= 0) // Γ rows come from S_ΓΓ
                    ++q;
                const std::int64_t rk = q < qe ? ktt.row[q] : nt;
                const std::int64_t rg = (g != g_by_t.end() && *g <= col) ? *g : nt;
                if (rk == nt && rg == nt)
                    break;
                if (rk < rg) {
                    schur_.row.push_back(rk);
                    schur_.val.push_back(ktt.val[q]);
                    ++q;
                } else {
                    const std::int64_t gr = t_to_g[rg], lo = std::min(gr, gc),
                                       hi = std::max(gr, gc);
                    schur_.row.push_back(rg);
                    schur_.val.push_back(sgg[std::size_t(hi) * std::size_t(ng) + std::size_t(lo)]);
                    ++g;
                }
            }
        }
        schur_.col_ptr[col + 1] = std::int64_t(schur_.row.size());
    }
    factor_s_ = seconds_since(t0);
    peak_ = double(c.memory_usage);
}

Condensation::~Condensation() = default;

void Condensation::Impl::expand_one(const std::vector<double>& xt) {
    // Backward substitution over the supernodes of R only, with x_Γ known (Γ is last and
    // ancestor-closed): per supernode, the rows below its unknown columns (known values,
    // gathered once), then its unknown columns' triangle from the end, four columns at a time
    // (the kernels of the updatable factor's solves). CHOLMOD's Lᵀ solve would also pass over
    // L_ΓΓ to find x_Γ again from L_ΓΓᵀ x_Γ.
    const cholmod_factor& F = *L;
    const auto* super = static_cast<const std::int64_t*>(F.super);
    const auto* pi = static_cast<const std::int64_t*>(F.pi);
    const auto* px = static_cast<const std::int64_t*>(F.px);
    const auto* ls = static_cast<const std::int64_t*>(F.s);
    const auto* lx = static_cast<const double*>(F.x);
    x1.resize(std::size_t(np));
    double* x = x1.data();
    std::copy(z.begin(), z.begin() + nr, x);
    for (std::int64_t q = nr; q < np; ++q)
        x[q] = xt[std::size_t(gamma_t[std::size_t(q - nr)])];
    t1.resize(std::size_t(np)); // at least the rows of any supernode
    for (std::int64_t sn = std::int64_t(F.nsuper) - 1; sn >= 0; --sn) {
        const std::int64_t k1 = super[sn], k2 = super[sn + 1];
        if (k1 >= nr)
            continue;                                  // Γ columns: known
        const std::int64_t kd = std::min(k2, nr) - k1; // unknown columns 0 … kd − 1
        const std::int64_t nrow = pi[sn + 1] - pi[sn];
        const double* col0 = lx + px[sn]; // column jj at col0 + jj·nrow, rows 0 … nrow − 1
        const std::int64_t* rows = ls + pi[sn];
        // The known rows kd … nrow − 1 of every unknown column.
        const std::int64_t m = nrow - kd;
        double* t = t1.data();
        for (std::int64_t r = 0; r < m; ++r)
            t[r] = x[rows[kd + r]];
        for (std::int64_t g = 0; g < kd; g += 4) {
            const std::int64_t ge = std::min(g + 4, kd);
            const double* v[4];
            for (int i = 0; i < 4; ++i)
                v[i] = col0 + std::min(g + i, ge - 1) * nrow + kd;
            double sum[4];
            backward_rows(t, m, v, sum);
            for (std::int64_t j = g; j < ge; ++j)
                x[k1 + j] -= sum[j - g];
        }
        // The unknown triangle, backwards in groups of four: the rows below the group within
        // it (solved), then the group's own 4 × 4 triangle and diagonal.
        for (std::int64_t g = (kd - 1) / 4 * 4; g >= 0; g -= 4) {
            const std::int64_t ge = std::min(g + 4, kd);
            if (ge < kd) {
                const double* v[4];
                for (int i = 0; i < 4; ++i)
                    v[i] = col0 + std::min(g + i, ge - 1) * nrow + ge;
                double sum[4];
                backward_rows(x + k1 + ge, kd - ge, v, sum);
                for (std::int64_t j = g; j < ge; ++j)
                    x[k1 + j] -= sum[j - g];
            }
            for (std::int64_t j = ge - 1; j >= g; --j) {
                const double* cj = col0 + j * nrow;
                for (std::int64_t r = j + 1; r < ge; ++r)
                    x[k1 + j] -= cj[r] * x[k1 + r];
                x[k1 + j] /= cj[j];
            }
        }
    }
}

void Condensation::expand(const std::vector<double>& xt, std::vector<double>& x_free) {
    Impl& im = *impl_;
    const auto t0 = std::chrono::steady_clock::now();
    im.expand_one(xt);
    x_free.assign(std::size_t(im.n), 0.0);
    for (std::int64_t q = 0; q < im.nr; ++q)
        x_free[std::size_t(im.p_free[std::size_t(q)])] = im.x1[std::size_t(q)];
    for (std::size_t q = 0; q < t_free_.size(); ++q)
        x_free[std::size_t(t_free_[q])] = xt[q];
    expand_s_ += seconds_since(t0);
    ++expansions_;
}

void Condensation::expand(const std::vector<const std::vector<double>*>& xts,
                          std::vector<std::vector<double>>& x_free) {
    Impl& im = *impl_;
    cholmod_common& c = im.c;
    const auto t0 = std::chrono::steady_clock::now();
    const std::int64_t np = im.np, nr = im.nr, ng = np - nr, nt = t_size();
    const std::size_t ncol = xts.size();
    x_free.resize(ncol); // the vectors' storage is reused
    if (ncol == 0)
        return;
    // V = [z_R; L_ΓΓᵀ x_Γ] per column (every entry written); Lᵀ W = V gives W_Γ = x_Γ and
    // W_R = L_RR⁻ᵀ (z_R − L_ΓRᵀ x_Γ).
    if (!im.V || im.V->nrow != std::size_t(np) || im.V->ncol != ncol) {
        if (im.V)
            cholmod_l_free_dense(&im.V, &c);
        im.V = cholmod_l_allocate_dense(std::size_t(np), ncol, std::size_t(np), CHOLMOD_REAL, &c);
        if (!im.V)
            throw std::runtime_error("CHOLMOD allocation failed");
    }
    cholmod_dense* V = im.V;
    for (std::size_t col = 0; col < ncol; ++col) {
        const std::vector<double>& xt = *xts[col];
        double* v = static_cast<double*>(V->x) + col * std::size_t(np);
        std::copy(im.z.begin(), im.z.begin() + nr, v);
        for (std::int64_t j = 0; j < ng; ++j) {
            double sum = 0;
            const double* lcol = im.lgg.data() + std::size_t(j) * std::size_t(ng);
            for (std::int64_t i = j; i < ng; ++i)
                sum += lcol[i] * xt[im.gamma_t[i]];
            v[nr + j] = sum;
        }
    }
    {
        const BlasThreads threads(threads_);
        // cholmod_l_solve with W and the workspaces reused (reallocated when the size changes).
        if (!cholmod_l_solve2(CHOLMOD_Lt, im.L, V, nullptr, &im.W, nullptr, &im.Y, &im.E, &c))
            throw std::runtime_error("CHOLMOD solve failed");
    }
    const cholmod_dense* W = im.W;
    for (std::size_t col = 0; col < ncol; ++col) {
        const double* w = static_cast<const double*>(W->x) + col * std::size_t(np);
        std::vector<double>& xf = x_free[col];
        xf.assign(std::size_t(im.n), 0.0);
        for (std::int64_t q = 0; q < nr; ++q)
            xf[im.p_free[q]] = w[q];
        const std::vector<double>& xt = *xts[col];
        for (std::int64_t q = 0; q < nt; ++q) // the T solution itself (W_Γ equals it to round-off)
            xf[t_free_[q]] = xt[q];
    }
    expand_s_ += seconds_since(t0);
    expansions_ += long(ncol);
}

} // namespace mcafrac::qs

#include "static/solver.hpp"

#include <suitesparse/cholmod.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace mcafrac::qs {

namespace {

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

double regularization(const StaticModel& m, const FreeDofs& f, std::int64_t k, double reg) {
    return f.global[k] % 3 == 2 ? reg * m.model().R * m.model().R : reg;
}

SparseUpper assemble(const StaticModel& m, const FreeDofs& f, double reg) {
    const std::size_t n = m.elements();
    const auto two_hop = m.coupling();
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

struct CholmodSolver::Impl {
    cholmod_common c;
    cholmod_factor* symbolic = nullptr;
    cholmod_factor* L = nullptr;
    std::vector<std::int64_t> inv_perm;
    Impl() { cholmod_l_start(&c); }
    ~Impl() {
        if (L)
            cholmod_l_free_factor(&L, &c);
        if (symbolic)
            cholmod_l_free_factor(&symbolic, &c);
        cholmod_l_finish(&c);
    }
};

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
    if (!cholmod_l_factorize(&A, impl_->L, &c) || c.status != CHOLMOD_OK)
        throw std::runtime_error("CHOLMOD factorisation failed (matrix not positive definite?)");
    stats_.flops = c.fl;
    stats_.nnz_factor = c.lnz;
    if (opt_.updatable)
        cholmod_l_change_factor(CHOLMOD_REAL, 0, 0, 0, 1, impl_->L, &c);
    stats_.factor_s += seconds_since(t0);
    ++stats_.factorizations;
    stats_.peak_bytes = std::max(stats_.peak_bytes, double(c.memory_usage));
}

void CholmodSolver::solve(const std::vector<double>& b, std::vector<double>& x) {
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

void CholmodSolver::modify(const std::vector<RankOne>& add, const std::vector<RankOne>& remove,
                           const FreeDofs& f) {
    cholmod_common& c = impl_->c;
    const auto t0 = std::chrono::steady_clock::now();
    // Columns √|coef|·v in the factor's permuted numbering, grouped by direction.
    std::vector<std::pair<const RankOne*, bool>> up, down;
    for (const RankOne& t : add)
        (t.coef >= 0 ? up : down).push_back({&t, true});
    for (const RankOne& t : remove)
        (t.coef >= 0 ? down : up).push_back({&t, false});
    auto apply = [&](const std::vector<std::pair<const RankOne*, bool>>& cols, int update) {
        if (cols.empty())
            return;
        std::vector<std::int64_t> cp{0}, ri;
        std::vector<double> cx;
        for (const auto& [t, unused] : cols) {
            (void)unused;
            const double s = std::sqrt(std::abs(t->coef));
            std::vector<std::pair<std::int64_t, double>> e;
            for (int k = 0; k < t->size; ++k) {
                const std::int64_t r = f.index[t->dof[k]];
                if (r >= 0 && t->val[k] != 0.0)
                    e.push_back({impl_->inv_perm[r], s * t->val[k]});
            }
            std::sort(e.begin(), e.end());
            for (const auto& [r, v] : e) {
                ri.push_back(r);
                cx.push_back(v);
            }
            cp.push_back(std::int64_t(ri.size()));
        }
        cholmod_sparse C = sparse_view(std::size_t(f.size()), cols.size(), cp.data(), ri.data(),
                                       cx.data(), ri.size(), 0);
        if (!cholmod_l_updown(update, &C, impl_->L, &c) || c.status != CHOLMOD_OK)
            throw std::runtime_error("CHOLMOD update/downdate failed");
        stats_.updates += long(cols.size());
    };
    apply(up, 1);
    apply(down, 0);
    stats_.update_s += seconds_since(t0);
}

} // namespace mcafrac::qs

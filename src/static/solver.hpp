// Sparse SPD solver of the static problem K_ff u_f = b_f (free DOFs; prescribed DOFs removed),
// with SuiteSparse CHOLMOD: supernodal Cholesky after a METIS or AMD ordering, then low-rank
// updates and downdates of an LDLᵀ factor when faces change state (docs/quasi_static.md §4).
#pragma once

#include "static/stiffness.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace mcafrac::qs {

/// Upper triangle of K_ff in compressed-column form (0-based, sorted rows).
struct SparseUpper {
    std::int64_t n = 0;
    std::vector<std::int64_t> col_ptr, row;
    std::vector<double> val;
};

/// Numbering of the free DOFs: free[dof] = index or −1 when prescribed.
struct FreeDofs {
    std::vector<std::int64_t> index; ///< per global DOF
    std::vector<int> global;         ///< per free DOF
    FreeDofs() = default;
    explicit FreeDofs(const StaticModel& m);
    /// The free DOFs of `m` whose element is flagged in `elements` (a subset numbering).
    FreeDofs(const StaticModel& m, const std::vector<std::uint8_t>& elements);
    std::int64_t size() const { return std::int64_t(global.size()); }
};

/// The diagonal shift of free DOF k: reg for translations, reg·R² for rotations (N/m² per m of
/// thickness, consistent units).
double regularization(const StaticModel& m, const FreeDofs& f, std::int64_t k, double reg);

/// Assembles the upper triangle of K_ff + diag(regularization) from the rank-one terms of `m`. The
/// pattern holds every coupling of the bonded lattice, so that it stays valid as faces change
/// state.
SparseUpper assemble(const StaticModel& m, const FreeDofs& f, double reg);

/// The block of `a` on the indices with map[k] ≥ 0, renumbered by map (ascending with k).
SparseUpper restrict_upper(const SparseUpper& a, const std::vector<std::int64_t>& map,
                           std::int64_t size);
/// α·a + β·b on the union of the patterns.
SparseUpper add_upper(const SparseUpper& a, double alpha, const SparseUpper& b, double beta);
/// y = A x for the symmetric A stored as its upper triangle.
void multiply_upper(const SparseUpper& a, const std::vector<double>& x, std::vector<double>& y);

/// A symmetric matrix held for repeated products y = A x (the correction S − K_TT of a
/// condensation, docs/quasi_static.md §4.2: nonzero on Γ × Γ only, where it is dense). Built from
/// the upper triangle: its exact zeros are dropped; the indices with more than kDenseMin
/// nonzeros in their row, if the block they span is at least half full, form a dense block
/// stored as packed columns (column j: its rows 0 … j of the block, contiguous) and multiplied by
/// the solves' four-column kernels; the other nonzeros stay sparse. Results match
/// multiply_upper to round-off (another order of the sums), the same for every run.
class SymmetricProduct {
public:
    /// A lattice row couples at most 19 elements (57 DOFs): rows with more are a Schur block's.
    static constexpr std::int64_t kDenseMin = 256;
    SymmetricProduct() = default;
    explicit SymmetricProduct(const SparseUpper& a, std::int64_t dense_min = kDenseMin);
    void multiply(const std::vector<double>& x, std::vector<double>& y) const;
    std::int64_t size() const { return n_; }
    /// Indices of the dense block (ascending; empty when there is none).
    const std::vector<std::int64_t>& dense_indices() const { return dense_idx_; }
    /// Nonzeros kept sparse.
    std::int64_t sparse_nonzeros() const { return std::int64_t(rest_.val.size()); }

private:
    std::int64_t n_ = 0;
    SparseUpper rest_;
    std::vector<std::int64_t> dense_idx_;
    std::vector<double> packed_; ///< column j of the block at j (j + 1) / 2, rows 0 … j
    mutable std::vector<double> xd_, yd_;
};

struct SolverOptions {
    std::string ordering = "metis"; ///< "metis" | "amd" | "auto" (CHOLMOD's choice)
    bool supernodal = true;         ///< supernodal initial factorisation (else simplicial)
    bool updatable = true;          ///< convert to simplicial LDLᵀ after factorising (updown)
};

struct SolverStats {
    double analyze_s = 0, factor_s = 0, solve_s = 0, update_s = 0;
    long solves = 0, updates = 0, factorizations = 0;
    /// Solves on a subset (solve_subset): their number, wall seconds, and the nonzeros of L they
    /// visited, as a fraction of a full solve's, summed (mean = subset_work / subset_solves).
    long subset_solves = 0;
    double subset_s = 0, subset_work = 0;
    double subset_mean_fraction() const {
        return subset_solves ? subset_work / double(subset_solves) : 0.0;
    }
    double nnz_factor = 0; ///< nonzeros of L
    double peak_bytes = 0; ///< CHOLMOD's peak memory
    double flops = 0;      ///< factorisation flops
};

class CholmodSolver {
public:
    explicit CholmodSolver(SolverOptions opt = {});
    ~CholmodSolver();
    CholmodSolver(const CholmodSolver&) = delete;
    CholmodSolver& operator=(const CholmodSolver&) = delete;

    /// Analyses (first call only: the pattern never changes) and factorises A.
    void factorize(const SparseUpper& a);
    /// Forgets the analysis and the factor (a matrix of another pattern follows); keeps the stats.
    void reset();
    /// x = A⁻¹ b (free-DOF vectors).
    void solve(const std::vector<double>& b, std::vector<double>& x);
    /// x = A⁻¹ b where b is zero outside `set` (free indices, each once), computed only on `set`
    /// and the ancestors of its DOFs in the elimination tree (their reach): x is exact there and
    /// set to zero elsewhere (docs/quasi_static.md §3.2). The factor must be updatable (simplicial
    /// LDLᵀ). Its cost is the nonzeros of L in the reach's columns, once down and once up, instead
    /// of all of L.
    void solve_subset(const std::vector<double>& b, const std::vector<std::int64_t>& set,
                      std::vector<double>& x);
    /// True when solve_subset can be used (an updatable factor exists).
    bool can_solve_subset() const;
    /// A ← A ± Σ coef·v vᵀ over the terms (restricted to free DOFs); terms with a negative
    /// coefficient go the other way. Updates are applied before downdates.
    void modify(const std::vector<RankOne>& add, const std::vector<RankOne>& remove,
                const FreeDofs& f);
    const SolverStats& stats() const { return stats_; }

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    SolverOptions opt_;
    SolverStats stats_;
};

/// Static condensation of K_ff onto a subset T of the free DOFs (docs/quasi_static.md §4.2).
///
/// With R the other free DOFs and Γ ⊂ T the T DOFs coupled to R, the Schur complement
/// S = K_TT − K_TR K_RR⁻¹ K_RT equals K_TT except on Γ × Γ. The system R ∪ Γ is factorised once
/// with R first (METIS on the R graph) and Γ last, supernodally: L_ΓΓ L_ΓΓᵀ = S_ΓΓ. Changes of K
/// confined to T × T then leave L untouched, so the T problem S' x_T = b̃_T is solved on its own,
/// and the R part follows from one back substitution:
///
///   z = L⁻¹ b_{R∪Γ} (once),  b̃_Γ = L_ΓΓ z_Γ (b̃ = b on T's interior),
///   x_R = L_RR⁻ᵀ (z_R − L_ΓRᵀ x_Γ)
///
/// valid as long as the R part of b does not change (changes of b confined to T are added to
/// b̃_T by the caller).
class Condensation {
public:
    /// `k` = K_ff (upper, free numbering), `in_t` flags the T DOFs (per free DOF), `b` = the
    /// right-hand side whose R part stays fixed. `blas_threads`: BLAS threads of the
    /// factorisation and of the batched back substitutions (run.blas_threads; the results then
    /// differ from one thread's at round-off).
    Condensation(const SparseUpper& k, const std::vector<std::uint8_t>& in_t,
                 const std::vector<double>& b, int blas_threads = 1);
    ~Condensation();
    Condensation(const Condensation&) = delete;
    Condensation& operator=(const Condensation&) = delete;

    std::int64_t t_size() const { return std::int64_t(t_free_.size()); }
    /// Free index of T DOF k (T numbering = ascending free index).
    const std::vector<std::int64_t>& t_free() const { return t_free_; }
    /// S in the T numbering (upper, sorted).
    const SparseUpper& schur() const { return schur_; }
    /// b̃_T of the initial right-hand side.
    const std::vector<double>& reduced_rhs() const { return bt_; }
    /// The full free-DOF solution for a T solution (x_T in the T numbering).
    void expand(const std::vector<double>& xt, std::vector<double>& x_free);
    /// The same for several T solutions at once (one back substitution with as many columns).
    void expand(const std::vector<const std::vector<double>*>& xts,
                std::vector<std::vector<double>>& x_free);

    double factor_seconds() const { return factor_s_; }
    double analyze_seconds() const { return analyze_s_; }
    double expand_seconds() const { return expand_s_; }
    long expansions() const { return expansions_; }
    double nnz_factor() const { return nnz_; }
    double peak_bytes() const { return peak_; }
    double flops() const { return flops_; }
    /// Γ: the T DOFs coupled to R (only their block of S differs from K_TT).
    std::int64_t gamma_size() const { return gamma_; }

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    std::vector<std::int64_t> t_free_;
    SparseUpper schur_;
    std::vector<double> bt_;
    double factor_s_ = 0, analyze_s_ = 0, expand_s_ = 0, nnz_ = 0, peak_ = 0, flops_ = 0;
    std::int64_t gamma_ = 0;
    long expansions_ = 0;
    int threads_ = 1;
};

} // namespace mcafrac::qs

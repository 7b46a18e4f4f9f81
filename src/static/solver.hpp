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
    explicit FreeDofs(const StaticModel& m);
    std::int64_t size() const { return std::int64_t(global.size()); }
};

/// The diagonal shift of free DOF k: reg for translations, reg·R² for rotations (N/m² per m of
/// thickness, consistent units).
double regularization(const StaticModel& m, const FreeDofs& f, std::int64_t k, double reg);

/// Assembles the upper triangle of K_ff + diag(regularization) from the rank-one terms of `m`. The
/// pattern holds every coupling of the bonded lattice, so that it stays valid as faces change
/// state.
SparseUpper assemble(const StaticModel& m, const FreeDofs& f, double reg);

struct SolverOptions {
    std::string ordering = "metis"; ///< "metis" | "amd" | "auto" (CHOLMOD's choice)
    bool supernodal = true;         ///< supernodal initial factorisation (else simplicial)
    bool updatable = true;          ///< convert to simplicial LDLᵀ after factorising (updown)
};

struct SolverStats {
    double analyze_s = 0, factor_s = 0, solve_s = 0, update_s = 0;
    long solves = 0, updates = 0, factorizations = 0;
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
    /// x = A⁻¹ b (free-DOF vectors).
    void solve(const std::vector<double>& b, std::vector<double>& x);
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

} // namespace mcafrac::qs

// Sparse solvers for the quasi-static stiffness K_ff of the paper's punch sample
// (docs/quasi_static.md §4): factor and solve times and memory of CHOLMOD (supernodal or
// simplicial, METIS or AMD ordering) and Eigen (SimplicialLDLT with AMD, CG with incomplete
// Cholesky), and the rank-one updates of the updatable factor. Usage: mcafrac-static-bench
// [d ...] (m; default 1e-3 5e-4).
#include "app/setup.hpp"
#include "static/solver.hpp"
#include "static/stiffness.hpp"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

using namespace mcafrac;

namespace {

double now() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

Config punch(double d) {
    char text[256];
    std::snprintf(text, sizeof text,
                  "version = 1\n[geometry]\nelement_size = %g\n[fracture]\ncriterion = "
                  "\"von_mises\"\n",
                  d);
    return parse_config(text);
}

/// Rank-one updates of the updatable factor (CholmodSolver::modify): the spring terms of 64
/// bonded pairs (StaticModel::pair_terms) in 8 clusters of consecutive pair numbers, as a round
/// of face changes gives, applied k per call and then taken out again; milliseconds per term.
void rank_one_updates(qs::CholmodSolver& s, const qs::FreeDofs& f, const qs::StaticModel& m) {
    unsigned seed = 1;
    auto next = [&] { return seed = seed * 1103515245u + 12345u; };
    std::vector<qs::RankOne> terms;
    qs::RankOne t[8];
    while (terms.size() < 64)
        for (std::size_t p = next() % (m.pairs() - 64), q = 0; q < 8; ++q, ++p)
            if (m.bonded(p) && m.pair_terms(p, t) > 0)
                terms.push_back(t[0]);
    terms.resize(64);
    std::printf("    rank-one updates (ms per term, update / downdate):");
    for (const int k : {1, 4, 8}) {
        double tu = 0, td = 0;
        for (std::size_t i = 0; i < terms.size(); i += std::size_t(k)) {
            const std::vector<qs::RankOne> batch(terms.begin() + long(i),
                                                 terms.begin() + long(i) + k);
            double t0 = now();
            s.modify(batch, {}, f);
            tu += now() - t0;
            t0 = now();
            s.modify({}, batch, f);
            td += now() - t0;
        }
        std::printf("  %d per call %.2f / %.2f", k, 1e3 * tu / 64, 1e3 * td / 64);
    }
    std::printf("\n");
}

} // namespace

int main(int argc, char** argv) {
    std::setvbuf(stdout, nullptr, _IOLBF, 0);
    std::vector<double> sizes;
    for (int k = 1; k < argc; ++k)
        sizes.push_back(std::atof(argv[k]));
    if (sizes.empty())
        sizes = {1e-3, 5e-4};
    for (const double d : sizes) {
        Experiment ex = build_experiment(punch(d), true);
        qs::StaticModel m(*ex.sim);
        qs::FreeDofs f(m);
        const double reg = 1e-10 * m.model().S * m.model().pair_constants(0, 0).inv_c;
        double t0 = now();
        const qs::SparseUpper a = qs::assemble(m, f, reg);
        std::printf("d = %g m: %zu elements, %lld free DOFs, nnz(triu K) = %zu, assembly %.2f s\n",
                    d, m.elements(), (long long)a.n, a.row.size(), now() - t0);
        std::vector<double> b(a.n, 1.0), x;
        for (const auto& [ordering, super] :
             {std::pair{"metis", true}, std::pair{"amd", true}, std::pair{"metis", false}}) {
            qs::SolverOptions o;
            o.ordering = ordering;
            o.supernodal = super;
            for (const bool updatable : {false, true}) {
                if (!super && !updatable)
                    continue;
                o.updatable = updatable;
                qs::CholmodSolver s(o);
                s.factorize(a);
                const int nsolve = 5;
                t0 = now();
                for (int k = 0; k < nsolve; ++k)
                    s.solve(b, x);
                const double ts = (now() - t0) / nsolve;
                const auto& st = s.stats();
                std::printf("  CHOLMOD %-5s %-10s%s: analyze %.2f s, factor %.2f s, solve %.3f s, "
                            "nnz(L) %.3g, %.0f MB peak, %.3g Gflop\n",
                            ordering, super ? "supernodal" : "simplicial",
                            updatable ? " -> LDL' (updatable)" : "", st.analyze_s, st.factor_s, ts,
                            st.nnz_factor, st.peak_bytes / 1e6, st.flops / 1e9);
                if (updatable && super && std::string(ordering) == "metis")
                    rank_one_updates(s, f, m);
            }
        }
        // Eigen, upper triangle as a full symmetric matrix.
        Eigen::SparseMatrix<double> k(a.n, a.n);
        std::vector<Eigen::Triplet<double>> tr;
        for (std::int64_t c = 0; c < a.n; ++c)
            for (std::int64_t q = a.col_ptr[c]; q < a.col_ptr[c + 1]; ++q) {
                tr.emplace_back(a.row[q], c, a.val[q]);
                if (a.row[q] != c)
                    tr.emplace_back(c, a.row[q], a.val[q]);
            }
        k.setFromTriplets(tr.begin(), tr.end());
        Eigen::VectorXd eb = Eigen::VectorXd::Ones(a.n);
        {
            t0 = now();
            Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(k);
            const double tf = now() - t0;
            t0 = now();
            Eigen::VectorXd ex_ = ldlt.solve(eb);
            std::printf("  Eigen SimplicialLDLT (AMD): factor %.2f s, solve %.3f s, nnz(L) %.3g, "
                        "status %d\n",
                        tf, now() - t0, double(ldlt.matrixL().nestedExpression().nonZeros()),
                        int(ldlt.info()));
        }
        {
            t0 = now();
            Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper,
                                     Eigen::IncompleteCholesky<double>>
                cg;
            cg.setTolerance(1e-10);
            cg.setMaxIterations(20000);
            cg.compute(k);
            const double tf = now() - t0;
            t0 = now();
            Eigen::VectorXd ex_ = cg.solve(eb);
            std::printf("  Eigen CG + IncompleteCholesky: setup %.2f s, solve %.2f s (%ld "
                        "iterations, error %.2g)\n",
                        tf, now() - t0, long(cg.iterations()), cg.error());
        }
    }
    return 0;
}

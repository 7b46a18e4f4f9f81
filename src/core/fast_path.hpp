// The fast path of one time step (ARCHITECTURE.md "Performance", docs/performance.md): the same
// phases as the reference loops of phases.cpp, on the same stores, but
//  - the phases that scatter into elements in the reference (mean-stress predictor, element
//    tensors, forces) are per-element gathers through a compact adjacency (for each element its
//    incident pairs in ascending pair order, with a side flag), so each element sum is built by
//    one thread, in the order in which the reference adds the same terms;
//  - per-pair constants come from a small table indexed by the pair's material class, masses and
//    inertias are stored as reciprocals, so the loops multiply instead of dividing;
//  - the kinematics loop also commits r, n and computes the predictor's face terms, the
//    predictor gather also sets θ_old = θ, and one gather computes the element tensors and the
//    forces: pairs are visited by 2 pair loops and 2 element gathers per step instead of 6 loops;
//  - with the von Mises criterion the gather also stores q = σ_eq² per element: q of the pair
//    tensor is at most the mean of its elements' q, so pairs well below the threshold (all of
//    them when no element is near it) are skipped without changing the list of breaks;
//  - every loop is an OpenMP `for`, dynamically scheduled in chunks (the results do not depend
//    on which thread computes an item); break events are collected per thread and sorted by pair.
// All the arithmetic is that of step_ops.hpp, which the reference loops call too: the two paths
// are bit-identical, for any number of threads (tests/unit/test_fast_path.cpp).
//
// Nothing is allocated and no virtual function is called inside a step (the per-thread break
// buffers grow only when more pairs break in one step than ever before).
#pragma once

#include "core/criteria.hpp"
#include "core/geometry.hpp"
#include "core/model.hpp"
#include "core/phases.hpp"
#include "core/store.hpp"

#include <cstdint>
#include <vector>

namespace mcafrac {

class FastPath {
public:
    /// Builds the adjacency and the cached constants from the stores: pair topology (pr.i, pr.j),
    /// el.material, el.mass, el.inertia. Call again (Simulation::refresh_constants) if any of
    /// them changes. Everything else is read from the stores at every step.
    void build(const Model& model, const ElementStore& el, const PairStore& pr);

    /// First half kick and drift (phase kick_drift), `dt` the time step.
    void kick_drift(ElementStore& el, double dt, double mass_damping) const;
    /// Second half kick (phase kick_bc, before the imposed velocities).
    void half_kick(ElementStore& el, double dt, double mass_damping) const;
    /// Pair kinematics; commits r, n; computes the predictor's face terms (phase kinematics).
    void kinematics(const Box& box, const Model& model, ElementStore& el, PairStore& pr);
    /// Predictor gather: ϑ, Δϑ, a, occupancy; θ_old = θ (phase mean_stress).
    void mean_stress(const Model& model, ElementStore& el) const;
    /// Pair stress update and viscous parts (phase pair_update).
    void pair_update(const Model& model, double dt, const ElementStore& el, PairStore& pr);
    /// Element tensors and forces in one gather (phases tensors and forces); with the von Mises
    /// criterion it also stores q = σ_eq² per element for the bound used by criteria().
    void tensors_forces(const Model& model, const FractureRule& rule, ElementStore& el,
                        const PairStore& pr);
    /// Criteria of every bonded pair that may break; appends the pairs with f ≥ 1 to `out` in
    /// pair order (phase criteria). Call after tensors_forces.
    void criteria(const FractureRule& rule, const ElementStore& el, const PairStore& pr,
                  std::vector<BreakEvent>& out);

    /// Bytes held by the fast path's own arrays (capacities).
    std::size_t memory_bytes() const;
    /// Default number of elements from which the loops run on several threads (below it, a
    /// step is too short for the threads' start and barriers to pay off).
    static constexpr std::size_t default_parallel_min_elements = 4096;
    void set_parallel_min_elements(std::size_t n) { parallel_min_ = n; }
    std::size_t parallel_min_elements() const { return parallel_min_; }
    /// Threads of the loops; 0 selects default_threads().
    void set_threads(int threads);
    int threads() const { return threads_; }
    /// omp_get_max_threads() when OMP_NUM_THREADS is set, else 1: several processes sharing the
    /// cores (studies, ctest -j) must not each start a thread per core.
    static int default_threads();

private:
    bool parallel() const { return threads_ > 1 && n_ >= parallel_min_; }
    std::size_t n_ = 0, m_ = 0;
    std::size_t parallel_min_ = default_parallel_min_elements;
    int threads_ = default_threads();
    std::vector<int> adj_begin_;                 ///< n + 1 offsets into adj_
    std::vector<std::uint32_t> adj_;             ///< (pair << 1) | (1 if the element is j)
    std::vector<std::uint16_t> pair_class_;      ///< material_i · M + material_j
    std::vector<PairConstants> class_constants_; ///< M² entries
    std::vector<double> inv_mass_, inv_inertia_;
    // Predictor face terms of this step: w·X and whether the face counts.
    std::vector<double> wx_;
    std::vector<std::uint8_t> counts_;
    std::vector<std::vector<BreakEvent>> thread_breaks_;
    // von Mises bound: (0.99 Y)² (0 when not used), q per element, any element at or above it.
    static double von_mises_bound(const FractureRule& rule);
    double bound_ = 0;
    std::vector<double> q_;
    bool any_hot_ = true;
};

} // namespace mcafrac

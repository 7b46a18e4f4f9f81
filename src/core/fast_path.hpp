// The fast path of one time step (ARCHITECTURE.md "Performance", docs/performance.md): the same
// phases as the reference loops of phases.cpp, on the same stores, but
//  - the phases that scatter into elements in the reference (mean-stress predictor, element
//    tensors, forces) are per-element gathers, so each element sum is built by one thread, in
//    the order in which the reference adds the same terms (ascending pair order);
//  - the loops run over segments found once by build(): a pair *run* is a range of pairs with
//    consecutive i, consecutive j and one material class (build_lattice orders the pairs by
//    direction, row and column, so a body row gives one run per direction); an element *run* is
//    a range of consecutive elements of one material whose k-th incident pairs (ascending pair
//    order) are consecutive too, for k = 1..deg ≤ 6 (the interior of a body row). In a run every
//    access is unit-stride, the stencil gathers have fixed slots, and the loops are vector loops
//    (AVX-512, AVX2 or SSE2, chosen at run time, see VectorIsa). Pairs and elements outside runs
//    (body edges, periodic boxes, any other topology) form *indexed* segments that go through
//    the pair indices and a compact adjacency (CSR), as before;
//  - per-pair constants come from a small table indexed by the pair's material class, masses and
//    inertias are stored as reciprocals, so the loops multiply instead of dividing;
//  - the kinematics loop also commits r, n and computes the predictor's face terms, the
//    predictor gather also sets θ_old = θ, the pair update also computes each face's terms of
//    the element tensors, forces and torques once (ops::face_terms; they are the same for both
//    elements up to the force's sign), and one gather adds them into the element tensors and
//    forces: pairs are visited by 2 pair loops and 2 element gathers per step instead of 6 loops,
//    and sweep() runs these four in one pass over blocks of elements, each block's phases lagged
//    behind the kinematics just enough for their inputs to be final, so that the data of a step
//    is read from memory about once (the default; Simulation::set_fused);
//  - the pairs' per-step work values (Δr, Δl, predictor terms, bonded flags, the step's r, n,
//    the face terms) and the elements' a are not kept in the stores: the sweep holds them in a
//    small ring of block-sized work arrays per thread, reused as it goes, so that they are never
//    written to memory (σ_v and τ_v are copied to the stores, with Δr, Δl, Δϑ and a, only when
//    set_record_work is on, the default);
//  - with set_store_fields(false), σ̄, the occupancy and the committed r, n are not written to
//    the stores either (update_fields() recomputes them bit for bit when asked): the next step
//    recomputes the old r, n from the positions of the commit (xp_, yp_, 16 B per element
//    instead of 48 B per pair);
//  - with the von Mises criterion the gather also checks q = σ_eq² per element: q of the pair
//    tensor is at most the mean of its elements' q, so pairs well below the threshold (all of
//    them when no element is near it) are skipped without changing the list of breaks;
//  - every loop is an OpenMP `for` over segments or chunks, dynamically scheduled (the results
//    do not depend on which thread computes an item); break events are collected per thread and
//    sorted by pair.
// All the arithmetic is that of step_ops.hpp, which the reference loops call too; a skipped face
// is added as +0.0 in the vector loops, which leaves a sum bit for bit unchanged (a sum that
// starts at +0.0 is never −0.0). The two paths are bit-identical, for any number of threads and
// any VectorIsa (tests/unit/test_fast_path.cpp). The library is built with -ffp-contract=off so
// that no ISA variant fuses a multiply-add of its own: the only fused ones are the std::fma of
// step_ops.hpp, rounded once everywhere (FMA instructions in the AVX2 and AVX-512 kernels, which
// need a CPU with FMA; libm's fma in the reference loops and the SSE2 kernels).
//
// Nothing is allocated and no virtual call is made inside a step (the per-thread break buffers
// grow only when more pairs break in one step than ever before).
#pragma once

#include "core/boundary.hpp"
#include "core/criteria.hpp"
#include "core/geometry.hpp"
#include "core/model.hpp"
#include "core/phases.hpp"
#include "core/store.hpp"

#include <cstdint>
#include <vector>

namespace mcafrac {

/// Instruction set of the fast path's vector loops. `best` picks the widest one the CPU supports
/// (or the environment variable MCAFRAC_VECTOR_ISA = sse2 | avx2 | avx512); results are the
/// same for all of them.
enum class VectorIsa { best, sse2, avx2, avx512 };

class FastPath {
public:
    /// Builds the adjacency and the cached constants from the stores: pair topology (pr.i, pr.j),
    /// el.material, el.mass, el.inertia, pr.eta. Call again (Simulation::refresh_constants) if
    /// any of them changes. Everything else is read from the stores at every step.
    void build(const Model& model, const ElementStore& el, const PairStore& pr);

    /// First half kick and drift (phase kick_drift), `dt` the time step.
    void kick_drift(ElementStore& el, double dt, double mass_damping) const;
    /// Second half kick (phase kick_bc, before the imposed velocities).
    void half_kick(ElementStore& el, double dt, double mass_damping) const;
    /// Pair kinematics; commits r, n; computes the predictor's face terms (phase kinematics).
    void kinematics(const Box& box, const Model& model, ElementStore& el, PairStore& pr);
    /// Predictor gather: ϑ, Δϑ, a, occupancy; θ_old = θ (phase mean_stress). This and the next
    /// two need kinematics() first in the same step (it fills the step's private arrays).
    void mean_stress(const Model& model, ElementStore& el, const PairStore& pr);
    /// Pair stress update and viscous parts (phase pair_update).
    void pair_update(const Model& model, double dt, const ElementStore& el, PairStore& pr);
    /// Element tensors and forces in one gather (phases tensors and forces); with the von Mises
    /// criterion it also finds whether an element reaches the bound used by criteria().
    void tensors_forces(const Model& model, const FractureRule& rule, ElementStore& el,
                        const PairStore& pr);
    /// The first half kick and drift of a step with the imposed positions, for sweep().
    struct Drift {
        double mass_damping = 0;
        const Constraints* constraints = nullptr;
        double time = 0; ///< of the imposed positions
    };
    /// kinematics, mean_stress, pair_update and tensors_forces fused in one sweep over blocks
    /// of elements (fast_path.cpp); the same results as the four calls. With a drift, each
    /// block first gets kick_drift(el, dt, drift->mass_damping) and drift->constraints'
    /// impose_positions (the same results as before the sweep); with kick_damping ≥ 0, each
    /// block then gets half_kick(el, dt, kick_damping) as soon as its forces are done.
    void sweep(const Box& box, const Model& model, double dt, const FractureRule& rule,
               ElementStore& el, PairStore& pr, double kick_damping = -1.0,
               const Drift* drift = nullptr);
    /// Criteria of every bonded pair that may break; appends the pairs with f ≥ 1 to `out` in
    /// pair order (phase criteria). Call after tensors_forces.
    void criteria(const FractureRule& rule, ElementStore& el, const PairStore& pr,
                  std::vector<BreakEvent>& out);

    /// With true (the default), every step stores the element fields that only outputs read:
    /// σ̄ (el.sxx, el.syy, el.sxy, el.szz) and el.occupancy. With false, the fused sweep keeps
    /// σ̄ in the caches (it still stores it when a criterion other than the von Mises bound needs
    /// it) and stores the occupancy only for element segments with a face that does not count;
    /// fields_stale() is then true after a sweep, until update_fields() (less memory traffic
    /// per step). Results do not depend on it.
    void set_store_fields(bool on) { store_fields_ = on; }
    bool store_fields() const { return store_fields_; }
    /// Whether σ̄ or the occupancy in the stores are not those of the last step.
    /// With false, the sweep also leaves the committed geometry pr.r, pr.nx, pr.ny out of the
    /// store (the next step recomputes it bit for bit from the positions of the commit, kept
    /// by the fast path) unless a criterion reads the store every step.
    bool fields_stale() const { return sigma_stale_ || occ_stale_ || geom_lazy_; }
    bool occupancy_stale() const { return occ_stale_; }
    /// Makes σ̄ and the occupancy in the stores those of the last step, bit for bit: σ̄ is
    /// recomputed from the committed face stresses and normals, with the faces active as in the
    /// step (pr.bonded, before the breaks of the step: the caller passes pr with them undone),
    /// and the occupancy of the segments not stored is that of all faces counting.
    void update_fields(ElementStore& el, PairStore& pr);
    /// The fields are in the stores (the reference path wrote them).
    void mark_fields_fresh() { sigma_stale_ = occ_stale_ = geom_lazy_ = false; }

    /// With true (the default), the step also stores its work values that no later step reads
    /// in pr.sigma_v, pr.tau_v, pr.dr, pr.dl, el.dvol and el.a, as the reference loops do; with
    /// false these arrays are left alone and the values live only in the fast path's block work
    /// arrays (less memory traffic per step).
    void set_record_work(bool on) { record_work_ = on; }
    bool record_work() const { return record_work_; }

    /// Selects the vector instruction set (VectorIsa::best by default); an ISA the CPU lacks
    /// falls back to the best one it has.
    void set_vector_isa(VectorIsa isa);
    VectorIsa vector_isa() const { return isa_; }
    static const char* isa_name(VectorIsa isa);
    /// With false, build() puts every pair and element in indexed segments (the CSR loops only);
    /// for tests and comparisons. Takes effect at the next build().
    void set_runs(bool on) { use_runs_ = on; }
    /// Share of elements and of pairs in runs (the rest goes through indexed segments).
    double run_fraction_elements() const;
    double run_fraction_pairs() const;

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

    /// Kernel arguments (defined in fast_path.cpp).
    struct KickArgs;
    struct KinArgs;
    struct UpdateArgs;
    struct GatherArgs;
    struct PairWork;
    struct WorkMap;
    /// A range of pairs: a run (pairs p0 .. p0 + len − 1 with i = i0 + t, j = j0 + t, one class)
    /// or, when i0 < 0, indexed: the pairs indexed_pairs_[p0 .. p0 + len − 1], through pr.i, pr.j.
    /// Its t-th pair has the step's work values at index w + t of its block's work arrays.
    struct PairSegment {
        int p0 = 0, len = 0;
        int i0 = -1, j0 = -1; ///< i0 < 0: indexed
        int cls = 0;
        int block = 0; ///< the block of the pairs' j
        int w = 0;     ///< offset in the block's work arrays
        /// A run whose pairs all have pr.eta = eta (then read from here, not per pair).
        bool eta_uniform = false;
        double eta = 0;
    };
    /// A range of elements: a run (slot k of element e0 + t is pair base[k] + t, e is j in it
    /// when bit k of `side` is set, slots k ≥ deg unused; its elements are cut into the
    /// sub-ranges sub_ranges_[sub0 .. sub0 + nsub), in which every slot's work values are
    /// consecutive) or indexed (CSR adjacency). When mass_uniform, all its elements have
    /// 1/m = inv_mass, 1/J = inv_inertia.
    struct ElementSegment {
        int e0 = 0, len = 0;
        int deg = -1; ///< −1: indexed
        int material = 0;
        std::uint8_t side = 0;
        int base[6] = {};
        int sub0 = 0, nsub = 0;
        bool mass_uniform = false;
        double inv_mass = 0, inv_inertia = 0;
        int ix = 0; ///< indexed: its first element's entry in ix_begin_, ix_law_
    };
    /// Elements t0 .. t0 + n − 1 of an element run: the work values of slot k of element t0 + t
    /// are at index at[k] + t of the work arrays of block e0/block + dblock[k].
    struct SubRange {
        int t0 = 0, n = 0;
        int dblock[6] = {};
        int at[6] = {};
    };
    /// A face of an element of an indexed segment: the block of its pair's work values and
    /// (offset in them << 1) | (1 if the element is the pair's j).
    struct IndexedFace {
        int block = 0, local_side = 0;
    };

private:
    bool parallel() const { return threads_ > 1 && n_ >= parallel_min_; }
    void kick(ElementStore& el, double dt, double mass_damping, bool drift) const;
    KickArgs kick_args(ElementStore& el, double dt, double mass_damping) const;
    KinArgs kin_args(const Box& box, const Model& model, ElementStore& el, PairStore& pr);
    UpdateArgs update_args(const Model& model, double dt, const ElementStore& el, PairStore& pr);
    GatherArgs gather_args(const Model& model, const FractureRule* rule, ElementStore& el,
                           bool store_sigma = true, bool store_occ = true);
    void build_segments(const ElementStore& el, const PairStore& pr);
    /// Lag L of the fused sweep in blocks, and its number of regions.
    int lag() const;
    int sweep_regions(bool par) const;
    /// Lays out the work arrays for the sweep (fused) or the phase-by-phase calls; a no-op when
    /// the layout is already the one needed (it allocates only when it changes).
    void prepare_work(bool fused);
    WorkMap work_map(int thread);
    VectorIsa isa_ = VectorIsa::best;
    int isa_index_ = 0;
    // Segments by block of block_elements elements (a pair belongs to the block of its j):
    // block b owns pair_segments_[pair_block_[b] .. pair_block_[b+1]) and likewise elements.
    std::vector<PairSegment> pair_segments_;
    std::vector<ElementSegment> element_segments_;
    std::vector<SubRange> sub_ranges_;     ///< of the element runs, in order
    std::vector<int> indexed_pairs_;       ///< the pairs of indexed segments, by block
    std::vector<std::uint8_t> run_bonded_; ///< per pair segment: all its pairs bonded (this step)
    /// The elements of indexed element segments, in order: faces (CSR) and materials.
    std::vector<int> ix_begin_;
    std::vector<IndexedFace> ix_face_;
    std::vector<int> ix_law_;
    std::vector<int> pair_block_, element_block_;
    int blocks_ = 0;
    int reach_ = 0; ///< largest j − i of a pair
    bool use_runs_ = true;
    std::size_t run_pairs_ = 0, run_elements_ = 0;
    std::size_t n_ = 0, m_ = 0;
    std::size_t parallel_min_ = default_parallel_min_elements;
    int threads_ = default_threads();
    std::vector<int> adj_begin_;                 ///< n + 1 offsets into adj_
    std::vector<std::uint32_t> adj_;             ///< (pair << 1) | (1 if the element is j)
    std::vector<std::uint16_t> pair_class_;      ///< material_i · M + material_j
    std::vector<PairConstants> class_constants_; ///< M² entries
    std::vector<double> inv_mass_, inv_inertia_;
    // The step's work values of the pairs (Δr, Δl, the predictor's w·X and w, r, n, bonded as a
    // 64-bit integer, then the face terms in their place), by block: a block's pairs use one *slot*
    // of work_p_ entries per array, at their offset PairSegment::w. The fused sweep keeps a ring of
    // ring_ slots per thread, reused every ring_ blocks (the values of a block are dead 2L + 1
    // blocks later), so they stay in the caches; the blocks whose values cross a region boundary of
    // the threaded sweep, and every block phase by phase, have a slot of their own (block_slot_ ≥
    // 0).
    std::vector<int> pair_local_; ///< each pair's offset in its block's work arrays
    int work_p_ = 0;
    std::vector<double>
        work_d_; ///< per slot: Δr, Δl, w·X, w, r, nx, ny, then the 7 face terms (work_p_ each)
    std::vector<std::int64_t> work_i_; ///< per slot: bonded (work_p_)
    std::vector<double> work_e_;       ///< per slot: a of the block's elements
    std::vector<int> block_slot_;  ///< own slot of a block, or −1 − (block mod ring_): the ring
    int ring_ = 1, ring_base_ = 0; ///< ring slots per thread; first ring slot
    int work_key_[3] = {-1, -1, -1}; ///< layout made for (fused, threads, regions)
    bool record_work_ = true;
    // Element fields not stored by the last sweep (set_store_fields(false)).
    bool store_fields_ = true;
    bool sigma_stale_ = false, occ_stale_ = false;
    std::vector<char> hot_block_;  ///< per block: an element reached the von Mises bound
    std::vector<char> occ_stored_; ///< per element segment: occupancy stored by the sweep
    double occ_full_[7] = {};      ///< occupancy of k faces that all count (Σ w, k terms)
    std::vector<char> need_pairs_, need_stress_; ///< per block, for criteria() on stale σ̄
    /// The committed geometry is not in the store: r, n are those of the positions xp_, yp_ of
    /// the last commit, in box_.
    bool geom_lazy_ = false;
    std::vector<double> xp_, yp_;
    Box box_{};
    /// Writes the committed geometry to the store (when it is not there).
    void update_geometry(PairStore& pr);
    double w_ = 0;                  ///< Model::w
    std::vector<double> zz_factor_; ///< per material: LawConstants::zz_factor
    /// σ̄ of elements [e0, e1) from pr (faces active by pr.bonded and σ), into el.
    void element_stress(ElementStore& el, const PairStore& pr, int e0, int e1) const;
    std::vector<std::vector<BreakEvent>> thread_breaks_;
    // von Mises bound: (0.99 Y)² (0 when not used); any element at or above it.
    static double von_mises_bound(const FractureRule& rule);
    double bound_ = 0;
    bool any_hot_ = true;
};

} // namespace mcafrac

// A running MCA simulation: the stores, the model constants, the constraints and the flat time
// step (ARCHITECTURE.md "One time step"; shared note §12).
#pragma once

#include "core/boundary.hpp"
#include "core/fast_path.hpp"
#include "core/geometry.hpp"
#include "core/model.hpp"
#include "core/phases.hpp"
#include "core/store.hpp"
#include "core/timers.hpp"

#include <string>

namespace mcafrac {

/// Resultant of the internal forces on a group, sign-reversed: the force the supports exert
/// (N/m, N·m/m).
struct Reaction {
    double fx = 0, fy = 0, torque = 0;
};

/// Which implementation of the time step runs (ARCHITECTURE.md "Performance"). Both give
/// bit-identical results; the reference loops (phases.cpp) are the plain statement of the step,
/// the fast path (fast_path.cpp) is the default.
enum class StepPath { fast, reference };

class Simulation {
public:
    /// Lays the elements of `lattice` into the stores, bonds every pair, and computes masses and
    /// pair viscosities from `model`. `dt` is the time step (s), not checked here.
    Simulation(Lattice lattice, Model model, double dt);

    /// Adds a boundary condition on a named group of the lattice (throws std::invalid_argument
    /// for an unknown group).
    void add_boundary(const BoundaryCondition& bc);

    /// Runs phases 2–7 once at t = 0 so that the first step has forces (shared note §12).
    void initialize();

    /// One velocity-Verlet step of length dt.
    void step();

    /// Phases 2–7 alone on the current positions and angles (no integration, time unchanged):
    /// for kinematically driven checks such as a prescribed rigid rotation.
    void compute_forces();

    /// Sets the fracture criterion (default: none, bonds never break).
    void set_fracture(const FractureRule& rule) { fracture_ = rule; }
    const FractureRule& fracture() const { return fracture_; }
    /// Pairs broken in the last call of compute_forces (step or initialize).
    const std::vector<BreakEvent>& last_breaks() const { return breaks_; }
    /// Pairs broken since the start.
    long broken_pairs() const { return broken_total_; }

    /// Selects the step implementation. The default is StepPath::fast, or StepPath::reference
    /// when the environment variable MCAFRAC_STEP_PATH is "reference". The reference loops' work
    /// arrays pr.r_new, pr.nx_new, pr.ny_new are allocated only while the reference path is
    /// selected (the fast path commits r and n in its kinematics loop); pr.dr and pr.dl hold the
    /// step's increments on the reference path only (the fast path keeps them in its block work
    /// arrays).
    void set_step_path(StepPath path);
    StepPath step_path() const { return path_; }
    /// OpenMP threads of the fast path. The default (0) is OMP_NUM_THREADS when that variable is
    /// set, else 1 thread. Results do not depend on it.
    void set_threads(int threads) { fast_.set_threads(threads); }
    int threads() const { return fast_.threads(); }
    /// The fast path uses its threads only for samples of at least this many elements (default
    /// FastPath::default_parallel_min_elements); results do not depend on it.
    void set_parallel_threshold(std::size_t elements) { fast_.set_parallel_min_elements(elements); }
    std::size_t parallel_threshold() const { return fast_.parallel_min_elements(); }
    /// The fast path runs phases kinematics to forces as one fused sweep (default; timed as
    /// Phase::fused) or phase by phase (false, or the environment variable MCAFRAC_FUSED=0; each
    /// phase timed on its own). Results do not depend on it.
    void set_fused(bool fused) { fused_ = fused; }
    bool fused() const { return fused_; }
    /// Whether the fast path stores the step's work values that no later step reads: the
    /// viscous face stresses pr.sigma_v, pr.tau_v, the increments pr.dr, pr.dl, el.dvol and el.a
    /// (default true; the reference path always does). With false it keeps them in its block
    /// work arrays only, which saves memory traffic, and those arrays keep their old values:
    /// for runs whose outputs do not read them. Results do not depend on it.
    void set_record_work(bool on) { fast_.set_record_work(on); }
    bool record_work() const { return fast_.record_work(); }
    /// Whether every step stores the element fields that only outputs read: σ̄ (el.sxx,
    /// el.syy, el.sxy, el.szz) and el.occupancy, and the committed geometry pr.r, pr.nx, pr.ny
    /// (default true; the reference path always does). With false, the fused fast path keeps
    /// them out of the stores (less memory traffic per step: σ̄ stays in the caches, the
    /// geometry is recomputed at the next step from the positions of the commit, which the
    /// fast path keeps), and a caller that reads or writes them by hand after a step calls
    /// update_fields() first (the run driver before every output and checkpoint; set_step_path
    /// and refresh_constants do it themselves). Results do not depend on it.
    void set_store_fields(bool on) { fast_.set_store_fields(on); }
    bool store_fields() const { return fast_.store_fields(); }
    /// Makes σ̄, el.occupancy, pr.r, pr.nx and pr.ny those of the last step, bit for bit as if
    /// they had been stored (a no-op when they are already there); the next step then reads
    /// the geometry from the store again. elastic_energy() needs the occupancy.
    void update_fields();
    bool fields_stale() const { return fast_.fields_stale(); }
    /// Vector instruction set of the fast path (VectorIsa::best by default, or the environment
    /// variable MCAFRAC_VECTOR_ISA); results do not depend on it.
    void set_vector_isa(VectorIsa isa) { fast_.set_vector_isa(isa); }
    /// With false, the fast path uses its indexed (CSR) loops only, not the unit-stride runs
    /// (for tests and comparisons; the results are the same).
    void set_fast_runs(bool on) {
        update_fields();
        fast_.set_runs(on);
        fast_.build(model_, el, pr);
    }
    /// The fast path (for its statistics: vector_isa(), run_fraction_elements(), …).
    const FastPath& fast_path() const { return fast_; }
    /// Rebuilds the fast path's cached topology and constants. Needed only after changing
    /// el.mass, el.inertia, el.material or the pair list by hand; the state (positions,
    /// velocities, angles, stresses, bonded flags, …) is read from the stores at every step.
    void refresh_constants();
    /// Bytes held by the stores and the fast path (sum of vector capacities).
    std::size_t memory_bytes() const;

    /// Removes every boundary condition (the prescribed flags are cleared too).
    void clear_boundaries();

    /// Σ ½mv² + ½Jω² (J/m).
    double kinetic_energy() const;
    /// Elastic energy of the many-body law (J/m): Σ_pairs ½ S (c_i+c_j)[(σ − m_p)² + τ²] +
    /// Σ_elements ½ κ_k ϑ_k², with m_p the pair's many-body part; exact for small strain while
    /// the set of active faces is fixed (docs/model.md §8). Reads el.occupancy: throws
    /// std::logic_error when it is stale (set_store_fields(false) without update_fields()).
    double elastic_energy() const;
    /// Reaction on a group (after the last force computation).
    Reaction reaction(const std::string& group) const;
    /// Largest |F| over the free components of all elements (N/m): the static residual.
    double residual_force() const;
    /// Index of the first element whose state is not finite or whose speed exceeds
    /// `speed_limit` (m/s); −1 if none.
    int find_blow_up(double speed_limit) const;

    const Lattice& lattice() const { return lattice_; }
    const Model& model() const { return model_; }
    double time_step() const { return dt_; }
    double time() const { return time_; }
    long steps() const { return steps_; }
    const PhaseTimers& timers() const { return timers_; }

    /// Restores the step counter, the time (s), the broken-pair total and the phase timers of a
    /// checkpoint (src/io/checkpoint.hpp). The stores' state arrays are restored by the caller
    /// (they are public); this then rebuilds the fast path's cached constants.
    void restore(double time, long steps, long broken_total, const PhaseTimers& timers);

    ElementStore el;
    PairStore pr;
    /// Absolute-velocity damping (1/s) for static relaxation only (0 in loading runs).
    double mass_damping = 0.0;

private:
    /// compute_forces; with then_kick, the fused fast path also does the step's second half kick
    /// (returns whether it did); with a drift, it also does the step's first half kick, drift
    /// and imposed positions (FastPath::sweep; the fused fast path only).
    bool compute_forces(bool then_kick, const FastPath::Drift* drift = nullptr);
    Lattice lattice_;
    Model model_;
    Constraints constraints_;
    FractureRule fracture_;
    std::vector<BreakEvent> breaks_;
    long broken_total_ = 0;
    double dt_ = 0;
    double time_ = 0;
    long steps_ = 0;
    PhaseTimers timers_;
    StepPath path_ = StepPath::fast;
    bool fused_ = true;
    FastPath fast_;
};

} // namespace mcafrac

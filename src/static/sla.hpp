// Sequentially linear breaking (docs/quasi_static.md §3): the static solution for a unit
// displacement of the driven row, the critical load factor of every bonded pair, breaking, and
// the active set of the unbonded (contact) faces. No I/O: the run driver is sla_run.cpp.
#pragma once

#include "core/boundary.hpp"
#include "static/solver.hpp"
#include "static/stiffness.hpp"

#include <future>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace mcafrac::qs {

struct SlaOptions {
    Component driven = Component::y;
    std::vector<int> driven_elements;  ///< moved by the unit displacement
    std::vector<int> support_elements; ///< reaction reported as support force
    FractureRule rule;
    double friction = 0.3; ///< μ of closed contacts: stick while |τ| ≤ μ|σ|
    /// Pairs within this relative margin of the critical one break together. 100 × the
    /// refinement tolerance: mirror-image pairs of a symmetric sample differ by the solve's
    /// error, so a tighter margin would group them by round-off.
    double tie = 1e-6;
    double regularization = 1e-10; ///< diagonal shift of K_ff, relative to the mean bond stiffness
    /// Full refactorisation once the rank-one modifications since the last one have taken this
    /// many times as long as a factorisation: it resets their round-off, which the solves'
    /// confirmation by the full operator watches anyway (docs/quasi_static.md §4). At 0.25 mm
    /// ratio 8 gave 7 refactorisations instead of 40–58, the same mean friction iterations and
    /// no failed confirmation.
    double refactor_time_ratio = 8.0;
    /// Also refactorise before the next face changes once a solve's confirmation finds the true
    /// residual above this many times the tolerance where the iteration's own residual was below
    /// it: that gap is the factor's error (M ≠ the symmetric part; docs/quasi_static.md §4). A
    /// fresh factor's gap at 0.125 mm is 1.0–1.4 times the tolerance; late in the cascade the
    /// updates' round-off made it 2–22 times. 0: off, the default: with 2, three of four 0.125 mm
    /// runs took the cascade into the mechanisms of §3.4 (then not handled) and a restart on the
    /// whole sample, although the fourth took 922 s. With §3.4 the cascade is shallow (2
    /// refactorisations a run at 0.125 mm) and the rule was not measured again.
    double refactor_drift = 0.0;
    /// Iterative refinement until the residual is below this fraction of the right-hand side.
    double refinement_tolerance = 1e-8;
    /// The contact active set is first judged on the solution at this looser tolerance; the
    /// solve goes on to refinement_tolerance (the same iteration, resumed) once that solution
    /// asks for no change, and the active set is judged again (docs/quasi_static.md §3.2).
    /// After one solve of the factor the residual is typically 10⁻⁵ of the load, so the rounds
    /// that change faces cost one solve each instead of 5–12. 0 = every round tight.
    double active_set_tolerance = 1e-6;
    /// Cap on one linear solve's GCR iterations: its loose round, the tight continuation and a
    /// fallback to the full operator together (docs/quasi_static.md §3.2). In the 0.125 mm
    /// cascade, with 200+ sliding faces, the loose round alone takes 10–12.
    int max_refinement_iterations = 30;
    /// The friction iteration's directions are solved only where the Coulomb terms read them
    /// (CholmodSolver::solve_subset; docs/quasi_static.md §3.2); false = full solves.
    bool subset_solves = true;
    /// A linear solve with sliding faces starts from the previous solution (docs/
    /// quasi_static.md §3.2, "Warm start") when that residual, formed exactly without a solve, is
    /// below the last cold start's; such a solve goes to refinement_tolerance at once.
    bool warm_start = true;
    /// A solution in which a DOF moves 10³ times what a unit driven displacement can (a
    /// mechanism that only the regularisation holds) sets the sliding faces of the elements it
    /// moves to stick (docs/quasi_static.md §3.4). false: left to the regularisation.
    bool stick_mechanisms = true;
    int max_active_set_iterations = 50;
    /// Active-set rounds in which faces may also close or stick again (then only release).
    int free_active_set_iterations = 5;
    /// A face whose tightening change (open → closed, slip → stick, a slip reversal) the cycle
    /// guard refused stays held in later solves until |σ| + |τ| of its law exceeds this factor
    /// times its value when it was held (docs/quasi_static.md §3.2). 0: no holds.
    float hold_growth = 2.0f;
    SolverOptions solver;
    /// Elements of the breaking zone (per element; empty = the whole sample): only pairs with
    /// both elements in it may break or change contact state, and the static problem is
    /// condensed onto it (docs/quasi_static.md §4.2). A pair outside that becomes critical, or an
    /// open face outside that closes, raises ZoneTooSmall.
    std::vector<std::uint8_t> zone;
    /// Inner zone (per element; empty = none; only with a zone, and cut to it): the zone's
    /// problem is condensed once more onto it, so that the solves of every break are on the
    /// small problem around the damage (docs/quasi_static.md §4.3). A pair of the zone outside
    /// it that would break, or an open face that would close, raises ZoneTooSmall with `inner`.
    std::vector<std::uint8_t> inner_zone;
    /// Solves whose check outside the zone (the full field by back substitution, the criteria of
    /// the pairs outside, the open faces outside) is deferred and done for several at once, with
    /// one back substitution (docs/quasi_static.md §4.4); 1 = after every solve. A violation
    /// found late raises ZoneTooSmall with `late`: the breaks since the last check are not the
    /// uncondensed sequence, and the caller must start again with a larger zone.
    int check_batch = 1;
    /// A checked solve in which a bonded pair outside the zone reaches this fraction of the
    /// zone's largest failure index raises ZoneTooSmall (not late) at the next critical(), after
    /// the pending solves are checked: the zone then grows in place before the pair is critical,
    /// instead of a later check finding it late (a restart). 0 = off (docs/quasi_static.md §4.4).
    double zone_warning = 0;
    /// Threads for the deferred checks: with 2 or more, each batch is checked on a second thread
    /// while the solves go on (docs/quasi_static.md §4.4); 0 = the explicit solver's rule
    /// (omp_get_max_threads() when OMP_NUM_THREADS is set, else 1).
    int check_threads = 0;
    /// BLAS threads of the condensations' factorisations and batched back substitutions
    /// (run.blas_threads; docs/quasi_static.md §4.2, "Threads").
    int blas_threads = 1;
};

/// A pair outside the breaking zone reached its threshold first, or an open face outside it
/// closed: the zone must grow (the run would otherwise not be the exact one).
struct ZoneTooSmall : std::runtime_error {
    std::size_t pair;
    bool inner; ///< the pair is in the (outer) zone: growing the inner zone is enough
    bool late;  ///< found by a deferred check: the run since that solve must be redone
    ZoneTooSmall(std::size_t p, bool in, const std::string& what, bool lt = false)
        : std::runtime_error(what), pair(p), inner(in), late(lt) {}
};

/// Wall seconds of the parts of Sla that are not CHOLMOD calls (those are in SolverStats).
struct SlaTimes {
    double op = 0;         ///< matrix-free applications of the full operator A (T region + S)
    long ops = 0;          ///< their number
    double friction = 0;   ///< Coulomb part F v of the operator, around the sliding faces
    double state = 0;      ///< evaluation of stresses and element tensors from a solution
    double criteria = 0;   ///< failure indices of the zone's bonded pairs (critical())
    double check = 0;      ///< deferred checks outside the zone (check(): back substitution, full
                           ///< states, criteria of the pairs outside, support reactions); on the
                           ///< second thread when the checks run beside the solves
    double check_wait = 0; ///< time the solves waited for a check running beside them
    /// Back substitutions of the inner level (the zone's solution from the inner one, every
    /// solve), over all inner zones of the run.
    double inner_expand = 0;
};

class Sla {
public:
    /// `sim` supplies the sample (reference geometry, prescribed flags, bonded flags).
    Sla(const Simulation& sim, SlaOptions opt);
    ~Sla(); ///< waits for a check running beside the solves
    Sla(const Sla&) = delete;
    Sla& operator=(const Sla&) = delete;

    /// Solves for the unit displacement with the current bonds, iterating the contact active set.
    /// Returns the number of active-set iterations (≥ 1).
    int solve();

    /// Bonded, breakable pairs whose failure index at the unit load is within `tie` of the
    /// largest; returns that largest index f_max (0 when nothing can break).
    /// With deferred checks (check_batch > 1) the pairs outside the zone are compared with it
    /// later (check()); this call runs check() once check_batch solves are pending.
    double critical(std::vector<std::size_t>& pairs);
    /// True when the deferred checks run on a second thread beside the solves.
    bool checks_beside() const { return beside_; }
    /// Does the deferred checks of the pending solves (see SlaOptions::check_batch): afterwards
    /// displacement(), state(), tensors() and support_force() are those of the whole sample
    /// for the last solve. Raises ZoneTooSmall (late) on a violation.
    void check();
    /// Number of solve() calls so far; the id of the last solve's solution.
    long solution_id() const { return solutions_; }
    /// Support reactions of checked solutions not yet taken: (solution id, unit-load support
    /// force), in solve order; cleared by the call.
    std::vector<std::pair<long, double>> take_checked_supports();
    /// Failure index of pair p at the unit load (bonded pairs).
    double failure_index(std::size_t p) const;
    /// Replaces the breaking zone (empty: none) and condenses again at the current face states;
    /// call solve() afterwards. Exact at any time: what was broken so far was checked to be the
    /// uncondensed sequence (ZoneTooSmall is raised before a break, or by the solve it
    /// invalidates).
    void set_zone(std::vector<std::uint8_t> zone, std::vector<std::uint8_t> inner_zone = {});
    /// Replaces the inner zone (empty: none) at the current face states, keeping the zone's
    /// factorisation; exact in the same sense as set_zone. Call solve() afterwards.
    void set_inner_zone(std::vector<std::uint8_t> inner_zone);
    /// Breaks the pairs (the factorisation is updated; call solve() afterwards).
    void break_pairs(const std::vector<std::size_t>& pairs);

    /// Driven-row reaction (N/m) and support reaction for the unit displacement (the latter NaN
    /// while the solve's check is pending).
    double force() const { return force_; }
    double support_force() const { return support_; }
    /// True when every interface pair is unbonded and open.
    bool interface_open() const;

    const StaticModel& model() const { return model_; }
    /// Unit solution, per DOF, and its state and element tensors: of the whole sample after
    /// check() (or every solve with check_batch = 1), else exact on the zone only.
    const std::vector<double>& displacement() const { return u_; }
    const LinearState& state() const { return state_; }
    const std::vector<Stress>& tensors() const { return tensors_; }
    const SolverStats& solver_stats() const { return solver_.stats(); }
    const SlaTimes& times() const { return times_; }
    /// The condensation onto the zone (nullptr without a zone).
    const Condensation* condensation() const { return zone_cond().get(); }
    /// The condensation of the zone's problem onto the inner zone (nullptr without one).
    const Condensation* inner_condensation() const { return outer_.cond ? cond_.get() : nullptr; }
    /// Elements in the zone, DOFs of the condensed problem (0, 0 without a zone).
    std::size_t zone_elements() const { return outer_.cond ? outer_.zone_count : zone_count_; }
    std::int64_t condensed_dofs() const {
        const Condensation* c = condensation();
        return c ? c->t_size() : 0;
    }
    /// Elements in the inner zone, DOFs of its problem (0, 0 without one).
    std::size_t inner_elements() const { return outer_.cond ? zone_count_ : 0; }
    std::int64_t inner_dofs() const { return outer_.cond ? cond_->t_size() : 0; }
    long active_set_changes() const { return contact_changes_; }
    bool active_set_converged() const { return active_set_converged_; }
    /// Linear solves whose refinement (friction iteration) did not reach the tolerance.
    long unconverged_solves() const { return unconverged_solves_; }
    /// Refactorisations made because of SlaOptions::refactor_drift.
    long drift_refactorizations() const { return drift_refactorizations_; }
    /// Contact faces left with a violated condition by the cycle guard (closing or sticking
    /// again would have been needed), summed over all solves.
    long active_set_violations() const { return active_set_violations_; }
    /// Faces held by the cycle guard (counted once per hold) and holds released because the
    /// face's stresses grew by SlaOptions::hold_growth.
    long holds() const { return holds_; }
    /// Mechanisms (docs/quasi_static.md §3.4): sliding faces set to stick because they drove
    /// one; faces opened instead (stuck before in the same solve, judged to slip again); and
    /// solutions with a mechanism that no sliding face drives (left as they are).
    long mechanism_sticks() const { return mechanism_sticks_; }
    long mechanism_opens() const { return mechanism_opens_; }
    long mechanisms_unresolved() const { return mechanisms_unresolved_; }
    long hold_releases() const { return hold_releases_; }
    /// Linear solves started from the previous solution (SlaOptions::warm_start).
    long warm_starts() const { return warm_starts_; }

private:
    void refactorize();
    void setup_zone();
    /// Condenses the current (zone) level onto opt_.inner_zone at the current faces.
    void setup_inner();
    /// Swaps the current level's members with `other` (moves a level in or out of outer_).
    struct Level;
    void swap_level(Level& other);
    /// Pairs that may change state in the zone (the zone's level, also with an inner zone).
    const std::vector<std::uint8_t>& zone_pairs() const;
    /// The same pairs as an ascending list (the zone's level).
    const std::vector<int>& zone_pair_list() const;
    /// variable_ and variable_list_ for the elements flagged in `el` (pairs with both in it).
    void set_variable(const std::vector<std::uint8_t>& el);
    /// The zone's condensation (that of the zone's level, also with an inner zone).
    const std::unique_ptr<Condensation>& zone_cond() const {
        return outer_.cond ? outer_.cond : cond_;
    }
    /// The T elements of a zone: the zone and two rings (see setup_zone).
    std::vector<std::uint8_t> with_rings(std::vector<std::uint8_t> zone) const;
    /// −K u₁ (the right-hand side before the prescribed DOFs are removed) on the T DOFs of the
    /// current level, at the current faces.
    std::vector<double> t_rhs_raw();
    /// Unit-displacement vector of the driven DOFs (per DOF).
    std::vector<double> driven_unit() const;
    /// After a zone solve: the solution on the zone's T, the zone's state, the driven-row
    /// reaction, the inner zone's check; the check outside the zone is queued (check()).
    void finish_zone_solve();
    /// The bonded pairs outside the zone against the zone's largest failure index fmax in the
    /// full state `st` (with its element tensors): `breaks`, the pair with the largest index if it
    /// is at or within the tie margin of fmax (it would break now, or together with the zone's
    /// critical pairs); else `warn`, that pair if its index is at least zone_warning · fmax.
    /// pairs() where none.
    struct Outside {
        std::size_t breaks, warn;
    };
    Outside judge_outside(const StaticModel& m, double fmax, const LinearState& st,
                          const std::vector<Stress>& tensors,
                          const std::vector<std::uint8_t>& zone) const;
    /// Support reaction (unit load) of a state: the support elements' internal force component.
    double support_reaction(const StaticModel& m, const LinearState& st) const;
    /// force_ and support_ from the current state (full, or with a region exact on its core, for
    /// force_ only).
    void reactions(const Region* r = nullptr);
    /// Changes face p in the model (and the warm start's Δ); its rank-one terms wait in
    /// pending_new_/pending_old_ for apply_face_changes().
    void change_face(std::size_t p, Face f, bool unbond);
    /// The pending terms of the face changes made since the last call, applied to the factor in
    /// one modify (or a refactorisation when the updates have cost enough, docs §4).
    void apply_face_changes();
    /// One linear solve at the current faces, to opt_.active_set_tolerance (`tight` false) or
    /// to opt_.refinement_tolerance; with `tight` after a loose solve and no face change since,
    /// the same GCR iteration goes on. Ends with the state of the solve's region.
    void linear_solve(bool tight);
    /// What the current state asks of the contact faces in active-set round `round`: the face
    /// changes, and the cycle guard's violations, holds and hold releases.
    struct ActiveSet {
        std::vector<std::tuple<std::size_t, Face, int>> changes; ///< pair, face, slip sign
        long violations = 0;
        std::vector<std::size_t> released;               ///< holds released
        std::vector<std::pair<std::size_t, float>> held; ///< faces held, with |σ| + |τ|
    };
    ActiveSet judge_active_set(int round) const;
    /// A mechanism in the last solution (docs/quasi_static.md §3.4): the sliding faces of the
    /// elements it moves, set to stick in `as` (replacing their judgement).
    void stick_mechanism(ActiveSet& as);
    /// The guard's counters and holds of the judgement whose changes are made.
    void commit_active_set(const ActiveSet& as);
    /// The sliding faces and their region, for friction().
    void prepare_friction();
    /// out = F v: the Coulomb tractions of the sliding faces for v (vectors of the solve's space).
    void friction(const std::vector<double>& v, std::vector<double>& out);

    SlaOptions opt_;
    StaticModel model_;
    FreeDofs free_;
    CholmodSolver solver_;
    double reg_ = 0;
    std::vector<std::uint8_t> interface_;
    std::vector<double> u_;
    LinearState state_;
    std::vector<Stress> tensors_;
    double force_ = 0, support_ = 0;
    double update_seconds_at_factor_ = 0;
    bool refactor_due_ = false; ///< a confirmation saw the factor's error (refactor_drift)
    long drift_refactorizations_ = 0;
    void factorized(); ///< after every factorisation of solver_: the updates' clocks reset
    std::vector<RankOne> pending_new_, pending_old_; ///< change_face → apply_face_changes
    long contact_changes_ = 0;
    long unconverged_solves_ = 0;
    long active_set_violations_ = 0;
    long holds_ = 0, hold_releases_ = 0, warm_starts_ = 0;
    long mechanism_sticks_ = 0, mechanism_opens_ = 0, mechanisms_unresolved_ = 0;
    std::vector<std::size_t> mech_stuck_; ///< faces stuck for a mechanism in this solve()
    mutable SlaTimes times_;
    std::vector<int> slip_faces_; ///< the sliding faces of the current linear solve
    Region slip_region_;          ///< core: their elements
    LinearState friction_work_;
    /// The GCR iteration of the last linear solve (docs/quasi_static.md §3.2), kept so that a
    /// loose solve can be continued to the tight tolerance.
    struct Gcr {
        std::vector<double> b, x, r;
        std::vector<std::vector<double>> P, Q; ///< directions, their orthonormal images A p
        /// With subset solves: the directions' preimages w = M p (instead of P), and s with
        /// x = M⁻¹ s (x is materialised from s when x_valid is false).
        std::vector<std::vector<double>> W;
        std::vector<double> s;
        /// After a warm start: x₀ and s₀ = M x₀ (x = x₀ + M⁻¹ s, s = Σ α w).
        std::vector<double> x0, s0;
        std::vector<std::int64_t> cset; ///< the set of the subset solves (ascending)
        bool warm = false;
        bool subset = false;
        bool x_valid = true;
        bool full_op = false; ///< images by the full operator (after a failed confirmation)
        int iterations = 0;   ///< solves of the factor beyond the first
        bool tight = false;   ///< converged to refinement_tolerance (else the loose one)
        bool open = false;    ///< may be continued: no face has changed since
    };
    Gcr gcr_;
    /// The warm start (SlaOptions::warm_start): the last solution x with M x = s (M the factor
    /// it was solved with), and delta = (M_now − M) x, accumulated by change_face; in the
    /// numbering of the level it was solved on (reset at a level change); cold_r0 = |r₀| of the
    /// last cold start with sliding faces on the level.
    struct Warm {
        std::vector<double> x, s, delta;
        bool valid = false;
        double cold_r0 = 0;
    };
    Warm warm_;
    std::vector<float> held_; ///< per pair: |σ| + |τ| when the cycle guard held it, 0 = free
    bool active_set_converged_ = true;
    // Zone (condensed) mode: the members below are those of the level the solves are on (the
    // zone's, or with an inner zone the inner one's); outer_ holds the zone's level while an inner
    // zone is in use (its condensation maps the zone's T solution to the full one).
    struct Level {
        std::unique_ptr<Condensation> cond;
        FreeDofs tdofs;
        Region op_region, state_region;
        SparseUpper d0;
        SymmetricProduct d0_product;
        std::vector<double> b0_t;
        std::vector<std::uint8_t> variable;
        std::vector<int> variable_list;
        std::size_t zone_count = 0;
    };
    Level outer_;
    double load_norm_ = 0; ///< with an inner zone: |b̃_T| of the zone's problem (solve tolerance)
    /// A face state change, replayed on check_model_ (the faces as of each checked solve).
    struct FaceChange {
        std::size_t p;
        Face face;
        std::int8_t sign;
        bool unbond;
    };
    /// A solve whose check outside the zone is pending: its solution on the zone's T DOFs, the
    /// largest failure index in the zone (−1 before critical()), and the face changes made
    /// between the previous solve and this one.
    struct Pending {
        std::vector<double> x;
        double fmax = -1;
        long id = 0;
        std::vector<FaceChange> changes;
    };
    /// The outcome of checking a batch: the support reactions, the first violation, the full
    /// state of the last solve of the batch.
    struct Checked {
        std::vector<long> ids;
        std::vector<double> support;
        bool violation = false; ///< in the entry after the checked ones
        long bad_id = 0;        ///< that entry's solve
        std::size_t pair = 0;   ///< the violating pair
        bool closes = false;    ///< an open face outside closes (else a pair breaks)
        /// A checked solve's pair outside the zone at or above SlaOptions::zone_warning of the
        /// zone's largest failure index (pairs() if none).
        std::size_t warn_pair = ~std::size_t(0);
        std::vector<double> u; ///< full solution of the last entry checked
        LinearState state;     ///< its state and tensors (on check_model_'s faces)
        std::vector<Stress> tensors;
        double seconds = 0;
    };
    /// Checks a batch (any thread): one back substitution by the zone's condensation `c1` for
    /// all, then per solution the face changes replayed on check_model_, the full state, the
    /// support reaction, the open faces and the bonded pairs outside the zone (`zone`: the
    /// zone's pairs).
    /// `c` brings work buffers (spare_state()).
    Checked run_checks(std::vector<Pending> batch, const std::vector<std::uint8_t>& zone,
                       Condensation* c1, Checked c);
    /// The buffers of the last batch's full state, for the next check (that state is then
    /// forgotten: it is not the current solve's).
    Checked spare_state();
    /// Takes the result of a check running beside the solves (waiting for it with `wait`, else
    /// only when it is done) and applies it: supports, or ZoneTooSmall on a violation.
    void collect(bool wait);
    /// Applies a batch's outcome: its supports; ZoneTooSmall on a violation (late unless it is in
    /// the current solve), else the batch becomes last_.
    void apply_checked(Checked& c);
    /// Waits for a check beside the solves and keeps its outcome for collect() (before a level
    /// changes: the check reads the zone's condensation).
    void wait_check();
    /// check_model_ set to the current faces (after pending solves were dropped).
    void resync_check_model();
    std::vector<Pending> pending_;
    std::vector<FaceChange> face_log_;         ///< face changes since the last queued solve
    std::unique_ptr<StaticModel> check_model_; ///< faces as of the last solve handed to a check
    bool beside_ = false;
    std::unique_ptr<Checked> waited_; ///< outcome taken by wait_check(), not yet applied
    /// The last batch checked without a violation: the full state of its last solve
    /// (ids.back(); for check() when that is the current solve). ids empty: none.
    Checked last_;
    std::vector<std::pair<long, double>> checked_supports_;
    std::size_t warned_ = ~std::size_t(0); ///< a pair of a Checked::warn_pair, for critical()
    long solutions_ = 0;
    std::vector<std::uint8_t> variable_; ///< per pair: may change state (both elements in zone)
    std::vector<int> variable_list_;     ///< the pairs of variable_, ascending
    std::vector<int> interface_list_;    ///< the interface pairs, ascending
    /// Pairs whose face this Sla has changed (ascending): the only ones that can slide, so
    /// prepare_friction looks for the sliding faces among them instead of all pairs.
    std::vector<int> changed_faces_;
    std::vector<double> react_f_; ///< work vector of reactions() with a region (per DOF)
    /// The full solutions of the batch being checked (run_checks; one check at a time), kept so
    /// that a check does not allocate (and fault in) a batch of full vectors each time.
    std::vector<std::vector<double>> check_xf_;
    std::size_t zone_count_ = 0;
    std::unique_ptr<Condensation> cond_;
    FreeDofs tdofs_;                  ///< T numbering per global DOF
    Region op_region_, state_region_; ///< cores: the T elements, the zone elements
    SparseUpper
        d0_; ///< S − K_TT(faces at condensation, regularised), T numbering: S' = d0_ + K_TT(now)
    SymmetricProduct d0_product_; ///< d0_ for the operator's products (its dense Γ block)
    std::vector<double> b0_t_;    ///< T part of −K u₁ at the condensation
    std::vector<double> zero_u_;  ///< all-zero DOF vector, written and reset on T only
    LinearState work_;
    std::vector<double> u1_;           ///< the unit displacement (prescribed DOFs; per DOF)
    std::vector<double> ku_, kv_, uu_; ///< work vectors of linear_solve (per DOF)
    std::future<Checked> job_;         ///< a check beside the solves (declared last: joined first)
};

} // namespace mcafrac::qs

namespace mcafrac::qs {

/// Copies the static state at load factor `lambda` (displacement of the driven row, m) into the
/// stores of `sim` (the one the Sla was built from), for the output grids and the verification
/// helpers: positions, angles, face stresses (σ*, the law stress, for unbonded faces), bonded
/// flags and element tensors; velocities zero.
void write_state(const Sla& sla, double lambda, Simulation& sim);

} // namespace mcafrac::qs

// The incremental quasi-static path (run.static_path = "incremental", docs/quasi_static.md §3.3):
// the exact slow-loading limit of the explicit law as a piecewise linear path. Between two events
// every face keeps its state, so the stresses are affine along the path; an event is the first
// point where a bonded pair reaches its threshold or a contact face reaches the edge of its state
// (stick → slip at |τ*| = μ|σ|, closed → open at σ = 0, open → closed at σ* = 0). The law is
// the explicit one in rate form: the committed stresses are kept per pair and only their rates
// come from the linearised law, so a change of state never changes a stress already reached; the
// friction of a sticking face carries the offset of the slip it has made. A break that drops a
// traction (the face opens or slides) leaves a residual force, which is released at fixed load
// along the same kind of path (a release segment) before the loading goes on. No I/O.
#pragma once

#include "core/boundary.hpp"
#include "static/solver.hpp"
#include "static/stiffness.hpp"

#include <cstdint>
#include <vector>

namespace mcafrac::qs {

struct IncrementalOptions {
    Component driven = Component::y;
    std::vector<int> driven_elements;  ///< moved by the load U (m)
    std::vector<int> support_elements; ///< reaction reported as support force
    FractureRule rule;
    double friction = 0.3; ///< μ of closed contacts
    /// Events within this relative distance along the path of the first one happen together
    /// (as SlaOptions::tie: mirror-image pairs differ by the solve's error).
    double tie = 1e-6;
    double regularization = 1e-10; ///< diagonal shift of M, relative to the mean bond stiffness
    /// The Coulomb iteration (GCR on the full operator, preconditioned by the factor of its
    /// symmetric part) stops at this residual relative to the right-hand side.
    double tolerance = 1e-10;
    int max_iterations = 200;
    /// Rounds of the rate problem at an event (faces at the edge of their state choose the state
    /// that their rates are consistent with); after half of them only releasing changes.
    int max_rate_rounds = 20;
    /// Full refactorisation after this many face changes (their rank-one updates accumulate
    /// round-off). A count, not a time, so that a run is reproducible.
    int refactor_every = 200;
    SolverOptions solver;
};

/// What one segment of the path did.
struct PathSegment {
    bool release = false;            ///< a release at fixed load (else a loading segment)
    double length = 0;               ///< load added (m) or fraction of the residual released
    bool complete = false;           ///< reached the load limit, or the release reached equilibrium
    std::vector<std::size_t> broken; ///< pairs broken at its end
    /// Failure index of each broken pair at the break (≥ 1 − tie), parallel to `broken`.
    std::vector<double> broken_index;
    int face_changes = 0; ///< contact faces that changed state at its end
    /// Driven-row reaction at its end before the events there (N/m): the top of a saw-tooth.
    double force_before = 0;
    double support_before = 0; ///< the support reaction at the same point (N/m)
};

class IncrementalPath {
public:
    /// `sim` supplies the sample (reference geometry, prescribed flags, bonded flags).
    IncrementalPath(const Simulation& sim, IncrementalOptions opt);
    ~IncrementalPath();
    IncrementalPath(const IncrementalPath&) = delete;
    IncrementalPath& operator=(const IncrementalPath&) = delete;

    /// One segment: with a residual pending (after a break), its release at fixed load, else the
    /// loading up to the next event or to the load `u_limit` (m).
    PathSegment advance(double u_limit);
    /// True while a residual force waits to be released (the state is not in equilibrium).
    bool pending() const { return pending_; }

    double load() const { return U_; }                ///< driven-row displacement U (m)
    double force() const { return force_; }           ///< driven-row reaction (N/m)
    double support_force() const { return support_; } ///< support reaction (N/m)
    double work() const { return work_; }             ///< ∫ F dU of the driven row (J/m)
    /// Force per unit load at the start (all bonded): the elastic stiffness (N/m²).
    double initial_stiffness() const { return k0_; }
    /// True when every interface pair is unbonded and open.
    bool interface_open() const;

    const StaticModel& model() const { return model_; }
    /// The current point of the path: total displacement per DOF, its state (law stresses σ*, τ*
    /// per pair; transmitted stresses) and element tensors.
    const std::vector<double>& displacement() const { return u_; }
    const LinearState& state() const { return cur_; }
    const std::vector<Stress>& tensors() const { return tensors_; }

    /// True when face p was opened by the release of a fragment and has not separated since (it
    /// may then be pressed while open).
    bool released(std::size_t p) const { return released_[p] != 0; }
    /// True when global DOF g is locked (§3.3): its force is the lock's, not in equilibrium.
    bool dof_locked(int g) const { return locked(g); }

    struct Counters {
        long segments = 0, releases = 0; ///< segments, of them releases
        long linear_solves = 0;          ///< direction solves (each a GCR)
        long iterations = 0;             ///< GCR iterations (factor solves) in all
        long unconverged = 0;            ///< GCR that did not reach the tolerance
        long face_changes = 0;           ///< contact state changes at events and in rate rounds
        long rate_rounds = 0;            ///< rate-problem rounds beyond the first
        long rate_violations = 0;        ///< faces left inconsistent by the rate guard
        long fragments = 0; ///< fragments, or flap elements, whose sliding faces opened (§3.3)
        long mechanism_locks = 0; ///< rotations locked for a mechanism (gear chains; §3.3)
    };
    const Counters& counters() const { return counters_; }
    const SolverStats& solver_stats() const { return solver_.stats(); }

private:
    void refactorize();
    /// Face change with the factor's rank-one update; `unbond` breaks a bonded pair.
    void change_face(std::size_t p, Face f, bool unbond);
    /// The transmitted state, element tensors, internal forces and reactions of the current point.
    void refresh();
    /// x = A⁻¹ b on the free DOFs (GCR, right-preconditioned by the factor), from `guess`.
    void solve(const std::vector<double>& b, std::vector<double>& x,
               const std::vector<double>* guess = nullptr);
    /// A x on the free DOFs (the full operator with the rotation locks).
    void apply_free(const std::vector<double>& x, std::vector<double>& ax) const;
    /// Full-DOF displacement of a free solution plus `drive` × the unit driven displacement.
    std::vector<double> expand(const std::vector<double>& x, double drive) const;
    /// Driven and support reactions of internal forces f (per DOF), or of a state (N/m).
    void reactions(const std::vector<double>& f, double& driven, double& support) const;
    void reactions(const LinearState& s, double& driven, double& support) const;
    /// The right-hand side of the next direction (free DOFs): the residual f_int while one is
    /// pending, else the load −K u₁; zero on locked DOFs.
    std::vector<double> rhs() const;
    /// The free DOF k with the largest size |x_k| (rotations times `rotation_scale`); k = 0 and
    /// size 0 when x is empty or zero.
    struct Moved {
        std::size_t k = 0;
        double size = 0;
    };
    Moved most_moved(const std::vector<double>& x, double rotation_scale) const;
    /// The changes the rate `r` asks of the faces at the edge of their state (pair, face, slip
    /// sign); `release_only`: only opening and sliding.
    std::vector<std::tuple<std::size_t, Face, int>> rate_changes(const LinearState& r,
                                                                 bool release_only) const;
    /// Applies a contact change at the current point so that the transmitted stress is continuous.
    void set_contact(std::size_t p, Face f, int sign);
    /// Failure index of bonded pair p at the point of the segment `t` from the current one.
    double index_of(std::size_t p, const Stress& a, const Stress& b, double sigma,
                    double tau) const;
    double index_at(std::size_t p, const LinearState& r, const std::vector<Stress>& tr,
                    double t) const;
    bool breakable(std::size_t p) const;
    /// 2-norm of the internal forces on the free DOFs (locked rotations left out), N/m.
    double residual_norm() const;
    /// Fragments: elements joined by bonded or sticking faces (root per element); per root,
    /// anchored (a prescribed DOF) and held (a sliding face to another fragment).
    struct Fragments {
        std::vector<int> root;
        std::vector<std::uint8_t> anchored, held;
    };
    Fragments fragments() const;
    /// Zeroes a direction on the fragments that are neither anchored nor held.
    void clear_free_fragments(const Fragments& f, std::vector<double>& x) const;
    /// After a solve that failed or moved a DOF far (a mechanism) with direction x: if that DOF
    /// belongs to a fragment held only by sliding faces, opens them and returns true.
    bool release_fragment(const Fragments& f, const std::vector<double>& x);
    /// After such a solve, when no fragment can fall out, for the DOF it moved most: a rotation
    /// (a chain turning like gears) is locked for the rest of the run (returns 1); a translation
    /// (a flap hinged on one bond) has its element's sliding faces opened (returns 2); 0 when
    /// neither applies.
    int lock_mechanism(const std::vector<double>& x);

    IncrementalOptions opt_;
    StaticModel model_;
    FreeDofs free_;
    CholmodSolver solver_;
    double reg_ = 0;
    std::vector<std::uint8_t> interface_;
    std::vector<int> interface_list_; ///< the interface pairs, ascending
    std::vector<double> u1_;          ///< unit driven displacement (per DOF)
    std::vector<double> load_x_;      ///< the last loading direction (free DOFs), a warm start
    // The current point: total displacement, load, committed law stresses, friction offsets.
    std::vector<double> u_;
    double U_ = 0;
    std::vector<double> sig_, tau_; ///< law stresses σ*, τ* of every pair (Pa)
    std::vector<double> toff_;      ///< sticking contact: transmitted τ = τ* − toff (Pa)
    /// 1: debris, an element with no bonded face and a free rotation; 2: an element whose rotation
    /// drove a mechanism (lock_rotation), locked for the rest of the run. Rotations are locked (a
    /// rotational spring in M and in the operator, the moment left out of the right-hand sides):
    /// one sliding on all its faces, or a chain of them turning like gears, would otherwise be a
    /// mechanism (docs/quasi_static.md §3.3).
    std::vector<std::uint8_t> spin_;
    double spin_stiffness_ = 0;
    double bond_stiffness_ = 0; ///< S/C of a bond of material 0 (N/m per m)
    double R_ = 0;              ///< element radius (m)
    bool loose(std::size_t e) const;
    /// True when global DOF g is locked (a rotation of spin_).
    bool locked(int g) const;
    void add_locks(const std::vector<double>& x, std::vector<double>& ax) const;
    /// Cycle guard: contact changes per face since the path last moved on, and those faces.
    std::vector<std::uint8_t> flips_;
    /// Faces opened by a fragment's release: they do not close again before they separate
    /// (σ* ≥ 0).
    std::vector<std::uint8_t> released_;
    std::vector<std::size_t> flipped_;
    LinearState cur_;
    std::vector<Stress> tensors_;
    std::vector<double> fint_; ///< internal forces of the current point (per DOF)
    double force_ = 0, support_ = 0, work_ = 0, k0_ = 0;
    double stress_scale_ = 0; ///< max |σ*| + |τ*| at the current point (Pa), for tolerances
    double load_norm_ = 0;    ///< |(K u₁)_free| of the bonded sample, for the residual test
    bool pending_ = false;
    int changes_since_factor_ = 0;
    Counters counters_;
};

} // namespace mcafrac::qs

// The MCA law linearised at the reference configuration (docs/quasi_static.md §1–§2): the same
// evaluators as the explicit step (BondedLaw, the MS-PRED predictor in its total form, the face
// tensors and forces of step_ops.hpp), applied to the small displacement u = (u_x, u_y, θ) of
// every element, and the symmetric stiffness K = Hessian of the law's elastic energy
// (docs/model.md §8), written as a sum of rank-one terms:
//
//   K = Σ_p (S/C_p) [b_r,p b_r,pᵀ + stick_p · b_l,p b_l,pᵀ] + Σ_k κ'_k h_k h_kᵀ
//   Δr_p = b_r,p·u = n_p·(u_j − u_i),   Δl_p = b_l,p·u = t_p·(u_j − u_i) − q_i θ_i − q_j θ_j
//   h_k = Σ_{active faces p of k} b_r,p / C_p,   κ'_k = V λ_k (w/(2G_k))² / (1 + λ_k
//   f_free,k/(2G_k))
//
// with C_p = c_i + c_j. A sliding face keeps its normal spring in K; its Coulomb traction
// (μ·|σ| along the slip direction) is part of the operator `apply` only, and the solver
// iterates it (docs/quasi_static.md §3.2). The same rank-one vectors serve the assembly and the
// low-rank updates of the factorisation when a face changes state. No formula of the law is written
// here: stresses come from BondedLaw::evaluate and ops::predictor_*, forces from ops::face_force.
#pragma once

#include "core/criteria.hpp"
#include "core/simulation.hpp"
#include "core/step_ops.hpp"

#include <cstdint>
#include <vector>

namespace mcafrac::qs {

/// State of a face in the linear model. Bonded pairs are always `stick`.
enum class Face : std::uint8_t {
    open = 0, ///< no traction, does not count in the predictor
    slip = 1, ///< closed contact sliding: normal spring, Coulomb traction τ = s·μ·|σ| (s = ±1)
    stick = 2, ///< normal and tangential traction (bonded, or closed contact in stick)
};

/// One rank-one term c·v vᵀ of K: v as (global DOF 3e + component, value) entries.
struct RankOne {
    double coef = 0;
    int size = 0;
    int dof[14] = {};
    double val[14] = {};
    void add(int d, double v) {
        dof[size] = d;
        val[size] = v;
        ++size;
    }
};

/// The linear stress state for one displacement field.
struct LinearState {
    std::vector<double> vol;        ///< ϑ per element
    std::vector<double> a;          ///< λ ϑ per element (Pa)
    std::vector<double> sigma, tau; ///< law stresses per pair, as if the face were stick (Pa)
    std::vector<double> sigma_t;    ///< transmitted normal stress (0 when open) (Pa)
    std::vector<double> tau_t; ///< transmitted shear stress: τ (stick), s·μ·|σ| (slip), 0 (Pa)
    std::vector<double> dr, dl, theta; ///< work: linearised Δr, Δl per pair, Θ per element
};

/// A part of the lattice to which `evaluate`, `internal_forces`, `element_tensors` and `apply`
/// can be restricted: with `core` a set of elements, the forces and tensors of the core elements
/// are then exact for any u (make_region), at a cost proportional to the region.
struct Region {
    std::vector<int> core;      ///< elements whose forces and tensors are wanted
    std::vector<int> pairs;     ///< P1: pairs incident to a core element (stresses, forces)
    std::vector<int> elements;  ///< E1: endpoints of P1 (their mean stress is needed)
    std::vector<int> kin_pairs; ///< P2: pairs incident to an element of E1 (kinematics)
    std::vector<int> touched;   ///< endpoints of P2 (their Θ accumulators are reset)
};

class StaticModel {
public:
    /// Reads the lattice, the model constants, the prescribed flags and the bonded flags of
    /// `sim` (whose pairs must be at their reference geometry). Unbonded pairs start open.
    explicit StaticModel(const Simulation& sim);

    std::size_t elements() const { return n_; }
    std::size_t pairs() const { return m_; }
    std::size_t dofs() const { return 3 * n_; }

    /// Face states (per pair) and bonded flags; change them through set_face / set_bonded so that
    /// the occupancies stay consistent.
    Face face(std::size_t p) const { return face_[p]; }
    bool bonded(std::size_t p) const { return bonded_[p] != 0; }
    void set_face(std::size_t p, Face f);
    /// Direction s = ±1 of the friction traction of a sliding face.
    int slip_sign(std::size_t p) const { return slip_sign_[p]; }
    void set_slip_sign(std::size_t p, int s) { slip_sign_[p] = std::int8_t(s < 0 ? -1 : 1); }
    /// Coulomb traction τ = −s·μ·σ of sliding face p under the law normal stress σ (Pa).
    double slip_traction(std::size_t p, double sigma) const {
        return -slip_sign_[p] * model_.friction * sigma;
    }
    /// Breaks a bonded pair: unbonded, with the face `f`.
    void unbond(std::size_t p, Face f);

    /// Linearised kinematics of pair p for the displacement vector u (3 per element).
    void pair_motion(const std::vector<double>& u, std::size_t p, double& dr, double& dl) const;
    /// Stresses of the law for u (the explicit law's first increment from the zero state). With
    /// a region, only its entries are written (the state must have been sized by a full call),
    /// and those of its P1 pairs are exact.
    void evaluate(const std::vector<double>& u, LinearState& s, const Region* r = nullptr) const;
    /// Internal forces and torques of a state (explicit convention: F_i += F, F_j −= F). With a
    /// region, f must have 3 entries per element; only those of E1 are written, exact on the core.
    void internal_forces(const LinearState& s, std::vector<double>& f,
                         const Region* r = nullptr) const;
    /// The Coulomb part of apply: for each sliding face of `slip`, the K·u contributions
    /// (−internal forces) of its friction traction −s·μ·σ (σ from `s`, exact on those faces),
    /// passed as add(global DOF, value). apply = the symmetric K of pair_terms/element_terms +
    /// this.
    template <class Add>
    void add_friction(const LinearState& s, const std::vector<int>& slip, Add&& add) const;
    /// K·u (= −internal forces), matrix-free. With sliding faces this includes their Coulomb
    /// tractions, which the symmetric K of pair_terms/element_terms leaves out (friction is
    /// not associated: its operator is not symmetric). With a region (and a sized work state
    /// `s`), exact on the core DOFs.
    void apply(const std::vector<double>& u, std::vector<double>& ku) const;
    void apply(const std::vector<double>& u, std::vector<double>& ku, LinearState& s,
               const Region& r) const;
    /// Element tensors σ̄ (3D-completed) of a state; with a region, exact on the core (out must
    /// have one entry per element).
    void element_tensors(const LinearState& s, std::vector<Stress>& out,
                         const Region* r = nullptr) const;
    /// The region of the elements flagged in `core`.
    Region make_region(const std::vector<std::uint8_t>& core) const;
    /// Failure index of bonded pair p with the rule (pair tensor mean or face as configured).
    double failure_index(const LinearState& s, const std::vector<Stress>& tensors, std::size_t p,
                         const FractureRule& rule) const;

    /// The rank-one terms of pair p (normal, and tangential when stick; 0–2 terms).
    int pair_terms(std::size_t p, RankOne out[2]) const;
    /// The many-body term of element k (0 or 1 term).
    int element_terms(std::size_t k, RankOne out[1]) const;

    /// Incident pairs of element k.
    const int* incident_begin(std::size_t k) const { return adj_.data() + adj_ptr_[k]; }
    const int* incident_end(std::size_t k) const { return adj_.data() + adj_ptr_[k + 1]; }
    /// Elements coupled with element e in K (itself, neighbours, neighbours of neighbours),
    /// sorted.
    /// With `only`, just for the flagged elements (the others are left empty).
    std::vector<std::vector<int>> coupling(const std::vector<std::uint8_t>* only = nullptr) const;

    const Model& model() const { return model_; }
    int material(std::size_t e) const { return material_[e]; }
    int pair_i(std::size_t p) const { return i_[p]; }
    int pair_j(std::size_t p) const { return j_[p]; }
    double nx(std::size_t p) const { return nx_[p]; }
    double ny(std::size_t p) const { return ny_[p]; }
    /// Prescribed-DOF bits of element e (Dof).
    std::uint8_t prescribed(std::size_t e) const { return prescribed_[e]; }
    /// Occupancy o_k = Σ w over the faces of k that are not open.
    double occupancy(std::size_t k) const { return occ_[k]; }

private:
    Model model_;
    std::size_t n_ = 0, m_ = 0;
    std::vector<int> material_;
    std::vector<std::uint8_t> prescribed_;
    std::vector<int> i_, j_;
    std::vector<double> nx_, ny_, qi_, qj_;
    std::vector<PairConstants> k_;
    std::vector<std::uint8_t> bonded_;
    std::vector<Face> face_;
    std::vector<std::int8_t> slip_sign_;
    std::vector<double> occ_;
    std::vector<int> adj_ptr_, adj_;
};

template <class Add>
void StaticModel::add_friction(const LinearState& s, const std::vector<int>& slip,
                               Add&& add) const {
    for (const int p : slip) {
        const double tau = slip_traction(std::size_t(p), s.sigma[p]);
        const ops::FaceForce ff = ops::face_force(0.0, 0.0, tau, 0.0, nx_[p], ny_[p], model_.S);
        const int i = i_[p], j = j_[p];
        add(3 * i, -ff.fx);
        add(3 * i + 1, -ff.fy);
        add(3 * i + 2, -qi_[p] * ff.ft);
        add(3 * j, ff.fx);
        add(3 * j + 1, ff.fy);
        add(3 * j + 2, -qj_[p] * ff.ft);
    }
}

/// `factor` × S/C of a bond between two elements of material 0 (N/m per m): the stiffness scale
/// of the regularisation and of the locks.
inline double bond_stiffness(const Model& md, double factor = 1.0) {
    return factor * md.S * md.pair_constants(0, 0).inv_c;
}

/// The mechanism test of both static paths (docs/quasi_static.md §3.3, §3.4): a DOF moved more
/// than kMechanismReach times what its load can move in an elastic structure is held only by the
/// regularisation; the elements moving with it are those moved by more than kMechanismShare of
/// that DOF's motion.
inline constexpr double kMechanismReach = 1e3, kMechanismShare = 1e-3;
/// The motion of global DOF g with value x for that test: |x|, a rotation times `rotation_scale`
/// (R, to compare it with the translations in metres).
inline double dof_motion(double x, int g, double rotation_scale) {
    return (x < 0 ? -x : x) * (g % 3 == 2 ? rotation_scale : 1.0);
}

/// The pairs flagged in `flags`, ascending.
std::vector<int> flagged_pairs(const std::vector<std::uint8_t>& flags);
/// True when every pair of `interface_pairs` is unbonded and open (and there is one).
bool interface_open(const StaticModel& m, const std::vector<int>& interface_pairs);

/// Changes the face of pair p (breaking it with `unbond`) and returns the rank-one terms of K
/// that the change adds and removes (terms it leaves as they were are in neither list): the
/// low-rank update of a factorisation of K.
void change_face_terms(StaticModel& m, std::size_t p, Face f, bool unbond,
                       std::vector<RankOne>& added, std::vector<RankOne>& removed);

/// Copies a static state (displacement per DOF, state, element tensors, all times `lambda`) into
/// the stores of `sim`, for the output grids: positions, angles, face stresses (σ*, the law
/// stress, for open faces), bonded flags and element tensors; velocities zero.
void write_static_state(const StaticModel& m, const std::vector<double>& u, const LinearState& s,
                        const std::vector<Stress>& t, double lambda, Simulation& sim);

/// 1/(1 + λ f_free/(2G)) of an element with occupancy o: ops::predictor_element applied to Θ = 1.
double free_face_factor(double occupancy, const LawConstants& law);

} // namespace mcafrac::qs

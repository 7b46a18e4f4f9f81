// The reference path of one time step (shared note §12; ARCHITECTURE.md "One time step" and
// "Performance"). Each phase is one plain loop over elements or pairs that calls the evaluators
// of pair_law.hpp and step_ops.hpp, scattering pair terms into both elements. The fast path
// (fast_path.hpp) computes the same results bit for bit. All forces and stresses are per metre
// of thickness.
#pragma once

#include "core/criteria.hpp"
#include "core/geometry.hpp"
#include "core/model.hpp"
#include "core/store.hpp"

namespace mcafrac {

/// Phase 1/8 helper: half kick v += ½Δt F/m, ω += ½Δt M/J for all elements (prescribed DOFs are
/// overwritten afterwards by the boundary conditions). `mass_damping` (1/s) is a relaxation-only
/// absolute-velocity damping, 0 during loading (shared note §8).
void half_kick(ElementStore& el, double dt, double mass_damping);

/// Phase 1: drift x += Δt v, θ += Δt ω.
void drift(ElementStore& el, double dt);

/// Phase 2: pair kinematics (shared note §4): Δr, the rotation Δφ of the pair axis and the
/// objective tangential increment Δl = ½(r + r_new)Δφ − (q_i Δθ_i + q_j Δθ_j).
void pair_kinematics(const Box& box, const ElementStore& el, PairStore& pr);

/// Phase 3: mean-stress predictor MS-PRED (shared note §5.3): Δϑ_i from this step's Δr on the
/// active faces, the traction-free correction for missing/open faces, a_i = λ_eff Δϑ_i.
void mean_stress_predictor(const Model& model, ElementStore& el, const PairStore& pr);

/// Phase 4: pair stress update (§5.2), bonded/unbonded rule (§9), viscous parts (§6); commits
/// r, n, q_i and sets θ_old = θ.
void pair_update(const Model& model, double dt, ElementStore& el, PairStore& pr);

/// Phase 5: element average stress σ̄ (§5.4), elastic parts only, with σzz per plane condition.
void element_tensors(const Model& model, ElementStore& el, const PairStore& pr);

/// A bonded pair that reached its criterion in this step.
struct BreakEvent {
    int pair = 0;
    double index = 0; ///< failure index f ≥ 1
};

/// Phase 6: failure index of every bonded pair that may break (paper Eq. 5 and the other
/// criteria, on the elastic pair tensor ½(σ̄_i + σ̄_j) and the face stress σ_ij); appends the
/// pairs with f ≥ 1 to `out` in pair order. Does not switch them (see break_pairs).
void evaluate_criteria(const FractureRule& rule, const ElementStore& el, const PairStore& pr,
                       std::vector<BreakEvent>& out);

/// Switches the pairs of `events` to unbonded, keeping σ* = σ and τ* = τ (shared note §9).
void break_pairs(const std::vector<BreakEvent>& events, PairStore& pr);

/// Phase 7: forces and torques from the active faces (§6).
void pair_forces(const Model& model, ElementStore& el, const PairStore& pr);

} // namespace mcafrac

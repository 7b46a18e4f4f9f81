// Structure-of-arrays data of the elements and of the pairs (docs/model.md §3).
// Element and pair state live apart; the pair store owns the bonded flag and the accumulated
// face stresses. No physics here: the laws are in pair_law.hpp, the loops in phases.cpp.
#pragma once

#include <cstdint>
#include <vector>

namespace mcafrac {

/// Bit flags of prescribed degrees of freedom of an element.
enum Dof : std::uint8_t { dof_x = 1, dof_y = 2, dof_theta = 4 };

/// Per-element arrays, all of length n (SI units, per metre of thickness).
struct ElementStore {
    std::size_t n = 0;
    // Kinematic state.
    std::vector<double> x, y;         ///< centre (m)
    std::vector<double> vx, vy;       ///< velocity (m/s)
    std::vector<double> theta;        ///< rotation angle, counter-clockwise (rad)
    std::vector<double> theta_old;    ///< angle at the previous pair update (rad)
    std::vector<double> omega;        ///< angular velocity (rad/s)
    std::vector<double> x_ref, y_ref; ///< initial centre (m), for prescribed motion and output
    // Constants.
    std::vector<double> mass;             ///< m = ρV (kg/m)
    std::vector<double> inertia;          ///< J = m d²/8 (kg·m)
    std::vector<int> material;            ///< index into the material constants table
    std::vector<int> body;                ///< body index
    std::vector<std::uint8_t> prescribed; ///< Dof bits held by boundary conditions
    // Forces (recomputed every step).
    std::vector<double> fx, fy; ///< force (N/m)
    std::vector<double> torque; ///< torque (N·m/m)
    // Mean-stress predictor work arrays (shared note §5.3). dvol and a are not filled by the
    // fast path when Simulation::set_record_work(false), occupancy (and σ̄ below) not always
    // when Simulation::set_store_fields(false): Simulation::update_fields() brings it up to date.
    std::vector<double> dvol;      ///< Δϑ: in-plane volumetric strain increment of this step
    std::vector<double> occupancy; ///< o: Σ S R/V over active faces (2 when complete)
    std::vector<double> a;         ///< λ_eff Δϑ, the many-body stress increment (Pa)
    std::vector<double> vol;       ///< accumulated ϑ (for the elastic energy)
    // Element average stress (shared note §5.4), elastic part only (Pa).
    std::vector<double> sxx, syy, sxy, szz;

    void resize(std::size_t count);
};

/// Per-pair arrays, all of length m. A pair (i < j) is stored once and shared by both elements.
struct PairStore {
    std::size_t m = 0;
    std::vector<int> i, j;
    // Committed geometry (not written by the fast path when Simulation::set_store_fields(false):
    // Simulation::update_fields() brings it up to date).
    std::vector<double> r;      ///< centre distance (m)
    std::vector<double> nx, ny; ///< unit normal from i to j
    std::vector<double> qi;     ///< lever arm of i, q_i = R_i(1+ε_i) (m); q_j = r − q_i
    // Elastic face stresses (Pa, tension +). For unbonded pairs these hold the virtual state
    // σ*, τ*; the face is then active (in contact) only while σ* < 0.
    std::vector<double> sigma, tau;
    /// Viscous parts of this step (Pa), never accumulated; not filled by the fast path when
    /// Simulation::set_record_work(false).
    std::vector<double> sigma_v, tau_v;
    std::vector<std::uint8_t> bonded;    ///< 1 = cohesive bond, 0 = contact only
    std::vector<std::uint8_t> interface; ///< 1 when i and j belong to different bodies
    std::vector<double> eta; ///< pair viscosity ζ·η_crit (Pa·s); a constant (refresh_constants)
    // Tentative kinematics of the current step (work arrays; not filled by the fast path when
    // Simulation::set_record_work(false)).
    std::vector<double> dr, dl; ///< Δr, Δl (m)
    /// New distance (m) and normal: work arrays of the reference step path only (empty while
    /// Simulation runs the fast path, which commits r and n directly).
    std::vector<double> r_new;
    std::vector<double> nx_new, ny_new;

    void resize(std::size_t count);

    /// True when the face transmits traction: bonded, or unbonded and closed (σ* < 0).
    bool active(std::size_t p) const { return bonded[p] != 0 || sigma[p] < 0.0; }
};

} // namespace mcafrac

// The pair laws as small evaluators (docs/model.md §5, §9). Each is a pure function of the
// pair's kinematic increments and the two elements' constants; the loops that call them are
// written once, in phases.cpp.
//
// Design note (applies to every evaluator here): inputs are increments of one time step, stresses
// are specific forces on the contact face (Pa, tension +), c_k = R_k/(2G_k) is the face
// compliance of element k (m/Pa), and a_k = λ_eff,k Δϑ_k is element k's many-body stress
// increment from the mean-stress predictor (Pa).
#pragma once

#include <algorithm>
#include <cmath>

namespace mcafrac {

// The evaluators that the fast path calls in vector loops are always inlined (a call would
// leave the loop scalar; GCC's inlining limits are reached in the larger kernels). step_ops.hpp
// uses the same.
#if defined(__GNUC__)
#define MCAFRAC_KERNEL_INLINE [[gnu::always_inline]] inline
#else
#define MCAFRAC_KERNEL_INLINE inline
#endif

/// Face stress increment without many-body terms, Δσ⁰ = Δr/(c_i + c_j) (shared note §5.3),
/// with inv_c = 1/(c_i + c_j) (PairConstants::inv_c). Used by the mean-stress predictor.
MCAFRAC_KERNEL_INLINE double predictor_stress(double dr, double inv_c) {
    return dr * inv_c;
}
/// The same with the compliances: Δr·(1/(c_i + c_j)), bit-identical to the form above.
inline double predictor_stress(double dr, double ci, double cj) {
    return predictor_stress(dr, 1.0 / (ci + cj));
}

/// Bonded pair, many-body simply-deformable-element law (paper Eq. 4 potential part; shared
/// note §5.1–5.2): the two elements act as springs in series with equal face stress, each with
/// its own many-body term D_k Δσ_m,k = a_k.
struct BondedLaw {
    double d_sigma = 0; ///< Δσ, common normal stress increment (Pa)
    double d_tau = 0;   ///< Δτ, common shear stress increment (Pa)
    double d_qi = 0; ///< R_i Δε_i, increment of i's lever arm (m); j's follows from q_j = r − q_i

    /// Δσ = (Δr + c_i a_i + c_j a_j)/(c_i + c_j), Δτ = Δl/(c_i + c_j),
    /// R_i Δε_i = c_i (Δσ − a_i); the sum is fused, fma(c_j, a_j, fma(c_i, a_i, Δr)).
    /// `inv_c` = 1/(c_i + c_j), as in PairConstants.
    MCAFRAC_KERNEL_INLINE static BondedLaw evaluate(double dr, double dl, double ci, double cj,
                                                    double inv_c, double ai, double aj) {
        BondedLaw out;
        out.d_sigma = std::fma(cj, aj, std::fma(ci, ai, dr)) * inv_c;
        out.d_tau = dl * inv_c;
        out.d_qi = ci * (out.d_sigma - ai);
        return out;
    }
    /// The same, computing 1/(c_i + c_j) here.
    static BondedLaw evaluate(double dr, double dl, double ci, double cj, double ai, double aj) {
        return evaluate(dr, dl, ci, cj, 1.0 / (ci + cj), ai, aj);
    }
};

/// Unbonded pair (shared note §9): the same incremental law drives a virtual state σ*, τ*; the
/// faces transmit compression only, with Coulomb friction |τ| ≤ μ|σ|. Keeping σ* (not resetting
/// it) makes a crack close again exactly at its stress-free separation.
struct ContactLaw {
    /// Updates the virtual state in place. Returns true when the faces are in contact.
    static bool update(double& sigma_star, double& tau_star, double d_sigma, double d_tau,
                       double friction) {
        sigma_star += d_sigma;
        if (sigma_star >= 0.0) {
            tau_star = 0.0;
            return false;
        }
        const double cap = friction * -sigma_star;
        tau_star = std::clamp(tau_star + d_tau, -cap, cap);
        return true;
    }
};

} // namespace mcafrac

// Least-squares fits of the size study (issue 4; Dimaki et al. 2018, Eqs. 6, 7, 9, 12):
// power laws of strength vs element size (Table 1), the stress-profile exponent λ of Eq. 9
// (Fig. 5) and the deviations of strength from its mean (Fig. 6b).
//
// Both fits are ordinary least squares of a straight line v = b + m·u in log space; the
// statistics are those of the Gaussian linear model (residuals independent, equal variance in
// log space, i.e. multiplicative noise on the data):
//   Suu = Σ(u − ū)², m = Σ(u − ū)(v − v̄)/Suu, b = v̄ − m·ū,
//   σ̂² = Σ(v − b − m·u)²/(n − 2)               (residual variance, n − 2 degrees of freedom),
//   se(m) = σ̂/√Suu,   se(b) = σ̂·√(1/n + ū²/Suu).
// These are 1-sigma standard errors: m ± se(m) covers the true slope with the probability
// P(|t_{n−2}| < 1) of Student's t with n − 2 degrees of freedom (0.61 for n = 5, 0.68 as
// n → ∞), so quote intervals with the t quantile for small n. With n = 2 the line passes
// through both points, σ̂ is 0/0 and the standard errors are undefined: they are returned as
// NaN (the fitted values themselves are exact). All functions are pure and thread-safe.
#pragma once

#include <vector>

namespace mcafrac::fit {

/// Result of fit_power_law: y = prefactor·(d/d0)^exponent.
struct PowerLaw {
    double prefactor;            ///< y0 = y at d = d0 (units of y, e.g. Pa for σ_t0, τ0)
    double exponent;             ///< s (Eq. 6) or q (Eq. 7), dimensionless
    double exponent_stderr;      ///< 1-sigma standard error of the exponent; NaN when points = 2
    double prefactor_stderr_log; ///< 1-sigma standard error of ln y0 (relative error of y0);
                                 ///< NaN when points = 2
    int points;                  ///< n, number of (d, y) pairs used
    double r2; ///< coefficient of determination of the log–log fit, 1 − SS_res/SS_tot
               ///< (1 when every ln y is equal, the fit then being exact)
};

/// Power law of the paper's Eqs. 6 and 7, σ = σ0·(d/d0)^s: least squares of
///   ln y = ln y0 + s·ln(d/d0)
/// over all pairs (d[i], y[i]). d and d0 in m (any common length unit), y in any unit (Pa for
/// strengths). d0 only sets where the prefactor is quoted; s and its error do not depend on it,
/// and ln y0 is best determined (smallest se) when d0 is the geometric mean of d.
/// Throws std::invalid_argument when d and y differ in length, n < 2, any d, y or d0 is not
/// positive and finite, or all d are equal (the slope is then undetermined).
PowerLaw fit_power_law(const std::vector<double>& d, const std::vector<double>& y, double d0);

/// Result of fit_punch_profile: p(x) = amplitude·(a² − x²)^(−lambda).
struct ProfileFit {
    double lambda;        ///< λ of Eq. 9, dimensionless (paper: ≈ 0.39 for von Mises, e = 1)
    double lambda_stderr; ///< 1-sigma standard error of λ; NaN with 2 distinct |x| values
    double amplitude;     ///< C = F·M(λ, a) of Eq. 9, in (units of p)·m^(2λ), e.g. Pa·m^(2λ)
    int points;           ///< number of profile points inside the fitting window
    double rms_rel;       ///< √(mean((p_fit/p − 1)²)) over those points, dimensionless
};

/// Fit of the paper's Eq. 9, p(x) = C·(a² − x²)^(−λ), to a stress profile under the punch:
/// x (m) is measured from the punch centre, p (e.g. von Mises in Pa) > 0, a (m) is the punch
/// half-width. Only the points with |x| < x_max_fraction·a enter the fit; this excludes the
/// elements at the punch edge, where the discrete stress is finite and Eq. 9 is singular.
/// Since ln p = ln C − λ·ln(a² − x²) is linear in ln(a² − x²), the fit is a linear least
/// squares in log space (statistics as in the file comment, n − 2 degrees of freedom).
///
/// Normalisation: λ does not depend on a constant factor of p, so fitting p or the normalised
/// profile of Fig. 5, p(x)/p(0), gives the same λ and stderr; only C scales. In normalised form
///   p(x)/p(0) = (1 − x²/a²)^(−λ),  with the fitted centre value p(0) = C·a^(−2λ).
///
/// Throws std::invalid_argument when x and p differ in length, a is not positive and finite,
/// x_max_fraction is not in (0, 1], a point in the window has p ≤ 0 or a non-finite value, or
/// the window holds fewer than 2 distinct values of |x|.
ProfileFit fit_punch_profile(const std::vector<double>& x, const std::vector<double>& p, double a,
                             double x_max_fraction = 0.95);

/// Relative deviations from the sample mean, (y[i] − ȳ)/ȳ, dimensionless (Fig. 6b plots them
/// in %). They sum to zero (up to rounding). Throws std::invalid_argument for an empty input,
/// a non-finite value, or a zero mean.
std::vector<double> deviations_from_mean(const std::vector<double>& y);

} // namespace mcafrac::fit

// Tests of the study fits (src/study/fit.hpp; paper Eqs. 6, 7, 9, 12): exact recovery of
// synthetic power laws and Eq. 9 profiles, a hand-computed least-squares example, coverage of
// the standard errors on noisy data, error cases and the deviations of Fig. 6b.
//
// Coverage tests. With multiplicative Gaussian noise, y = y0 (d/d0)^s · exp(σ z), the log-space
// fit is exactly the Gaussian linear model, so (ŝ − s)/se(ŝ) follows Student's t with ν = n − 2
// degrees of freedom and the 1-sigma interval ŝ ± se covers s with probability
// p = P(|t_ν| < 1) (0.626 for ν = 4, 0.676 for ν = 38, 0.683 only as ν → ∞); likewise
// P(|t_ν| < 2) for 2-sigma (0.884, 0.947, 0.954). The tests compare the observed fraction over
// N independent trials with this exact p. The count is Binomial(N, p), standard deviation
// √(p(1 − p)/N) in the fraction; the tolerance is 3 of these (N p (1 − p) ≈ 900 ≫ 10, so the
// normal approximation holds and a correct stderr fails with probability 0.27 % per check for
// a random seed; the seed is fixed, so the test is deterministic). N = 4000 gives a tolerance
// of ±2.2 % at p ≈ 0.65: small enough that a stderr wrong by 10 % is detected (checked below
// as the power of the test), which the ±7 % of N = 400 would not be.
#include "study/fit.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <numeric>
#include <random>
#include <stdexcept>
#include <vector>

namespace mcafrac::fit {
namespace {

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// P(|T| < t) for Student's t with integer ν ≥ 1 degrees of freedom (closed form,
/// Abramowitz & Stegun 26.7.3–4): θ = atan(t/√ν),
///   ν odd:  (2/π)[θ + sinθ cosθ (1 + (2/3)cos²θ + … + (2·4…(ν−3))/(3·5…(ν−2)) cos^(ν−3)θ)],
///   ν even: sinθ [1 + (1/2)cos²θ + … + (1·3…(ν−3))/(2·4…(ν−2)) cos^(ν−2)θ].
double student_t_central(double t, int nu) {
    const double th = std::atan(t / std::sqrt(static_cast<double>(nu)));
    const double s = std::sin(th), c = std::cos(th), c2 = c * c;
    if (nu % 2 == 1) {
        if (nu == 1)
            return 2.0 * th / std::numbers::pi;
        double term = 1.0, sum = 1.0;
        for (int k = 2; k <= nu - 3; k += 2) {
            term *= c2 * k / (k + 1.0);
            sum += term;
        }
        return 2.0 / std::numbers::pi * (th + s * c * sum);
    }
    double term = 1.0, sum = 1.0;
    for (int k = 1; k <= nu - 3; k += 2) {
        term *= c2 * k / (k + 1.0);
        sum += term;
    }
    return s * sum;
}

/// Standard normal deviates from mt19937_64 (whose output the standard fixes) by Box–Muller,
/// so the noisy tests draw the same numbers with every standard library.
class Normal {
public:
    explicit Normal(std::uint64_t seed) : gen_(seed) {}
    double operator()() {
        const double u1 = uniform(), u2 = uniform();
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
    }

private:
    double uniform() { return (static_cast<double>(gen_() >> 11) + 0.5) * 0x1p-53; } // (0, 1)
    std::mt19937_64 gen_;
};

std::vector<double> power_law(const std::vector<double>& d, double y0, double s, double d0) {
    std::vector<double> y;
    for (const double di : d)
        y.push_back(y0 * std::pow(di / d0, s));
    return y;
}

/// Surface element centres of a row with sites at x = ±(k + 1/2)·d, |x| < x_end (m).
std::vector<double> row_sites(double d, double x_end) {
    std::vector<double> x;
    for (double xi = -x_end + 0.5 * d; xi < x_end; xi += d)
        x.push_back(xi);
    return x;
}

/// Eq. 9: p = C (a² − x²)^(−λ).
std::vector<double> eq9(const std::vector<double>& x, double c, double a, double lambda) {
    std::vector<double> p;
    for (const double xi : x)
        p.push_back(c * std::pow(a * a - xi * xi, -lambda));
    return p;
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kY0 = 200e6; // Pa, the paper's Y_Mises
constexpr double kA = 0.01;   // m, punch half-width a0

// ---------------------------------------------------------------------------------------------
// The t-distribution helper itself (hand values)
// ---------------------------------------------------------------------------------------------

TEST(StudentT, HandValues) {
    EXPECT_NEAR(student_t_central(1.0, 1), 0.5, 1e-15);                  // (2/π)·π/4
    EXPECT_NEAR(student_t_central(1.0, 2), 1.0 / std::sqrt(3.0), 1e-15); // t/√(2 + t²)
    // ν = 3: θ = π/6 → (2/π)(π/6 + ½·√3/2).
    EXPECT_NEAR(student_t_central(1.0, 3),
                2.0 / std::numbers::pi * (std::numbers::pi / 6 + std::sqrt(3.0) / 4), 1e-15);
    // ν = 4, t = 2: θ = π/4 → sinθ(1 + ½cos²θ) = (√2/2)(5/4).
    EXPECT_NEAR(student_t_central(2.0, 4), 5.0 * std::sqrt(2.0) / 8.0, 1e-15);
    // Large ν: P(|t_ν| < t) = erf(t/√2) − 2φ(t)(t³ + t)/(4ν) + O(1/ν²), φ the normal density.
    for (const int nu : {2000, 2001}) {
        for (const double t : {1.0, 2.0}) {
            const double phi = std::exp(-0.5 * t * t) / std::sqrt(2.0 * std::numbers::pi);
            const double approx = std::erf(t / std::sqrt(2.0)) - phi * (t * t * t + t) / (2.0 * nu);
            EXPECT_NEAR(student_t_central(t, nu), approx, 1e-6) << "nu = " << nu << ", t = " << t;
        }
    }
}

// ---------------------------------------------------------------------------------------------
// fit_power_law: exact recovery
// ---------------------------------------------------------------------------------------------

struct ExactCase {
    double s;
    std::vector<double> d;
    double d0;
};

TEST(FitPowerLaw, ExactRecovery) {
    const std::vector<ExactCase> cases = {
        {0.4, {0.25e-3, 0.5e-3, 1e-3, 2e-3}, 1e-3}, // the paper's e = 1 (Eq. 8)
        {0.4, {0.25e-3, 0.35e-3, 0.5e-3, 0.7e-3, 1e-3, 1.4e-3, 2e-3}, 0.6e-3},
        {0.3, {0.5e-3, 1e-3, 4e-3}, 1e-3},             // Table 1, e = 0.2
        {0.3, {1e-3, 1.5e-3, 4e-3, 7e-3, 1e-2}, 5e-3}, // unevenly spaced
        {-0.2, {0.25e-3, 2e-3, 0.5e-3, 1e-3}, 1e-3},   // decreasing law, unsorted
        {-0.2, {1e-4, 1e-3, 1e-2, 1e-1}, 3e-2},        // three decades
    };
    for (const auto& c : cases) {
        const auto y = power_law(c.d, kY0, c.s, c.d0);
        const PowerLaw f = fit_power_law(c.d, y, c.d0);
        SCOPED_TRACE(testing::Message() << "s = " << c.s << ", n = " << c.d.size());
        EXPECT_NEAR(f.exponent, c.s, 1e-12);
        EXPECT_NEAR(f.prefactor / kY0, 1.0, 1e-12);
        EXPECT_NEAR(f.exponent_stderr, 0.0, 1e-12);
        EXPECT_NEAR(f.prefactor_stderr_log, 0.0, 1e-12);
        EXPECT_EQ(f.points, static_cast<int>(c.d.size()));
        EXPECT_NEAR(f.r2, 1.0, 1e-12);
    }
}

TEST(FitPowerLaw, TwoPointsExactWithUndefinedStderr) {
    // n = 2: the line passes through both points; n − 2 = 0 dof, so the stderr is NaN.
    const std::vector<double> d = {0.5e-3, 2e-3};
    const PowerLaw f = fit_power_law(d, power_law(d, kY0, 0.4, 1e-3), 1e-3);
    EXPECT_NEAR(f.exponent, 0.4, 1e-13);
    EXPECT_NEAR(f.prefactor / kY0, 1.0, 1e-13);
    EXPECT_TRUE(std::isnan(f.exponent_stderr));
    EXPECT_TRUE(std::isnan(f.prefactor_stderr_log));
    EXPECT_EQ(f.points, 2);
}

TEST(FitPowerLaw, ReferenceSizeMovesOnlyThePrefactor) {
    const std::vector<double> d = {0.25e-3, 0.5e-3, 1e-3, 2e-3};
    const std::vector<double> y = {1.0e8, 1.4e8, 1.8e8, 2.7e8}; // not an exact power law
    const PowerLaw f1 = fit_power_law(d, y, 1e-3);
    const PowerLaw f2 = fit_power_law(d, y, 2e-3);
    EXPECT_NEAR(f1.exponent, f2.exponent, 1e-13);
    EXPECT_NEAR(f1.exponent_stderr, f2.exponent_stderr, 1e-13);
    EXPECT_NEAR(f1.r2, f2.r2, 1e-13);
    // y0(d0') = y0(d0)·(d0'/d0)^s.
    EXPECT_NEAR(f2.prefactor / (f1.prefactor * std::pow(2.0, f1.exponent)), 1.0, 1e-13);
}

TEST(FitPowerLaw, HandComputedStatistics) {
    // u = ln(d/d0) = 0, 1, 2 and v = ln y = 0, 1, 3: ū = 1, v̄ = 4/3, Suu = 2, Suv = 3 →
    // slope 3/2, intercept −1/6; residuals 1/6, −1/3, 1/6 → SS_res = 1/6, σ̂² = 1/6 (1 dof);
    // se(slope) = √(σ̂²/Suu) = √(1/12); se(intercept) = √(σ̂²(1/3 + 1/2)) = √(5/36);
    // SS_tot = 14/3 → r² = 1 − (1/6)/(14/3) = 27/28.
    const double d0 = 1e-3;
    const std::vector<double> d = {d0, d0 * std::exp(1.0), d0 * std::exp(2.0)};
    const std::vector<double> y = {1.0, std::exp(1.0), std::exp(3.0)};
    const PowerLaw f = fit_power_law(d, y, d0);
    EXPECT_NEAR(f.exponent, 1.5, 1e-14);
    EXPECT_NEAR(std::log(f.prefactor), -1.0 / 6.0, 1e-14);
    EXPECT_NEAR(f.exponent_stderr, std::sqrt(1.0 / 12.0), 1e-14);
    EXPECT_NEAR(f.prefactor_stderr_log, std::sqrt(5.0 / 36.0), 1e-14);
    EXPECT_NEAR(f.r2, 27.0 / 28.0, 1e-14);
    EXPECT_EQ(f.points, 3);
}

TEST(FitPowerLaw, ConstantDataGivesZeroExponent) {
    const std::vector<double> d = {0.5e-3, 1e-3, 2e-3};
    const PowerLaw f = fit_power_law(d, {kY0, kY0, kY0}, 1e-3);
    EXPECT_NEAR(f.exponent, 0.0, 1e-14);
    EXPECT_NEAR(f.prefactor / kY0, 1.0, 1e-14);
    EXPECT_DOUBLE_EQ(f.r2, 1.0);
}

// ---------------------------------------------------------------------------------------------
// fit_power_law: coverage of the standard errors on noisy data
// ---------------------------------------------------------------------------------------------

struct Coverage {
    double one_sigma, two_sigma;   ///< observed fractions covered by ŝ ± se, ŝ ± 2se
    double scaled_down, scaled_up; ///< fractions covered by ŝ ± 0.9se and ŝ ± 1.1se
    double prefactor_one_sigma;    ///< fraction with |ln ŷ0 − ln y0| < se(ln y0)
};

Coverage power_law_coverage(const std::vector<double>& d, double s, double sigma, int trials,
                            std::uint64_t seed) {
    Normal z(seed);
    const double d0 = 1e-3;
    int c1 = 0, c2 = 0, c09 = 0, c11 = 0, cp = 0;
    for (int t = 0; t < trials; ++t) {
        auto y = power_law(d, kY0, s, d0);
        for (auto& yi : y)
            yi *= std::exp(sigma * z());
        const PowerLaw f = fit_power_law(d, y, d0);
        const double err = std::abs(f.exponent - s);
        c1 += err < f.exponent_stderr;
        c2 += err < 2 * f.exponent_stderr;
        c09 += err < 0.9 * f.exponent_stderr;
        c11 += err < 1.1 * f.exponent_stderr;
        cp += std::abs(std::log(f.prefactor / kY0)) < f.prefactor_stderr_log;
    }
    const double n = trials;
    return {c1 / n, c2 / n, c09 / n, c11 / n, cp / n};
}

/// 3-sigma binomial tolerance on an observed fraction with expectation p over n trials.
double binomial_tol(double p, int n) {
    return 3.0 * std::sqrt(p * (1.0 - p) / n);
}

void check_coverage(const std::vector<double>& d, double s, double sigma, std::uint64_t seed) {
    constexpr int kTrials = 4000;
    const int nu = static_cast<int>(d.size()) - 2;
    const Coverage c = power_law_coverage(d, s, sigma, kTrials, seed);
    const double p1 = student_t_central(1.0, nu), p2 = student_t_central(2.0, nu);
    SCOPED_TRACE(testing::Message()
                 << "n = " << d.size() << ", s = " << s << ", p1 = " << p1 << ", p2 = " << p2);
    EXPECT_NEAR(c.one_sigma, p1, binomial_tol(p1, kTrials));
    EXPECT_NEAR(c.two_sigma, p2, binomial_tol(p2, kTrials));
    EXPECT_NEAR(c.prefactor_one_sigma, p1, binomial_tol(p1, kTrials));
    // Power of the test: a stderr 10 % too small or too large would be detected.
    EXPECT_GT(std::abs(c.scaled_down - p1), binomial_tol(p1, kTrials));
    EXPECT_GT(std::abs(c.scaled_up - p1), binomial_tol(p1, kTrials));
}

TEST(FitPowerLaw, StderrCoversTruthStudySizedSeries) {
    // Six sizes over a factor 16 (0.25–4 mm, like the study), 5 % scatter: ν = 4.
    const std::vector<double> d = {0.25e-3, 0.5e-3, 1e-3, 1.5e-3, 2e-3, 4e-3};
    check_coverage(d, 0.4, 0.05, 20180205);
    check_coverage(d, -0.2, 0.02, 7);
}

TEST(FitPowerLaw, StderrCoversTruthLargeSeriesNearNormal) {
    // 40 sizes: ν = 38, where 1-sigma covers ≈ 68 % and 2-sigma ≈ 95 % as for the normal.
    std::vector<double> d;
    for (int i = 0; i < 40; ++i)
        d.push_back(0.25e-3 * std::pow(16.0, i / 39.0));
    check_coverage(d, 0.3, 0.1, 42);
    const int kTrials = 4000;
    const double p1 = student_t_central(1.0, 38);
    EXPECT_NEAR(p1, std::erf(1.0 / std::sqrt(2.0)), binomial_tol(p1, kTrials));
}

// ---------------------------------------------------------------------------------------------
// fit_punch_profile (Eq. 9)
// ---------------------------------------------------------------------------------------------

TEST(FitPunchProfile, ExactRecovery) {
    // λ = 0.39: the paper's von Mises fit (Fig. 5); λ = 0.226: Rao's Eq. 11 root for e = 1.
    for (const double lambda : {0.39, 0.226}) {
        for (const double d : {1e-3, 0.5e-3, 0.25e-3}) {
            const double c = 1e6;
            // Surface row over |x| < 1.5a: points beyond the punch (|x| ≥ a) carry nonsense
            // values (negative, zero) and must be ignored, like the edge elements.
            auto x = row_sites(d, 1.5 * kA);
            auto p = eq9(x, c, kA, lambda);
            int inside = 0;
            for (std::size_t i = 0; i < x.size(); ++i) {
                if (std::abs(x[i]) >= kA)
                    p[i] = -1.0;
                else if (std::abs(x[i]) >= 0.95 * kA)
                    p[i] *= 0.3; // finite edge element, far off the singular law
                else
                    ++inside;
            }
            const ProfileFit f = fit_punch_profile(x, p, kA);
            SCOPED_TRACE(testing::Message() << "lambda = " << lambda << ", d = " << d);
            EXPECT_NEAR(f.lambda, lambda, 1e-11);
            EXPECT_NEAR(f.amplitude / c, 1.0, 1e-10);
            EXPECT_NEAR(f.lambda_stderr, 0.0, 1e-11);
            EXPECT_NEAR(f.rms_rel, 0.0, 1e-12);
            EXPECT_EQ(f.points, inside);
        }
    }
}

TEST(FitPunchProfile, NormalisationChangesOnlyTheAmplitude) {
    // Fig. 5 plots p(x)/p(0) = (1 − x²/a²)^(−λ); λ and its error are the same as for p.
    const double lambda = 0.39, c = 3.0e5;
    const auto x = row_sites(0.5e-3, kA);
    auto p = eq9(x, c, kA, lambda);
    Normal z(5);
    for (auto& pi : p)
        pi *= std::exp(0.02 * z());
    const double p0 = c * std::pow(kA, -2 * lambda);
    std::vector<double> pn;
    for (const double pi : p)
        pn.push_back(pi / p0);
    const ProfileFit f = fit_punch_profile(x, p, kA);
    const ProfileFit g = fit_punch_profile(x, pn, kA);
    EXPECT_NEAR(f.lambda, g.lambda, 1e-12);
    EXPECT_NEAR(f.lambda_stderr, g.lambda_stderr, 1e-12);
    EXPECT_NEAR(f.rms_rel, g.rms_rel, 1e-12);
    EXPECT_NEAR(g.amplitude * p0 / f.amplitude, 1.0, 1e-12);
    // The normalised fit's centre value C·a^(−2λ) is ≈ 1.
    EXPECT_NEAR(g.amplitude * std::pow(kA, -2 * g.lambda), 1.0, 0.05);
}

TEST(FitPunchProfile, NoisyDataWithinStderr) {
    constexpr int kTrials = 4000;
    const double sigma = 0.03;
    for (const double lambda : {0.39, 0.226}) {
        const auto x = row_sites(0.5e-3, kA);
        Normal z(lambda == 0.39 ? 11 : 12);
        int c1 = 0, c2 = 0, n = 0;
        for (int t = 0; t < kTrials; ++t) {
            auto p = eq9(x, 1e6, kA, lambda);
            for (auto& pi : p)
                pi *= std::exp(sigma * z());
            const ProfileFit f = fit_punch_profile(x, p, kA);
            const double err = std::abs(f.lambda - lambda);
            c1 += err < f.lambda_stderr;
            c2 += err < 2 * f.lambda_stderr;
            n = f.points;
            if (t == 0) {
                // A single noisy profile: λ within 3 stderr, rms error near the noise level.
                EXPECT_LT(err, 3 * f.lambda_stderr);
                EXPECT_GT(f.lambda_stderr, 0.0);
                EXPECT_NEAR(f.rms_rel, sigma, 0.5 * sigma);
            }
        }
        // Points at ±x share a = ln(a² − x²): the regression has n points, n − 2 dof.
        const double p1 = student_t_central(1.0, n - 2), p2 = student_t_central(2.0, n - 2);
        SCOPED_TRACE(testing::Message() << "lambda = " << lambda << ", points = " << n);
        EXPECT_NEAR(c1 / double(kTrials), p1, binomial_tol(p1, kTrials));
        EXPECT_NEAR(c2 / double(kTrials), p2, binomial_tol(p2, kTrials));
    }
}

TEST(FitPunchProfile, WindowFraction) {
    const auto x = row_sites(1e-3, kA); // ±0.5, ±1.5, …, ±9.5 mm
    const auto p = eq9(x, 1.0, kA, 0.39);
    EXPECT_EQ(fit_punch_profile(x, p, kA).points, 18);      // |x| < 9.5 mm excludes ±9.5
    EXPECT_EQ(fit_punch_profile(x, p, kA, 1.0).points, 20); // whole punch
    EXPECT_EQ(fit_punch_profile(x, p, kA, 0.5).points, 10); // |x| < 5 mm
}

// ---------------------------------------------------------------------------------------------
// deviations_from_mean (Fig. 6b)
// ---------------------------------------------------------------------------------------------

TEST(DeviationsFromMean, HandValuesAndZeroSum) {
    const auto dev = deviations_from_mean({1.0, 2.0, 3.0});
    ASSERT_EQ(dev.size(), 3u);
    EXPECT_DOUBLE_EQ(dev[0], -0.5);
    EXPECT_DOUBLE_EQ(dev[1], 0.0);
    EXPECT_DOUBLE_EQ(dev[2], 0.5);

    const std::vector<double> y = {101.3e6, 99.2e6, 100.7e6, 98.9e6, 100.1e6};
    const auto d = deviations_from_mean(y);
    EXPECT_NEAR(std::accumulate(d.begin(), d.end(), 0.0), 0.0, 1e-15);
    const double mean = std::accumulate(y.begin(), y.end(), 0.0) / 5.0;
    for (std::size_t i = 0; i < y.size(); ++i)
        EXPECT_NEAR(d[i], y[i] / mean - 1.0, 1e-15);
    EXPECT_EQ(deviations_from_mean({5.0}), std::vector<double>{0.0});
}

// ---------------------------------------------------------------------------------------------
// Error cases
// ---------------------------------------------------------------------------------------------

TEST(FitErrors, PowerLaw) {
    const std::vector<double> d = {1e-3, 2e-3, 4e-3};
    const std::vector<double> y = {1e8, 1.3e8, 1.7e8};
    EXPECT_THROW(fit_power_law({}, {}, 1e-3), std::invalid_argument);
    EXPECT_THROW(fit_power_law({1e-3}, {1e8}, 1e-3), std::invalid_argument);
    EXPECT_THROW(fit_power_law(d, {1e8, 1.3e8}, 1e-3), std::invalid_argument);
    EXPECT_THROW(fit_power_law({1e-3, 0.0, 4e-3}, y, 1e-3), std::invalid_argument);
    EXPECT_THROW(fit_power_law({1e-3, -2e-3, 4e-3}, y, 1e-3), std::invalid_argument);
    EXPECT_THROW(fit_power_law(d, {1e8, 0.0, 1.7e8}, 1e-3), std::invalid_argument);
    EXPECT_THROW(fit_power_law(d, {1e8, -1.3e8, 1.7e8}, 1e-3), std::invalid_argument);
    EXPECT_THROW(fit_power_law(d, {1e8, kNaN, 1.7e8}, 1e-3), std::invalid_argument);
    EXPECT_THROW(fit_power_law({1e-3, kInf, 4e-3}, y, 1e-3), std::invalid_argument);
    EXPECT_THROW(fit_power_law(d, y, 0.0), std::invalid_argument);
    EXPECT_THROW(fit_power_law(d, y, -1e-3), std::invalid_argument);
    EXPECT_THROW(fit_power_law(d, y, kNaN), std::invalid_argument);
    EXPECT_THROW(fit_power_law({2e-3, 2e-3, 2e-3}, y, 1e-3), std::invalid_argument);
}

TEST(FitErrors, Profile) {
    const auto x = row_sites(1e-3, kA);
    const auto p = eq9(x, 1.0, kA, 0.39);
    EXPECT_THROW(fit_punch_profile(x, {1.0, 2.0}, kA), std::invalid_argument);
    EXPECT_THROW(fit_punch_profile(x, p, 0.0), std::invalid_argument);
    EXPECT_THROW(fit_punch_profile(x, p, -kA), std::invalid_argument);
    EXPECT_THROW(fit_punch_profile(x, p, kNaN), std::invalid_argument);
    EXPECT_THROW(fit_punch_profile(x, p, kA, 0.0), std::invalid_argument);
    EXPECT_THROW(fit_punch_profile(x, p, kA, 1.01), std::invalid_argument);
    EXPECT_THROW(fit_punch_profile(x, p, kA, kNaN), std::invalid_argument);
    auto bad = p;
    bad[x.size() / 2] = 0.0; // a centre point
    EXPECT_THROW(fit_punch_profile(x, bad, kA), std::invalid_argument);
    bad[x.size() / 2] = kNaN;
    EXPECT_THROW(fit_punch_profile(x, bad, kA), std::invalid_argument);
    auto badx = x;
    badx[0] = kNaN;
    EXPECT_THROW(fit_punch_profile(badx, p, kA), std::invalid_argument);
    // Fewer than 2 points in the window, or only one distinct |x| (a symmetric pair).
    EXPECT_THROW(fit_punch_profile({0.0099, 0.02}, {1.0, 1.0}, kA), std::invalid_argument);
    EXPECT_THROW(fit_punch_profile({-0.003, 0.003}, {1.0, 1.1}, kA), std::invalid_argument);
    EXPECT_THROW(fit_punch_profile({}, {}, kA), std::invalid_argument);
}

TEST(FitErrors, Deviations) {
    EXPECT_THROW(deviations_from_mean({}), std::invalid_argument);
    EXPECT_THROW(deviations_from_mean({1.0, -1.0}), std::invalid_argument);
    EXPECT_THROW(deviations_from_mean({1.0, kNaN}), std::invalid_argument);
    EXPECT_THROW(deviations_from_mean({1.0, kInf}), std::invalid_argument);
}

} // namespace
} // namespace mcafrac::fit

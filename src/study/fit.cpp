// Least-squares fits of the size study (see fit.hpp for the equations and conventions).
#include "study/fit.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>

namespace mcafrac::fit {
namespace {

/// Straight line v = intercept + slope·u by ordinary least squares, with 1-sigma errors.
struct Line {
    double intercept;
    double slope;
    double intercept_stderr; ///< NaN when n = 2
    double slope_stderr;     ///< NaN when n = 2
    double r2;
    double ss_res;
};

/// Two-pass (centred) sums for accuracy. Callers guarantee u.size() == v.size() >= 2, finite.
Line fit_line(const std::vector<double>& u, const std::vector<double>& v, const char* who) {
    const std::size_t n = u.size();
    double ub = 0, vb = 0;
    for (std::size_t i = 0; i < n; ++i) {
        ub += u[i];
        vb += v[i];
    }
    ub /= static_cast<double>(n);
    vb /= static_cast<double>(n);
    double suu = 0, suv = 0, svv = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const double du = u[i] - ub, dv = v[i] - vb;
        suu += du * du;
        suv += du * dv;
        svv += dv * dv;
    }
    // Relative test: the abscissae must spread beyond rounding of their own magnitude.
    double umax = 0;
    for (const double ui : u)
        umax = std::max(umax, std::abs(ui));
    if (!(suu > static_cast<double>(n) * 1e-24 * std::max(1.0, umax * umax)))
        throw std::invalid_argument(std::string(who) +
                                    ": all abscissae are equal, the exponent is undetermined");
    Line l{};
    l.slope = suv / suu;
    l.intercept = vb - l.slope * ub;
    double ss_res = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const double r = v[i] - l.intercept - l.slope * u[i];
        ss_res += r * r;
    }
    l.ss_res = ss_res;
    l.r2 = svv > 0 ? 1.0 - ss_res / svv : 1.0;
    if (n > 2) {
        const double var = ss_res / static_cast<double>(n - 2);
        l.slope_stderr = std::sqrt(var / suu);
        l.intercept_stderr = std::sqrt(var * (1.0 / static_cast<double>(n) + ub * ub / suu));
    } else {
        l.slope_stderr = std::numeric_limits<double>::quiet_NaN();
        l.intercept_stderr = std::numeric_limits<double>::quiet_NaN();
    }
    return l;
}

bool positive_finite(double v) {
    return std::isfinite(v) && v > 0;
}

} // namespace

PowerLaw fit_power_law(const std::vector<double>& d, const std::vector<double>& y, double d0) {
    if (d.size() != y.size())
        throw std::invalid_argument("fit_power_law: d and y differ in length (" +
                                    std::to_string(d.size()) + " vs " + std::to_string(y.size()) +
                                    ")");
    if (d.size() < 2)
        throw std::invalid_argument("fit_power_law: needs at least 2 points, got " +
                                    std::to_string(d.size()));
    if (!positive_finite(d0))
        throw std::invalid_argument("fit_power_law: d0 must be positive and finite");
    std::vector<double> u(d.size()), v(d.size());
    for (std::size_t i = 0; i < d.size(); ++i) {
        if (!positive_finite(d[i]) || !positive_finite(y[i]))
            throw std::invalid_argument("fit_power_law: point " + std::to_string(i) +
                                        " is not positive and finite (d = " + std::to_string(d[i]) +
                                        ", y = " + std::to_string(y[i]) + ")");
        u[i] = std::log(d[i] / d0);
        v[i] = std::log(y[i]);
    }
    const Line l = fit_line(u, v, "fit_power_law");
    return PowerLaw{std::exp(l.intercept),      l.slope, l.slope_stderr, l.intercept_stderr,
                    static_cast<int>(d.size()), l.r2};
}

ProfileFit fit_punch_profile(const std::vector<double>& x, const std::vector<double>& p, double a,
                             double x_max_fraction) {
    if (x.size() != p.size())
        throw std::invalid_argument("fit_punch_profile: x and p differ in length (" +
                                    std::to_string(x.size()) + " vs " + std::to_string(p.size()) +
                                    ")");
    if (!positive_finite(a))
        throw std::invalid_argument("fit_punch_profile: a must be positive and finite");
    if (!(x_max_fraction > 0 && x_max_fraction <= 1))
        throw std::invalid_argument("fit_punch_profile: x_max_fraction must be in (0, 1]");
    const double x_max = x_max_fraction * a;
    std::vector<double> u, v, pw;
    for (std::size_t i = 0; i < x.size(); ++i) {
        if (!std::isfinite(x[i]))
            throw std::invalid_argument("fit_punch_profile: x[" + std::to_string(i) +
                                        "] is not finite");
        if (!(std::abs(x[i]) < x_max))
            continue;
        if (!positive_finite(p[i]))
            throw std::invalid_argument("fit_punch_profile: p[" + std::to_string(i) +
                                        "] inside the window is not positive and finite");
        // a² − x² = (a − x)(a + x) loses no accuracy near the edge.
        u.push_back(std::log((a - x[i]) * (a + x[i])));
        v.push_back(std::log(p[i]));
        pw.push_back(p[i]);
    }
    if (u.size() < 2)
        throw std::invalid_argument("fit_punch_profile: fewer than 2 points with |x| < " +
                                    std::to_string(x_max) + " m");
    const Line l = fit_line(u, v, "fit_punch_profile (need 2 distinct |x|)");
    ProfileFit f{};
    f.lambda = -l.slope;
    f.lambda_stderr = l.slope_stderr;
    f.amplitude = std::exp(l.intercept);
    f.points = static_cast<int>(u.size());
    double s = 0;
    for (std::size_t i = 0; i < u.size(); ++i) {
        const double r = std::exp(l.intercept + l.slope * u[i]) / pw[i] - 1.0;
        s += r * r;
    }
    f.rms_rel = std::sqrt(s / static_cast<double>(u.size()));
    return f;
}

std::vector<double> deviations_from_mean(const std::vector<double>& y) {
    if (y.empty())
        throw std::invalid_argument("deviations_from_mean: empty input");
    double mean = 0;
    for (const double v : y) {
        if (!std::isfinite(v))
            throw std::invalid_argument("deviations_from_mean: non-finite value");
        mean += v;
    }
    mean /= static_cast<double>(y.size());
    if (mean == 0)
        throw std::invalid_argument("deviations_from_mean: the mean is zero");
    std::vector<double> out;
    out.reserve(y.size());
    for (const double v : y)
        out.push_back((v - mean) / mean);
    return out;
}

} // namespace mcafrac::fit

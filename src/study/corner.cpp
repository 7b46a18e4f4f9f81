// Corner exponents of a punch on a half-space: Rao's frictionless equation and the bonded
// Williams/Bogy bimaterial corner. Equations and conventions in corner.hpp and docs/corner.md.
#include "study/corner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace mcafrac::corner {

namespace {

using cplx = std::complex<double>;

/// Bisection of a continuous f on [a, b] with f(a) f(b) < 0, to machine precision.
double bisect(const std::function<double(double)>& f, double a, double b) {
    double fa = f(a);
    for (int it = 0; it < 200; ++it) {
        const double m = 0.5 * (a + b);
        if (m <= a || m >= b) {
            break;
        }
        const double fm = f(m);
        if (fm == 0.0) {
            return m;
        }
        if ((fm > 0) == (fa > 0)) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
    }
    return 0.5 * (a + b);
}

/// All sign changes of f on a uniform grid of n intervals in [lo, hi], refined by bisection.
std::vector<double> real_roots(const std::function<double(double)>& f, double lo, double hi,
                               int n) {
    std::vector<double> roots;
    double x0 = lo;
    double f0 = f(x0);
    for (int i = 1; i <= n; ++i) {
        const double x1 = lo + (hi - lo) * i / n;
        const double f1 = f(x1);
        if (f0 == 0.0) {
            roots.push_back(x0);
        } else if ((f0 > 0) != (f1 > 0) && f1 != 0.0) {
            roots.push_back(bisect(f, x0, x1));
        }
        x0 = x1;
        f0 = f1;
    }
    return roots;
}

/// Newton iteration for an analytic f from p0 (forward-difference derivative, step capped at
/// 0.1). Returns true and the root in p if |Δp| fell below 1e-14 within 60 iterations (or the
/// last step was below 1e-9: multiple roots); gives up when the iterate leaves the box
/// |Re p − 1/2| < 1.5, |Im p| < 2.
bool newton(const std::function<cplx(cplx)>& f, cplx p0, cplx& p) {
    p = p0;
    double last = 1.0;
    for (int it = 0; it < 60; ++it) {
        const cplx fp = f(p);
        if (std::abs(fp) == 0.0) {
            return true;
        }
        const double h = 1e-7 * std::max(1.0, std::abs(p));
        const cplx df = (f(p + h) - fp) / h;
        if (std::abs(df) == 0.0 || !std::isfinite(std::abs(df))) {
            return false;
        }
        cplx step = fp / df;
        const double cap = 0.1;
        if (std::abs(step) > cap) {
            step *= cap / std::abs(step);
        }
        p -= step;
        if (!(std::abs(p.real() - 0.5) < 1.5 && std::abs(p.imag()) < 2.0)) {
            return false;
        }
        last = std::abs(step);
        if (last < 1e-14 * std::max(1.0, std::abs(p))) {
            return true;
        }
    }
    return last < 1e-9; // a multiple root converges only linearly, to the rounding floor
}

/// Adds p to roots unless a root within tol is already there.
void add_unique(std::vector<cplx>& roots, cplx p, double tol) {
    for (const cplx& q : roots) {
        if (std::abs(q - p) < tol) {
            return;
        }
    }
    roots.push_back(p);
}

/// Determinant of a square complex matrix (row-major, n×n) by LU with partial pivoting.
template <std::size_t N> cplx determinant(std::array<std::array<cplx, N>, N> a) {
    cplx det = 1.0;
    for (std::size_t k = 0; k < N; ++k) {
        std::size_t piv = k;
        double best = std::abs(a[k][k]);
        for (std::size_t i = k + 1; i < N; ++i) {
            if (std::abs(a[i][k]) > best) {
                best = std::abs(a[i][k]);
                piv = i;
            }
        }
        if (best == 0.0) {
            return 0.0;
        }
        if (piv != k) {
            std::swap(a[piv], a[k]);
            det = -det;
        }
        det *= a[k][k];
        for (std::size_t i = k + 1; i < N; ++i) {
            const cplx m = a[i][k] / a[k][k];
            for (std::size_t j = k; j < N; ++j) {
                a[i][j] -= m * a[k][j];
            }
        }
    }
    return det;
}

struct Pair {
    double gamma;  ///< μ1/μ2
    double kappa1; ///< punch
    double kappa2; ///< half-space
};

Pair materials(double e, double nu_punch, double nu_half, bool plane_strain) {
    if (!(e > 0) || !std::isfinite(e)) {
        throw std::invalid_argument("corner: e = E_punch/E_half must be positive and finite");
    }
    if (!(nu_punch > -1 && nu_punch < 0.5) || !(nu_half > -1 && nu_half < 0.5)) {
        throw std::invalid_argument("corner: Poisson's ratio must lie in (-1, 0.5)");
    }
    return {e * (1 + nu_half) / (1 + nu_punch), kolosov(nu_punch, plane_strain),
            kolosov(nu_half, plane_strain)};
}

void check_theta(double theta) {
    if (!(theta > 0 && theta <= pi)) {
        throw std::invalid_argument("corner: punch corner angle must lie in (0, 180] degrees");
    }
}

enum class Interface { bonded, frictionless };

/// The 8×8 Williams matrix of the two-wedge junction (columns 0–3: punch, 4–7: half-space).
std::array<std::array<cplx, 8>, 8> junction_matrix(cplx p, const Pair& m, double theta,
                                                   Interface type) {
    std::array<std::array<cplx, 8>, 8> a{};
    const auto b1_free = williams_basis(p, m.kappa1, 0.0);
    const auto b1_int = williams_basis(p, m.kappa1, theta);
    const auto b2_int = williams_basis(p, m.kappa2, theta);
    const auto b2_free = williams_basis(p, m.kappa2, theta + pi);
    for (std::size_t k = 0; k < 4; ++k) {
        // Traction-free faces.
        a[0][k] = b1_free[k].s_pp;
        a[1][k] = b1_free[k].s_rp;
        a[2][k + 4] = b2_free[k].s_pp;
        a[3][k + 4] = b2_free[k].s_rp;
        // Interface φ = θ; displacement rows multiplied by 2μ2: u1 = U1/(2μ1) → U1/Γ.
        a[4][k] = b1_int[k].s_pp;
        a[4][k + 4] = -b2_int[k].s_pp;
        if (type == Interface::bonded) {
            a[5][k] = b1_int[k].s_rp;
            a[5][k + 4] = -b2_int[k].s_rp;
            a[6][k] = b1_int[k].u_r / m.gamma;
            a[6][k + 4] = -b2_int[k].u_r;
        } else {
            a[5][k] = b1_int[k].s_rp;
            a[6][k + 4] = b2_int[k].s_rp;
        }
        a[7][k] = b1_int[k].u_p / m.gamma;
        a[7][k + 4] = -b2_int[k].u_p;
    }
    return a;
}

constexpr double strip_lo = 1e-3; ///< Re p search range (p = 0, 1 are trivial zeros)
constexpr double strip_hi = 1 - 1e-3;
constexpr double strip_im = 1.0; ///< Im p search range
/// Margin of the real scans in (0, 1): closer to the trivial end-point zeros the residuals are
/// O(x²) and lost in rounding (1 − cos of a tiny angle).
constexpr double scan_margin = 1e-5;

std::string fixed(double v, int digits) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", digits, v);
    return buf;
}

std::string describe(const CornerResult& r) {
    if (r.exponent == 0.0 && !r.complex) {
        return "no singular root (bounded stress)";
    }
    std::string s = "lambda = " + fixed(r.exponent, 4);
    if (r.complex) {
        s += "  (complex p = " + fixed(1 - r.exponent, 4) + " +/- " + fixed(r.imag, 4) +
             "i, oscillatory)";
    } else {
        s += "  (real root p = " + fixed(1 - r.exponent, 4) + ")";
    }
    return s;
}

} // namespace

// ---------------------------------------------------------------------------------------------
// Rao
// ---------------------------------------------------------------------------------------------

double rao_eq10(double lambda, double e, double theta) {
    const double x = 1 - lambda;
    return std::tan(x * pi) * (x * std::sin(2 * theta) + std::sin(2 * x * theta)) +
           e * (1 - std::cos(2 * x * theta) - x * x * (1 - std::cos(2 * theta)));
}

double rao_eq11(double lambda, double e) {
    const double x = 1 - lambda;
    return std::tan(x * pi) * std::sin(x * pi) + e * (1 - std::cos(x * pi) - 2 * x * x);
}

double rao_eq10_regular(double lambda, double e, double theta) {
    const double x = 1 - lambda;
    return std::sin(x * pi) * (x * std::sin(2 * theta) + std::sin(2 * x * theta)) +
           e * std::cos(x * pi) * (1 - std::cos(2 * x * theta) - x * x * (1 - std::cos(2 * theta)));
}

double rao_exponent(double e, double theta) {
    if (!(e > 0) || !std::isfinite(e)) {
        throw std::invalid_argument("rao_exponent: e must be positive and finite");
    }
    check_theta(theta);
    const auto f = [&](double lambda) { return rao_eq10_regular(lambda, e, theta); };
    const auto roots = real_roots(f, scan_margin, 1 - scan_margin, 4000);
    return roots.empty() ? 0.0 : *std::max_element(roots.begin(), roots.end());
}

// ---------------------------------------------------------------------------------------------
// Materials and basis
// ---------------------------------------------------------------------------------------------

double kolosov(double nu, bool plane_strain) {
    return plane_strain ? 3 - 4 * nu : (3 - nu) / (1 + nu);
}

Dundurs dundurs(double e, double nu_punch, double nu_half, bool plane_strain) {
    const Pair m = materials(e, nu_punch, nu_half, plane_strain);
    const double den = m.gamma * (m.kappa2 + 1) + (m.kappa1 + 1);
    return {(m.gamma * (m.kappa2 + 1) - (m.kappa1 + 1)) / den,
            (m.gamma * (m.kappa2 - 1) - (m.kappa1 - 1)) / den};
}

std::array<AngularField, 4> williams_basis(std::complex<double> p, double kappa, double phi) {
    const cplx a = (p + 1.0) * phi;
    const cplx b = (p - 1.0) * phi;
    const cplx sa = std::sin(a), ca = std::cos(a), sb = std::sin(b), cb = std::cos(b);
    const cplx pp = p + 1.0, pm = p - 1.0;
    // For Φ = r^(p+1) F: σ_rr = r^(p−1)[(p+1)F + F''], σ_φφ = r^(p−1)(p+1)p F,
    // σ_rφ = −r^(p−1) p F'. Displacements from Barber's Table 8.1.
    std::array<AngularField, 4> out{};
    // F = sin((p+1)φ)
    out[0] = {pp * sa - pp * pp * sa, pp * p * sa, -p * pp * ca, -pp * sa, -pp * ca};
    // F = cos((p+1)φ)
    out[1] = {pp * ca - pp * pp * ca, pp * p * ca, p * pp * sa, -pp * ca, pp * sa};
    // F = sin((p−1)φ)
    out[2] = {pp * sb - pm * pm * sb, pp * p * sb, -p * pm * cb, (kappa - p) * sb,
              -(kappa + p) * cb};
    // F = cos((p−1)φ)
    out[3] = {pp * cb - pm * pm * cb, pp * p * cb, p * pm * sb, (kappa - p) * cb, (kappa + p) * sb};
    return out;
}

// ---------------------------------------------------------------------------------------------
// Bonded corner
// ---------------------------------------------------------------------------------------------

std::complex<double> bonded_corner_determinant(std::complex<double> p, double e, double nu_punch,
                                               double nu_half, bool plane_strain, double theta) {
    check_theta(theta);
    const Pair m = materials(e, nu_punch, nu_half, plane_strain);
    return determinant(junction_matrix(p, m, theta, Interface::bonded));
}

std::complex<double> frictionless_corner_determinant(std::complex<double> p, double e,
                                                     double nu_punch, double nu_half,
                                                     bool plane_strain, double theta) {
    check_theta(theta);
    const Pair m = materials(e, nu_punch, nu_half, plane_strain);
    return determinant(junction_matrix(p, m, theta, Interface::frictionless));
}

int count_zeros(double e, double nu_punch, double nu_half, bool plane_strain, double theta,
                double re_lo, double re_hi, double im_lo, double im_hi) {
    // The trivial zeros of the Williams determinant, p = 0 (order 8, degenerate basis) and p = 1
    // (order 1, rigid rotation), are divided out: close to them the argument turns fast and a
    // sampled contour could alias.
    const auto f = [&](cplx p) {
        return bonded_corner_determinant(p, e, nu_punch, nu_half, plane_strain, theta) /
               (std::pow(p, 8) * (p - 1.0));
    };
    // Argument increment along the segment a → b, bisected until each piece turns < π/8 and the
    // two halves agree with the whole.
    std::function<double(cplx, cplx, cplx, cplx, int)> turn = [&](cplx a, cplx b, cplx fa, cplx fb,
                                                                  int depth) -> double {
        const cplx mid = 0.5 * (a + b);
        const cplx fm = f(mid);
        const double first = std::arg(fm / fa);
        const double second = std::arg(fb / fm);
        const double whole = std::arg(fb / fa);
        const bool smooth = std::abs(first) < pi / 8 && std::abs(second) < pi / 8 &&
                            std::abs(first + second - whole) < 1e-9;
        if (depth >= 40 || (depth >= 1 && smooth)) {
            return first + second;
        }
        return turn(a, mid, fa, fm, depth + 1) + turn(mid, b, fm, fb, depth + 1);
    };
    const std::array<cplx, 5> corners = {cplx(re_lo, im_lo), cplx(re_hi, im_lo), cplx(re_hi, im_hi),
                                         cplx(re_lo, im_hi), cplx(re_lo, im_lo)};
    double total = 0;
    const int pieces = 32;
    for (std::size_t s = 0; s < 4; ++s) {
        cplx a = corners[s];
        cplx fa = f(a);
        for (int i = 1; i <= pieces; ++i) {
            const cplx b = corners[s] + (corners[s + 1] - corners[s]) * (double(i) / pieces);
            const cplx fb = f(b);
            total += turn(a, b, fa, fb, 0);
            a = b;
            fa = fb;
        }
    }
    return static_cast<int>(std::lround(total / (2 * pi)));
}

std::vector<std::complex<double>> bonded_corner_roots(double e, double nu_punch, double nu_half,
                                                      bool plane_strain, double theta) {
    check_theta(theta);
    const Pair m = materials(e, nu_punch, nu_half, plane_strain);
    const auto f = [&](cplx p) {
        return determinant(junction_matrix(p, m, theta, Interface::bonded));
    };
    std::vector<cplx> roots;
    // Real axis: the determinant is real there.
    const auto fr = [&](double p) { return f(cplx(p, 0.0)).real(); };
    for (double p : real_roots(fr, strip_lo, strip_hi, 4000)) {
        roots.emplace_back(p, 0.0);
    }
    const std::size_t n_real = roots.size();
    // Complex roots: Newton from a grid in the upper half strip, refined until the argument
    // principle count over the symmetric rectangle is matched (real + 2 × complex).
    const int expected = count_zeros(e, nu_punch, nu_half, plane_strain, theta, strip_lo, strip_hi,
                                     -strip_im, strip_im);
    std::vector<cplx> complex_roots, near_real;
    // A real root of even multiplicity (e.g. the homogeneous crack, p = 1/2 twice) shows no sign
    // change; Newton finds it as a near-real limit, counted twice.
    const auto new_real = [&](const cplx& p) {
        for (std::size_t k = 0; k < n_real; ++k) {
            if (std::abs(roots[k] - p) < 1e-6) {
                return false;
            }
        }
        return true;
    };
    const auto found = [&] {
        int n = static_cast<int>(n_real + 2 * complex_roots.size());
        for (const cplx& p : near_real) {
            n += new_real(p) ? 2 : 0;
        }
        return n;
    };
    for (int level = 0; level < 4 && found() < expected; ++level) {
        const int nre = 10 << level, nim = 5 << level;
        for (int i = 0; i < nre; ++i) {
            for (int j = 0; j < nim; ++j) {
                const cplx p0(strip_lo + (strip_hi - strip_lo) * (i + 0.5) / nre,
                              strip_im * (j + 0.5) / nim);
                cplx p;
                if (!newton(f, p0, p) || !(p.real() > strip_lo && p.real() < strip_hi) ||
                    !(std::abs(p.imag()) < strip_im)) {
                    continue;
                }
                if (std::abs(p.imag()) > 1e-6) {
                    add_unique(complex_roots, cplx(p.real(), std::abs(p.imag())), 1e-7);
                } else {
                    add_unique(near_real, cplx(p.real(), 0.0), 1e-6);
                }
            }
        }
    }
    for (const cplx& p : near_real) {
        if (new_real(p)) {
            roots.push_back(p);
        }
    }
    roots.insert(roots.end(), complex_roots.begin(), complex_roots.end());
    std::sort(roots.begin(), roots.end(),
              [](const cplx& a, const cplx& b) { return a.real() < b.real(); });
    return roots;
}

CornerResult bonded_corner_exponent(double e, double nu_punch, double nu_half, bool plane_strain,
                                    double theta) {
    const auto roots = bonded_corner_roots(e, nu_punch, nu_half, plane_strain, theta);
    if (roots.empty()) {
        return {0.0, false, 0.0};
    }
    const cplx p = roots.front();
    const bool is_complex = p.imag() > 1e-7;
    return {1 - p.real(), is_complex, is_complex ? p.imag() : 0.0};
}

// ---------------------------------------------------------------------------------------------
// Homogeneous wedges
// ---------------------------------------------------------------------------------------------

double williams_wedge_residual(double p, double wedge_angle) {
    return std::sin(p * wedge_angle) + p * std::sin(wedge_angle);
}

double williams_wedge_exponent(double wedge_angle) {
    if (!(wedge_angle > 0 && wedge_angle <= 2 * pi)) {
        throw std::invalid_argument("williams_wedge_exponent: wedge angle must lie in (0, 2 pi]");
    }
    const auto f = [&](double p) { return williams_wedge_residual(p, wedge_angle); };
    const auto roots = real_roots(f, scan_margin, 1 - scan_margin, 4000);
    return roots.empty() ? 0.0 : 1 - *std::min_element(roots.begin(), roots.end());
}

std::complex<double> clamped_free_residual(std::complex<double> p, double kappa,
                                           double wedge_angle) {
    const double s = std::sin(wedge_angle);
    return kappa * kappa + 1.0 + 2.0 * kappa * std::cos(2.0 * p * wedge_angle) -
           4.0 * p * p * s * s;
}

std::complex<double> clamped_free_root(double kappa, double wedge_angle) {
    const auto f = [&](cplx p) { return clamped_free_residual(p, kappa, wedge_angle); };
    std::vector<cplx> roots;
    for (int i = 0; i < 40; ++i) {
        for (int j = 0; j < 20; ++j) {
            const cplx p0(0.0125 + 0.025 * i, 0.05 * j);
            cplx p;
            if (newton(f, p0, p) && p.real() > 1e-6 && p.real() < 1 - 1e-6 &&
                std::abs(p.imag()) < strip_im) {
                add_unique(roots, cplx(p.real(), std::abs(p.imag())), 1e-7);
            }
        }
    }
    if (roots.empty()) {
        return {std::numeric_limits<double>::quiet_NaN(), 0.0};
    }
    return *std::min_element(roots.begin(), roots.end(),
                             [](const cplx& a, const cplx& b) { return a.real() < b.real(); });
}

// ---------------------------------------------------------------------------------------------
// Report
// ---------------------------------------------------------------------------------------------

std::string corner_report(double e, double theta_deg, double nu_p, double nu_h) {
    const double theta = theta_deg * pi / 180;
    check_theta(theta);
    materials(e, nu_p, nu_h, true); // validates e and the Poisson ratios
    std::ostringstream out;
    out << "Corner exponents at the punch corner, stress ~ r^(-lambda)\n"
        << "  e = E_punch/E_half = " << e << ", corner angle = " << theta_deg
        << " deg, nu_punch = " << nu_p << ", nu_half = " << nu_h << "\n";
    const auto rao_text = [](double lambda) {
        return lambda > 0 ? "lambda = " + fixed(lambda, 4) : std::string("no singular root");
    };
    const bool right_angle = std::abs(theta_deg - 90.0) < 1e-12;
    out << "  Rao Eq. (" << (right_angle ? "11" : "10")
        << "), frictionless:  " << rao_text(rao_exponent(e, theta))
        << "\n    frictionless contact, no shear transmitted; no nu (exact: plane stress, or "
           "equal nu)\n";
    if (nu_p != nu_h) {
        const double e_strain = e * (1 - nu_h * nu_h) / (1 - nu_p * nu_p);
        out << "  Rao, plane strain with e' = E'_p/E'_h = " << fixed(e_strain, 4) << ": "
            << rao_text(rao_exponent(e_strain, theta))
            << "\n    the frictionless problem depends on E' = E/(1 - nu^2) in plane strain\n";
    }
    const CornerResult strain = bonded_corner_exponent(e, nu_p, nu_h, true, theta);
    out << "  bonded, plane strain:        " << describe(strain)
        << "\n    Williams/Bogy: punch wedge bonded to the half-plane (as the MCA interface), "
           "kappa = 3 - 4 nu\n";
    const CornerResult stress = bonded_corner_exponent(e, nu_p, nu_h, false, theta);
    out << "  bonded, plane stress:        " << describe(stress)
        << "\n    the same bonded junction with kappa = (3 - nu)/(1 + nu)\n";
    if (strain.complex || stress.complex) {
        out << "  complex p: oscillatory singularity r^(-lambda) cos(Im p ln r + c), lambda = 1 - "
               "Re "
               "p\n";
    }
    return out.str();
}

} // namespace mcafrac::corner

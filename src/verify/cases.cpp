#include "verify/cases.hpp"

#include "core/simulation.hpp"
#include "verify/patch.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

namespace mcafrac::verify {

double Check::error() const {
    const double diff = std::abs(measured - expected);
    return relative ? diff / std::abs(expected) : diff;
}

bool Check::passed() const {
    return std::isfinite(measured) && error() <= tolerance;
}

bool CaseResult::passed() const {
    if (checks.empty())
        return false;
    for (const auto& c : checks)
        if (!c.passed())
            return false;
    return true;
}

namespace {

constexpr double E_ref = 200e9; // Young's modulus of every patch (Pa)
constexpr double rho_ref = 7800;
constexpr double d_ref = 1e-3; // element size (m)
constexpr double pi = std::numbers::pi;

const char* plane_name(Plane p) {
    return p == Plane::strain ? "strain" : "stress";
}

std::string fmt(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

Simulation make_sim(const LatticeSpec& spec, const std::vector<Material>& mats, Plane plane,
                    double zeta) {
    Lattice lat = build_lattice(spec);
    Model model = Model::make(spec.element_size, plane, mats, zeta, 0.3);
    const double dt = 0.8 * model.critical_time_step();
    return Simulation(std::move(lat), std::move(model), dt);
}

Simulation make_patch(int cols, int rows, double nu, Plane plane, double zeta = 0.1) {
    return make_sim(periodic_block(d_ref, cols, rows, false, false),
                    {{"block", E_ref, nu, rho_ref}}, plane, zeta);
}

Vec2 centroid(const Simulation& sim) {
    Vec2 c;
    for (std::size_t e = 0; e < sim.el.n; ++e) {
        c.x += sim.el.x_ref[e];
        c.y += sim.el.y_ref[e];
    }
    return (1.0 / sim.el.n) * c;
}

/// Moves every element to x = X + ε·(X − c) (ε: xx, yy, xy of a symmetric strain).
void apply_affine(Simulation& sim, const Stress& eps) {
    const Vec2 c = centroid(sim);
    for (std::size_t e = 0; e < sim.el.n; ++e) {
        const double X = sim.el.x_ref[e] - c.x, Y = sim.el.y_ref[e] - c.y;
        sim.el.x[e] = sim.el.x_ref[e] + eps.xx * X + eps.xy * Y;
        sim.el.y[e] = sim.el.y_ref[e] + eps.xy * X + eps.yy * Y;
    }
}

/// Relaxes a framed patch statically. Damping 2ω₁ with ω₁ = π c_S,min/L (near-critical for the
/// lowest mode), residual 1e-8 of S·E·ε as in the shared note §14.
Relaxation relax_patch(Simulation& sim, double eps, double tol = 1e-8, long max_steps = 400000) {
    double cs = 1e300, L = 0;
    for (const auto& c : sim.model().constants)
        cs = std::min(cs, c.c_s);
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (std::size_t e = 0; e < sim.el.n; ++e) {
        x0 = std::min(x0, sim.el.x_ref[e]);
        x1 = std::max(x1, sim.el.x_ref[e]);
        y0 = std::min(y0, sim.el.y_ref[e]);
        y1 = std::max(y1, sim.el.y_ref[e]);
    }
    L = std::max(x1 - x0, y1 - y0);
    const double scale = sim.model().S * E_ref * eps;
    return relax(sim, 2.0 * pi * cs / L, tol, scale, max_steps);
}

void add_relaxation_check(CaseResult& r, const std::string& label, const Relaxation& rel,
                          double tol) {
    // The residual must reach the requested level, otherwise the moduli below are not static.
    r.checks.push_back({label + " residual/(S·E·ε)", rel.residual, 0.0, tol, false});
}

// ---------------------------------------------------------------------------------------------
// Patch tests (shared note §14 a, b). Tolerances: E within 0.1 % (relative); ν within 1e-3
// (absolute, i.e. 0.1 % of the unit range: a relative error is meaningless at ν = 0). The
// reference implementation's worst case is 6e-4 in E and 5.7e-4 in ν (ν = 0.45, boundary layer
// of the 40×40 patch), so the bounds are met with margin but are not loose.

CaseResult uniaxial() {
    CaseResult r;
    constexpr double eps = 1e-4;
    for (Plane plane : {Plane::strain, Plane::stress})
        for (double nu : {0.0, 0.25, 0.3, 0.45})
            for (int axis = 0; axis < 2; ++axis) {
                Simulation sim = make_patch(40, 40, nu, plane);
                const double nu_eff = plane == Plane::strain ? nu / (1 - nu) : nu;
                Stress guess;
                (axis == 0 ? guess.xx : guess.yy) = eps;
                (axis == 0 ? guess.yy : guess.xx) = -nu_eff * eps;
                apply_affine(sim, guess);
                const Component c = axis == 0 ? Component::x : Component::y;
                sim.add_boundary({axis == 0 ? "block.left" : "block.bottom", c, {}});
                sim.add_boundary({axis == 0 ? "block.right" : "block.top", c, {}});
                sim.initialize();
                const Relaxation rel = relax_patch(sim, eps);
                const auto region = central_region(sim, sim.lattice().groups.at("all"), 0.25, 0.75);
                const Moduli m =
                    invert_hooke(mean_stress(sim, region), fitted_strain(sim, region), plane);
                const std::string tag = std::string("plane ") + plane_name(plane) +
                                        ", nu=" + fmt(nu) + ", load " + (axis == 0 ? "x" : "y");
                add_relaxation_check(r, tag, rel, 1e-8);
                r.checks.push_back({tag + ": E/E_in", m.E / E_ref, 1.0, 1e-3, true});
                r.checks.push_back({tag + ": nu", m.nu, nu, 1e-3, false});
            }
    return r;
}

CaseResult pure_shear() {
    CaseResult r;
    constexpr double eps = 1e-4;
    for (Plane plane : {Plane::strain, Plane::stress})
        for (double nu : {0.0, 0.25, 0.3, 0.45}) {
            Simulation sim = make_patch(40, 40, nu, plane);
            Stress guess;
            guess.xx = eps;
            guess.yy = -eps;
            apply_affine(sim, guess);
            sim.add_boundary({"block.left", Component::x, {}});
            sim.add_boundary({"block.right", Component::x, {}});
            sim.add_boundary({"block.bottom", Component::y, {}});
            sim.add_boundary({"block.top", Component::y, {}});
            sim.initialize();
            const Relaxation rel = relax_patch(sim, eps);
            const auto region = central_region(sim, sim.lattice().groups.at("all"), 0.25, 0.75);
            const Stress s = mean_stress(sim, region);
            const Stress e = fitted_strain(sim, region);
            const double G = (s.yy - s.xx) / (2.0 * (e.yy - e.xx));
            const double G_in = E_ref / (2.0 * (1.0 + nu));
            const std::string tag = std::string("plane ") + plane_name(plane) + ", nu=" + fmt(nu);
            add_relaxation_check(r, tag, rel, 1e-8);
            // The reference implementation reaches 1e-5; 1e-4 (0.01 %) is the stated target.
            r.checks.push_back({tag + ": G/G_in", G / G_in, 1.0, 1e-4, true});
        }
    return r;
}

// ---------------------------------------------------------------------------------------------
// Wave speeds: standing wave of one box length in a periodic box, undamped. The period is
// measured from two successive zero crossings of the modal amplitude (linear interpolation
// between steps: error O((Δt/T)²) ≈ 1e-6). The lattice dispersion at kd = 2π/200 is
// ≈ (kd)²/24 ≈ 4e-5, so 0.1 % bounds the method, not the measurement.

double measure_wave_speed(Plane plane, double nu, bool pressure, bool along_x) {
    const int cols = along_x ? 200 : 4, rows = along_x ? 4 : 232;
    Simulation sim = make_sim(periodic_block(d_ref, cols, rows, true, true),
                              {{"block", E_ref, nu, rho_ref}}, plane, 0.0);
    const double L = along_x ? sim.lattice().box.length_x : sim.lattice().box.length_y;
    const double k = 2.0 * pi / L;
    const double amp = 1e-5 / k; // strain amplitude 1e-5
    auto phase = [&](std::size_t e) { return k * (along_x ? sim.el.x_ref[e] : sim.el.y_ref[e]); };
    for (std::size_t e = 0; e < sim.el.n; ++e) {
        const double u = amp * std::sin(phase(e));
        // Displacement along the propagation direction (P) or across it (S).
        const bool ux = along_x == pressure;
        (ux ? sim.el.x[e] : sim.el.y[e]) += u;
        if (!pressure) // continuum rotation ω = ½(∂u_y/∂x − ∂u_x/∂y)
            sim.el.theta[e] = (along_x ? 0.5 : -0.5) * amp * k * std::cos(phase(e));
    }
    sim.el.theta_old = sim.el.theta;
    sim.initialize();
    auto modal = [&]() {
        double a = 0;
        const bool ux = along_x == pressure;
        for (std::size_t e = 0; e < sim.el.n; ++e)
            a += ((ux ? sim.el.x[e] : sim.el.y[e]) - (ux ? sim.el.x_ref[e] : sim.el.y_ref[e])) *
                 std::sin(phase(e));
        return a;
    };
    double prev = modal(), t_prev = 0;
    std::vector<double> crossings;
    for (long s = 0; s < 200000 && crossings.size() < 2; ++s) {
        sim.step();
        const double now = modal();
        if ((prev > 0) != (now > 0))
            crossings.push_back(t_prev + sim.time_step() * prev / (prev - now));
        prev = now;
        t_prev = sim.time();
    }
    if (crossings.size() < 2)
        return std::nan("");
    const double period = 2.0 * (crossings[1] - crossings[0]);
    return 2.0 * pi / period / k;
}

CaseResult wave_speeds() {
    CaseResult r;
    for (Plane plane : {Plane::strain, Plane::stress})
        for (double nu : {0.0, 0.3, 0.45}) {
            const MaterialConstants c = derive_constants({"block", E_ref, nu, rho_ref}, plane);
            for (int dir = 0; dir < 2; ++dir) {
                const std::string tag = std::string("plane ") + plane_name(plane) +
                                        ", nu=" + fmt(nu) + ", along " + (dir == 0 ? "x" : "y");
                r.checks.push_back({tag + ": c_P/c_P,th",
                                    measure_wave_speed(plane, nu, true, dir == 0) / c.c_p, 1.0,
                                    1e-3, true});
                r.checks.push_back({tag + ": c_S/c_S,th",
                                    measure_wave_speed(plane, nu, false, dir == 0) / c.c_s, 1.0,
                                    1e-3, true});
            }
        }
    return r;
}

// ---------------------------------------------------------------------------------------------
// Objectivity: kinematically prescribed rigid motions (all elements driven, phases 2–7 only).

/// Places every element at c + Q(α)·(F·(X − c)) + shift with θ = α.
void place(Simulation& sim, double alpha, const Stress& strain, Vec2 shift) {
    const Vec2 c = centroid(sim);
    const double co = std::cos(alpha), si = std::sin(alpha);
    for (std::size_t e = 0; e < sim.el.n; ++e) {
        const double X = sim.el.x_ref[e] - c.x, Y = sim.el.y_ref[e] - c.y;
        const double fx = X + strain.xx * X + strain.xy * Y;
        const double fy = Y + strain.xy * X + strain.yy * Y;
        sim.el.x[e] = c.x + co * fx - si * fy + shift.x;
        sim.el.y[e] = c.y + si * fx + co * fy + shift.y;
        sim.el.theta[e] = alpha;
    }
}

double max_pair_stress(const Simulation& sim) {
    double m = 0;
    for (std::size_t p = 0; p < sim.pr.m; ++p)
        m = std::max({m, std::abs(sim.pr.sigma[p]), std::abs(sim.pr.tau[p])});
    return m;
}

CaseResult rigid_motion() {
    CaseResult r;
    const double stress_ref = E_ref * 1e-3; // E·ε_ref with ε_ref = 1e-3
    const double angle = 10.0 * pi / 180.0;
    {
        Simulation sim = make_patch(20, 20, 0.3, Plane::strain);
        sim.initialize();
        for (int s = 1; s <= 200; ++s) {
            place(sim, angle * s / 200.0, {}, {});
            sim.compute_forces();
        }
        r.checks.push_back({"rotation 10 deg in 200 increments: max|sigma,tau|/(E*1e-3)",
                            max_pair_stress(sim) / stress_ref, 0.0, 1e-8, false});
    }
    {
        Simulation sim = make_patch(20, 20, 0.3, Plane::strain);
        sim.initialize();
        for (int s = 1; s <= 200; ++s) {
            place(sim, 0.0, {}, {10 * d_ref * s / 200.0, -7 * d_ref * s / 200.0});
            sim.compute_forces();
        }
        r.checks.push_back({"translation (10d, -7d) in 200 increments: max|sigma,tau|/(E*1e-3)",
                            max_pair_stress(sim) / stress_ref, 0.0, 1e-8, false});
    }
    {
        // Prestressed patch: stretch to ε_yy = 1e-3, then rotate rigidly by 10°.
        Simulation sim = make_patch(20, 20, 0.3, Plane::strain);
        sim.initialize();
        Stress strain;
        for (int s = 1; s <= 100; ++s) {
            strain.yy = 1e-3 * s / 100.0;
            place(sim, 0.0, strain, {});
            sim.compute_forces();
        }
        const std::vector<double> sxx = sim.el.sxx, syy = sim.el.syy, sxy = sim.el.sxy;
        const std::vector<double> sigma0 = sim.pr.sigma, tau0 = sim.pr.tau;
        const int n_inc = 2000;
        for (int s = 1; s <= n_inc; ++s) {
            place(sim, angle * s / n_inc, strain, {});
            sim.compute_forces();
        }
        const double co = std::cos(angle), si = std::sin(angle);
        double worst = 0, level = 0, pair_change = 0;
        for (std::size_t e = 0; e < sim.el.n; ++e) {
            // Q σ Qᵀ for Q the rotation by `angle`.
            const double a = sxx[e], b = syy[e], c = sxy[e];
            const double rxx = co * co * a - 2 * co * si * c + si * si * b;
            const double ryy = si * si * a + 2 * co * si * c + co * co * b;
            const double rxy = co * si * (a - b) + (co * co - si * si) * c;
            worst = std::max({worst, std::abs(sim.el.sxx[e] - rxx), std::abs(sim.el.syy[e] - ryy),
                              std::abs(sim.el.sxy[e] - rxy)});
            level = std::max({level, std::abs(a), std::abs(b), std::abs(c)});
        }
        for (std::size_t p = 0; p < sim.pr.m; ++p)
            pair_change = std::max({pair_change, std::abs(sim.pr.sigma[p] - sigma0[p]),
                                    std::abs(sim.pr.tau[p] - tau0[p])});
        // The rotation of the stored pair frame is exact; the element tensor uses the current
        // normal of a finitely strained pair, whose error per increment is O(ε·Δα), so the
        // total is O(ε·α·Δα) ≈ 1e-3·0.17·8.7e-5 ≈ 1.5e-8 of the level for 2000 increments;
        // the note measured 3e-9 (20 000 increments) and 3e-5 (200). Bound: 1e-6.
        r.checks.push_back({"prestressed 1e-3, rotated 10 deg in 2000 increments: "
                            "max|sigma_el - Q sigma0 Q^T|/|sigma0|",
                            worst / level, 0.0, 1e-6, false});
        r.checks.push_back({"prestressed, rotated: max pair |d sigma|,|d tau|/(E*1e-3)",
                            pair_change / stress_ref, 0.0, 1e-9, false});
    }
    return r;
}

// ---------------------------------------------------------------------------------------------
// Invariants without external load.

void randomize_velocities(Simulation& sim, double v, unsigned seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (std::size_t e = 0; e < sim.el.n; ++e) {
        sim.el.vx[e] = v * u(rng);
        sim.el.vy[e] = v * u(rng);
        sim.el.omega[e] = v / sim.model().d * u(rng);
    }
}

CaseResult momentum() {
    CaseResult r;
    Simulation sim = make_patch(20, 20, 0.3, Plane::strain, 0.1);
    randomize_velocities(sim, 1e-3, 12345);
    sim.initialize();
    auto totals = [&]() {
        double px = 0, py = 0, L = 0, scale_p = 0, scale_l = 0;
        for (std::size_t e = 0; e < sim.el.n; ++e) {
            const double m = sim.el.mass[e];
            px += m * sim.el.vx[e];
            py += m * sim.el.vy[e];
            L += m * (sim.el.x[e] * sim.el.vy[e] - sim.el.y[e] * sim.el.vx[e]) +
                 sim.el.inertia[e] * sim.el.omega[e];
            const double speed = std::hypot(sim.el.vx[e], sim.el.vy[e]);
            scale_p += m * speed;
            scale_l += m * std::hypot(sim.el.x[e], sim.el.y[e]) * speed +
                       sim.el.inertia[e] * std::abs(sim.el.omega[e]);
        }
        return std::array<double, 5>{px, py, L, scale_p, scale_l};
    };
    const auto t0 = totals();
    for (int s = 0; s < 10000; ++s)
        sim.step();
    const auto t1 = totals();
    // Forces are added and subtracted pairwise and torques balance exactly (q_i + q_j = r), so
    // only round-off remains: ~1e4 steps × 1e-16 × √N ≪ 1e-10 of the momentum scale Σ m|v|.
    r.checks.push_back({"damped, 10000 steps: |dP|/sum(m|v|)",
                        std::hypot(t1[0] - t0[0], t1[1] - t0[1]) / t0[3], 0.0, 1e-10, false});
    r.checks.push_back({"damped, 10000 steps: |dL|/sum(m|x||v| + J|w|)",
                        std::abs(t1[2] - t0[2]) / t0[4], 0.0, 1e-10, false});
    return r;
}

/// Relative secular drift of the total energy over `steps` undamped steps: the mean of the last
/// 1000 steps against the mean of the first 1000. Velocity Verlet conserves a shadow energy; the
/// energy it reports oscillates about it by O((ωΔt)²) (measured: 0.16 % at 0.8 Δt_crit, 0.01 % at
/// 0.2 Δt_crit, with no trend), so the window means separate a real drift from that bounded
/// oscillation.
double energy_drift(Simulation& sim, int steps) {
    sim.initialize();
    double first = 0, last = 0;
    for (int s = 0; s < steps; ++s) {
        sim.step();
        const double e = sim.kinetic_energy() + sim.elastic_energy();
        if (s < 1000)
            first += e;
        if (s >= steps - 1000)
            last += e;
    }
    return std::abs(last / first - 1.0);
}

CaseResult energy() {
    CaseResult r;
    for (Plane plane : {Plane::strain, Plane::stress}) {
        // Smooth initial velocity (lowest modes) with the matching spin.
        Simulation sim = make_patch(20, 20, 0.3, plane, 0.0);
        const Vec2 c = centroid(sim);
        const double L = 20 * d_ref;
        for (std::size_t e = 0; e < sim.el.n; ++e) {
            const double X = (sim.el.x_ref[e] - c.x) / L, Y = (sim.el.y_ref[e] - c.y) / L;
            sim.el.vx[e] = 1e-2 * std::cos(pi * X) * std::sin(pi * Y);
            sim.el.vy[e] = 1e-2 * std::sin(2 * pi * X) * std::cos(pi * Y);
            // Spin equal to the continuum vorticity ½(∂v_y/∂x − ∂v_x/∂y).
            sim.el.omega[e] =
                0.5e-2 * pi / L *
                (2 * std::cos(2 * pi * X) * std::cos(pi * Y) - std::cos(pi * X) * std::cos(pi * Y));
        }
        r.checks.push_back({std::string("undamped, smooth start, plane ") + plane_name(plane) +
                                ", 10000 steps: energy drift",
                            energy_drift(sim, 10000), 0.0, 1e-3, false});
    }
    // Random velocities and spins: every mode up to the stability limit is excited.
    Simulation sim = make_patch(20, 20, 0.3, Plane::strain, 0.0);
    randomize_velocities(sim, 1e-2, 777);
    r.checks.push_back({"undamped, random start, plane strain, 10000 steps: energy drift",
                        energy_drift(sim, 10000), 0.0, 1e-3, false});
    return r;
}

// ---------------------------------------------------------------------------------------------
// Bimaterial column and pre-cut interface (shared note §14).

LatticeSpec two_body_column(int cols, int rows_each) {
    LatticeSpec s;
    s.element_size = d_ref;
    s.origin = {0.5 * d_ref, 0.5 * d_ref};
    const double h = 0.5 * std::sqrt(3.0) * d_ref;
    const double x0 = 0.25 * d_ref, x1 = (cols + 0.25) * d_ref;
    s.bodies.push_back({"lower", 0, {x0, x1, 0.0, rows_each * h}});
    s.bodies.push_back({"upper", 1, {x0, x1, rows_each * h, 2 * rows_each * h}});
    return s;
}

/// Vertical force transmitted between lattice rows j and j+1 (N/m), from the pair forces.
std::vector<double> row_forces(const Simulation& sim) {
    int jmax = 0;
    for (std::size_t e = 0; e < sim.el.n; ++e)
        jmax = std::max(jmax, sim.lattice().row[e]);
    std::vector<double> f(jmax, 0.0);
    const double S = sim.model().S;
    for (std::size_t p = 0; p < sim.pr.m; ++p) {
        const int i = sim.pr.i[p], j = sim.pr.j[p];
        const int ri = sim.lattice().row[i], rj = sim.lattice().row[j];
        if (ri == rj || !sim.pr.active(p))
            continue;
        // Force on the upper element from the lower one, y component (tension positive).
        const double fn = S * (sim.pr.sigma[p] + sim.pr.sigma_v[p]);
        const double ft = S * (sim.pr.tau[p] + sim.pr.tau_v[p]);
        const double fy = fn * sim.pr.ny[p] + ft * sim.pr.nx[p];
        f[std::min(ri, rj)] += (rj > ri ? 1.0 : -1.0) * fy;
    }
    return f;
}

/// Far-field moduli of one half of a column: central 50 % of the width, and the 40 % of the
/// height farthest from the interface (the frictionless grips do not disturb uniaxial stress,
/// the interface's Poisson mismatch does).
Moduli body_moduli(const Simulation& sim, const std::string& body, Plane plane) {
    const bool lower = body == "lower";
    const auto region = box_region(sim, sim.lattice().groups.at(body), 0.25, 0.75,
                                   lower ? 0.1 : 0.5, lower ? 0.5 : 0.9);
    return invert_hooke(mean_stress(sim, region), fitted_strain(sim, region), plane);
}

CaseResult bimaterial() {
    CaseResult r;
    constexpr double eps = 1e-4, nu = 0.3;
    for (double ratio : {0.2, 10.0}) {
        Simulation sim =
            make_sim(two_body_column(40, 40),
                     {{"lower", E_ref, nu, rho_ref}, {"upper", ratio * E_ref, nu, rho_ref}},
                     Plane::strain, 0.1);
        // Initial guess: each half strained by its own compliance under a common stress.
        const double nu_eff = nu / (1 - nu);
        const Vec2 c = centroid(sim);
        const double e_lo = 2 * eps / (1 + 1 / ratio), e_up = e_lo / ratio;
        for (std::size_t e = 0; e < sim.el.n; ++e) {
            const double X = sim.el.x_ref[e] - c.x, Y = sim.el.y_ref[e] - c.y;
            const double ey = sim.el.body[e] == 0 ? e_lo : e_up;
            sim.el.x[e] = sim.el.x_ref[e] - nu_eff * ey * X;
            sim.el.y[e] = sim.el.y_ref[e] + (Y < 0 ? e_lo * Y : e_up * Y);
        }
        sim.add_boundary({"lower.bottom", Component::y, {}});
        sim.add_boundary({"upper.top", Component::y, {}});
        sim.initialize();
        const Relaxation rel = relax_patch(sim, eps, 1e-8, 2000000);
        const std::string tag = "e=" + fmt(ratio);
        add_relaxation_check(r, tag, rel, 1e-8);
        const auto f = row_forces(sim);
        double mean = 0;
        for (double v : f)
            mean += v;
        mean /= f.size();
        double worst = 0;
        for (double v : f)
            worst = std::max(worst, std::abs(v - mean) / std::abs(mean));
        // Equilibrium of each row: the imbalance is bounded by the residual (1e-8 per element).
        r.checks.push_back({tag + ": max row force deviation / mean", worst, 0.0, 1e-6, false});
        const Moduli lo = body_moduli(sim, "lower", Plane::strain);
        const Moduli up = body_moduli(sim, "upper", Plane::strain);
        // 0.2 %: the far field of each half still feels the interface's lateral mismatch (the
        // reference implementation measured up to 1.4e-3). Only E is checked: ν read from the
        // same non-uniform lateral field is off by up to 3e-3 and is not a property of the law.
        r.checks.push_back({tag + ": lower E/E_h", lo.E / E_ref, 1.0, 2e-3, true});
        r.checks.push_back({tag + ": upper E/E_p", up.E / (ratio * E_ref), 1.0, 2e-3, true});
    }
    return r;
}

/// Pre-cut interface (unbonded pairs across mid-height) loaded through compression, tension and
/// recompression. Each half's grip is frictionless (x free) except one pinned element, so the
/// halves cannot drift apart sideways while separated.
void precut_run(CaseResult& r, double friction) {
    constexpr double eps = 1e-4, nu = 0.3;
    const std::string tag = "mu=" + fmt(friction) + ", ";
    Lattice lat = build_lattice(two_body_column(40, 40));
    Model model =
        Model::make(d_ref, Plane::strain,
                    {{"lower", E_ref, nu, rho_ref}, {"upper", E_ref, nu, rho_ref}}, 0.1, friction);
    Simulation sim(lat, model, 0.8 * model.critical_time_step());
    std::vector<std::size_t> cut;
    for (std::size_t p = 0; p < sim.pr.m; ++p)
        if (sim.pr.interface[p]) {
            sim.pr.bonded[p] = 0;
            cut.push_back(p);
        }
    const auto& bottom = sim.lattice().groups.at("lower.bottom");
    const auto& top = sim.lattice().groups.at("upper.top");
    const double height = sim.el.y_ref[top[0]] - sim.el.y_ref[bottom[0]];
    // Load stage: grips moved to ±ε·height/2 with the interior guessed accordingly.
    auto load = [&](double strain, bool separated) {
        sim.clear_boundaries();
        const Vec2 c = centroid(sim);
        const double nu_eff = nu / (1 - nu);
        for (std::size_t e = 0; e < sim.el.n; ++e) {
            const double X = sim.el.x_ref[e] - c.x, Y = sim.el.y_ref[e] - c.y;
            if (separated) { // unstressed halves, rigidly moved apart
                sim.el.x[e] = sim.el.x_ref[e];
                sim.el.y[e] = sim.el.y_ref[e] + (Y < 0 ? -0.5 : 0.5) * strain * height;
            } else {
                sim.el.x[e] = sim.el.x_ref[e] - nu_eff * strain * X;
                sim.el.y[e] = sim.el.y_ref[e] + strain * Y;
            }
            sim.el.vx[e] = sim.el.vy[e] = sim.el.omega[e] = 0;
        }
        sim.add_boundary({"lower.bottom", Component::y, {}});
        sim.add_boundary({"upper.top", Component::y, {}});
        for (const auto* g : {&bottom, &top}) {
            // Pin the middle element of each grip in x at its current place.
            const int mid = (*g)[g->size() / 2];
            sim.el.x[mid] = sim.el.x_ref[mid];
        }
        sim.compute_forces();
        return relax_patch(sim, eps, 1e-8, 2000000);
    };
    auto count_closed = [&]() {
        int closed = 0;
        for (std::size_t p : cut)
            closed += sim.pr.active(p) ? 1 : 0;
        return closed;
    };
    auto sigma_cut = [&]() {
        std::vector<double> s(cut.size());
        for (std::size_t k = 0; k < cut.size(); ++k)
            s[k] = sim.pr.sigma[cut[k]];
        return s;
    };
    auto check_moduli = [&](const std::string& stage) {
        const Moduli lo = body_moduli(sim, "lower", Plane::strain);
        const Moduli up = body_moduli(sim, "upper", Plane::strain);
        r.checks.push_back({tag + stage + ": lower E/E", lo.E / E_ref, 1.0, 1e-3, true});
        r.checks.push_back({tag + stage + ": upper E/E", up.E / E_ref, 1.0, 1e-3, true});
        r.checks.push_back({tag + stage + ": lower nu", lo.nu, nu, 1e-3, false});
        r.checks.push_back({tag + stage + ": upper nu", up.nu, nu, 1e-3, false});
    };
    const double all = static_cast<double>(cut.size());
    sim.initialize();
    // 1. Compression: every cut face closed, both halves with the input moduli.
    add_relaxation_check(r, tag + "compression", load(-eps, false), 1e-8);
    r.checks.push_back(
        {tag + "compression: closed cut faces / all", count_closed() / all, 1.0, 0.0, false});
    check_moduli("compression");
    const std::vector<double> first = sigma_cut();
    const int cut_row = sim.lattice().row[sim.pr.i[cut[0]]];
    auto cut_force = [&]() { return row_forces(sim)[cut_row]; };
    const double first_force = cut_force();
    // 2. Tension: every face opens and both halves become stress-free.
    add_relaxation_check(r, tag + "tension", load(eps, true), 1e-8);
    r.checks.push_back(
        {tag + "tension: open cut faces / all", (all - count_closed()) / all, 1.0, 0.0, false});
    double el_stress = 0;
    for (std::size_t e = 0; e < sim.el.n; ++e)
        el_stress = std::max(
            {el_stress, std::abs(sim.el.sxx[e]), std::abs(sim.el.syy[e]), std::abs(sim.el.sxy[e])});
    // Stress-free halves, up to the static residual: forces of 1e-8·S·E·ε per element add up
    // over the ~80 rows of a column to ~1e-6 of E·ε; bound 1e-5.
    r.checks.push_back({tag + "tension: max element |stress|/(E*eps)", el_stress / (E_ref * eps),
                        0.0, 1e-5, false});
    // 3. Recompression: all faces close again (no spurious gap), moduli as before.
    add_relaxation_check(r, tag + "recompression", load(-eps, false), 1e-8);
    r.checks.push_back(
        {tag + "recompression: closed cut faces / all", count_closed() / all, 1.0, 0.0, false});
    check_moduli("recompression");
    const std::vector<double> again = sigma_cut();
    double diff = 0, level = 0;
    for (std::size_t k = 0; k < cut.size(); ++k) {
        diff = std::max(diff, std::abs(again[k] - first[k]));
        level = std::max(level, std::abs(first[k]));
    }
    if (friction == 0.0) {
        // Frictionless faces: the static solution is unique, so the reclosed state is the first
        // one up to the relaxation residual (1e-8) and the O(ε) geometric terms of the different
        // approach path (≤ 1e-4 at ε = 1e-4).
        r.checks.push_back({tag + "recompression: max|sigma - sigma_first|/max|sigma_first|",
                            diff / level, 0.0, 1e-3, false});
    } else {
        // With friction the face-by-face state depends on the path (stick/slip history: the
        // extreme face stresses differ by ~10 %, and the faces at ±60° share the load between
        // σ and τ differently), so the reclosed state is compared through what it must share
        // with the first one: the vertical force carried across the cut, fixed by the grip
        // displacement and the halves' stiffness (bound 0.5 %).
        r.checks.push_back({tag + "recompression: force across cut / first",
                            cut_force() / first_force, 1.0, 5e-3, true});
    }
}

CaseResult precut() {
    CaseResult r;
    precut_run(r, 0.0);
    precut_run(r, 0.3);
    return r;
}

// ---------------------------------------------------------------------------------------------
// Stable time step (shared note §7): bisection on the step factor f = Δt/Δt_formula in a
// periodic 20×20 patch started with random velocities and spins (which excite the in-phase spin
// mode that sets the limit). A run is unstable when its kinetic energy grows 100-fold in 3000
// steps; near the limit the growth factor per step is ≈ 1 + 2√(f − 1), so a 0.5 % excess blows
// up within ~50 steps while any stable run keeps its energy bounded.

bool stable_at(double factor, double zeta, double nu, Plane plane) {
    Simulation probe = make_sim(periodic_block(d_ref, 20, 20, true, true),
                                {{"block", E_ref, nu, rho_ref}}, plane, zeta);
    const double dt = factor * probe.model().critical_time_step();
    Simulation sim(probe.lattice(), probe.model(), dt);
    randomize_velocities(sim, 1e-3, 99);
    sim.initialize();
    const double k0 = sim.kinetic_energy();
    for (int s = 0; s < 3000; ++s) {
        sim.step();
        const double k = sim.kinetic_energy();
        if (!std::isfinite(k) || k > 100.0 * k0)
            return false;
    }
    return true;
}

CaseResult stable_step() {
    CaseResult r;
    for (double zeta : {0.0, 0.1, 0.3}) {
        double lo = 0.8, hi = 1.2;
        while (hi - lo > 0.002) {
            const double mid = 0.5 * (lo + hi);
            (stable_at(mid, zeta, 0.3, Plane::strain) ? lo : hi) = mid;
        }
        r.checks.push_back({"zeta=" + fmt(zeta) + ": measured dt_crit / formula", 0.5 * (lo + hi),
                            1.0, 0.02, true});
    }
    return r;
}

CaseResult timed(const std::string& name, CaseResult (*fn)()) {
    const auto t0 = std::chrono::steady_clock::now();
    CaseResult r = fn();
    r.name = name;
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
}

} // namespace

const std::vector<Case>& all_cases() {
    static const std::vector<Case> cases = [] {
        std::vector<Case> v;
        auto add = [&](const char* name, const char* desc, CaseResult (*fn)()) {
            v.push_back({name, desc, [name, fn] { return timed(name, fn); }});
        };
        add("patch.uniaxial", "40x40 patch, uniaxial stress along x and y: E, nu", uniaxial);
        add("patch.shear", "40x40 patch, pure shear (4 grips): G", pure_shear);
        add("waves", "periodic boxes, standing P and S waves: wave speeds", wave_speeds);
        add("objectivity", "rigid rotation and translation, prestressed rotation", rigid_motion);
        add("momentum", "free damped patch: linear and angular momentum", momentum);
        add("energy", "free undamped patch: total energy drift", energy);
        add("bimaterial", "40x80 column, E ratio 0.2 and 10: row forces, moduli", bimaterial);
        add("precut", "pre-cut interface: compression, opening, reclosing", precut);
        add("stable_step", "periodic patch: measured critical time step vs formula", stable_step);
        return v;
    }();
    return cases;
}

CaseResult run_case(const std::string& name) {
    for (const auto& c : all_cases())
        if (c.name == name)
            return c.run();
    throw std::invalid_argument("unknown verification case '" + name + "'");
}

} // namespace mcafrac::verify

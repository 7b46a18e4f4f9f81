#include "static/sla_run.hpp"

#include "app/run_common.hpp"
#include "app/setup.hpp"
#include "io/output.hpp"
#include "static/sla.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;

namespace mcafrac {

namespace {

/// Time at which the explicit run's driven row reaches displacement u (inverse of
/// Motion::displacement, which is monotonic): the time-like column of the quasi-static output.
double time_at(const Motion& m, double u) {
    if (m.velocity <= 0)
        return 0.0;
    const double t_ramp = m.ramp_time;
    if (u >= m.displacement(t_ramp))
        return t_ramp + (u - m.displacement(t_ramp)) / m.velocity;
    double lo = 0, hi = t_ramp;
    for (int k = 0; k < 100; ++k) {
        const double mid = 0.5 * (lo + hi);
        (m.displacement(mid) < u ? lo : hi) = mid;
    }
    return hi;
}

/// Peak resident memory of this process (VmHWM, bytes).
double peak_rss() {
    std::ifstream in("/proc/self/status");
    std::string key;
    while (in >> key) {
        if (key == "VmHWM:") {
            double kb = 0;
            in >> kb;
            return kb * 1024.0;
        }
        std::getline(in, key);
    }
    return 0.0;
}

/// The breaking zone of run.zone = "auto": every element of the driven body, and the elements of
/// the other bodies within `margin` of the box around the interface pairs (the contact).
std::vector<std::uint8_t> breaking_zone(const Simulation& sim, const Experiment& ex,
                                        double margin) {
    const Lattice& lat = sim.lattice();
    const std::size_t n = sim.el.n;
    std::vector<std::uint8_t> zone(n, 0);
    const int driven_body = lat.body.at(std::size_t(lat.groups.at(ex.driven_group).at(0)));
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    for (std::size_t p = 0; p < sim.pr.m; ++p)
        if (sim.pr.interface[p])
            for (const int e : {sim.pr.i[p], sim.pr.j[p]}) {
                x0 = std::min(x0, sim.el.x_ref[e]);
                x1 = std::max(x1, sim.el.x_ref[e]);
                y0 = std::min(y0, sim.el.y_ref[e]);
                y1 = std::max(y1, sim.el.y_ref[e]);
            }
    for (std::size_t e = 0; e < n; ++e) {
        const double dx = std::max({x0 - sim.el.x_ref[e], 0.0, sim.el.x_ref[e] - x1});
        const double dy = std::max({y0 - sim.el.y_ref[e], 0.0, sim.el.y_ref[e] - y1});
        zone[e] = lat.body[e] == driven_body || std::hypot(dx, dy) <= margin;
    }
    return zone;
}

} // namespace

qs::SlaOptions sla_options(const Experiment& ex) {
    const Lattice& lat = ex.sim->lattice();
    qs::SlaOptions o;
    o.driven = ex.driven;
    o.driven_elements = lat.groups.at(ex.driven_group);
    o.support_elements = lat.groups.at(ex.support_group);
    o.rule = ex.sim->fracture();
    return o;
}

int run_quasi_static(const Config& cfg_in, const RunOptions& opt) {
    const auto wall0 = std::chrono::steady_clock::now();
    Experiment ex;
    const Config cfg = begin_run(cfg_in, opt, ex);
    Simulation& sim = *ex.sim;
    const fs::path dir(opt.out_dir);
    std::fprintf(stderr, ", quasi-static solver\n");

    qs::SlaOptions so = sla_options(ex);
    // The breaking zone (docs/quasi_static.md §4.2), grown in place when a pair outside it would
    // break, so that the result is the uncondensed one.
    bool any_interface = false;
    for (std::size_t p = 0; p < sim.pr.m && !any_interface; ++p)
        any_interface = sim.pr.interface[p] != 0;
    bool use_zone = cfg.run.zone == "auto" && any_interface && sim.fracture().enabled();
    double margin = cfg.run.zone_margin > 0 ? cfg.run.zone_margin : 0.5 * ex.contact_width;
    int zone_growths = 0;
    auto zone_for = [&](double mg) {
        std::vector<std::uint8_t> z;
        if (use_zone) {
            z = breaking_zone(sim, ex, mg);
            if (std::count(z.begin(), z.end(), 1) == std::ptrdiff_t(sim.el.n)) {
                use_zone = false; // the zone covers the sample: no condensation
                z.clear();
            }
        }
        return z;
    };
    so.zone = zone_for(margin);
    qs::Sla sla(sim, so);
    auto describe_zone = [&] {
        if (sla.condensation())
            std::fprintf(stderr,
                         "mcafrac: breaking zone of %zu elements (margin %.4g m), condensed "
                         "problem of %lld DOFs\n",
                         sla.zone_elements(), margin, (long long)sla.condensed_dofs());
        else if (zone_growths > 0)
            std::fprintf(stderr, "mcafrac: the breaking zone is the whole sample\n");
    };
    describe_zone();
    // Runs f (a solve or the search for the next break); a pair outside the zone that would
    // break, or an open face outside it that would close, doubles the margin and condenses again
    // at the current state, which is exact (docs/quasi_static.md §4.2).
    auto guarded = [&](auto&& f) {
        bool resolve = false; // after a growth: solve on the new zone (which may grow it again)
        while (true) {
            try {
                if (resolve) {
                    resolve = false;
                    sla.solve();
                }
                return f();
            } catch (const qs::ZoneTooSmall& z) {
                const int i = sim.pr.i[z.pair], j = sim.pr.j[z.pair];
                std::fprintf(stderr,
                             "mcafrac: %s (pair %d-%d at x = %.4g m, y = %.4g m); the zone "
                             "margin grows from %.4g m to %.4g m\n",
                             z.what(), i, j, 0.5 * (sim.el.x_ref[i] + sim.el.x_ref[j]),
                             0.5 * (sim.el.y_ref[i] + sim.el.y_ref[j]), margin, 2 * margin);
                margin *= 2;
                ++zone_growths;
                sla.set_zone(zone_for(margin));
                describe_zone();
                resolve = true;
            }
        }
    };
    const double t_setup =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

    CsvWriter load((dir / "load.csv").string(), load_columns());
    CsvWriter broken((dir / "broken_pairs.csv").string(), broken_pairs_columns());
    PvdSeries element_series((dir / "elements.pvd").string());
    PvdSeries pair_series((dir / "pairs.pvd").string());
    const int frames = cfg.output.snapshots;
    int frame = 0;
    long solves = 0, broken_total = 0;
    const double umax = cfg.run.max_displacement;
    auto snapshot = [&](double u) {
        qs::write_state(sla, u, sim);
        write_frame(dir.string(), sim, time_at(ex.motion, u), cfg.output.pairs, frame,
                    element_series, pair_series);
    };
    // Frames: the unloaded state, the first break, then one each time the displacement passes a
    // multiple of max_displacement/(snapshots − 1), and the last state.
    double next_frame_u = frames > 1 ? umax / (frames - 1) : 2 * umax;
    auto record = [&](double u) {
        const double f = u * sla.force(), s = u * sla.support_force();
        // Linear elastic: the energy is half the work of the driven row (other prescribed
        // displacements are zero).
        load.row({double(solves), time_at(ex.motion, u), u, f, f / ex.contact_width, s, 0.0,
                  0.5 * f * u, double(broken_total)});
    };

    guarded([&] { return sla.solve(); });
    ++solves;
    const double initial_stiffness = sla.force();
    record(0.0);
    if (frames > 0)
        snapshot(0.0);
    // The explicit detachment rule: after bonds have broken, the force stays below
    // detachment_fraction × peak while the driven row moves on by v0 × detachment_hold.
    const double hold_u = ex.motion.velocity * ex.detachment_hold;
    double peak = 0, u_peak = 0, u = 0, first_break_force = NAN;
    std::string stop_reason = "max_displacement";
    std::vector<std::size_t> crit;
    while (true) {
        const double fmax = guarded([&] { return sla.critical(crit); });
        const double u_next = fmax > 0 ? std::max(u, 1.0 / fmax) : INFINITY;
        if (u_next >= umax) {
            u = umax;
            if (umax * sla.force() > peak)
                peak = umax * sla.force(), u_peak = umax;
            record(u);
            break;
        }
        if (u_next > u) { // loading up to the next break (else it is already over-critical)
            u = u_next;
            record(u);
        }
        const double force_before = u * sla.force();
        if (force_before > peak)
            peak = force_before, u_peak = u;
        if (broken_total == 0)
            first_break_force = force_before;
        const bool first = broken_total == 0;
        if (frames > 0 && first) {
            snapshot(u);
        }
        for (const std::size_t p : crit)
            broken.line(
                broken_pair_line(sim, solves, time_at(ex.motion, u), p, u * sla.failure_index(p)));
        sla.break_pairs(crit);
        broken_total += long(crit.size());
        guarded([&] { return sla.solve(); });
        ++solves;
        record(u);
        if (frames > 1 && u >= next_frame_u) {
            snapshot(u);
            while (next_frame_u <= u)
                next_frame_u += umax / (frames - 1);
        }
        if (opt.progress && solves % 100 == 0)
            std::fprintf(stderr, "mcafrac: %ld solves, u = %.4g m, F = %.4g N/m, broken %ld\n",
                         solves, u, u * sla.force(), broken_total);
        if (cfg.run.stop_at_detachment &&
            (sla.interface_open() ||
             (u + hold_u) * sla.force() < cfg.run.detachment_fraction * peak)) {
            stop_reason = "detached";
            break;
        }
    }
    if (frames > 0)
        snapshot(u);

    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    const qs::SolverStats& st = sla.solver_stats();
    nlohmann::ordered_json j;
    j["status"] = "completed";
    j["solver"] = "quasi_static";
    j["config"] = opt.config_name;
    describe_sample(j, sim);
    j["steps"] = solves;
    describe_result(j, ex, cfg, {u, stop_reason, peak, u_peak, broken_total, first_break_force});
    j["initial_stiffness_N_per_m2"] = initial_stiffness; // force per unit displacement
    j["active_set_changes"] = sla.active_set_changes();
    j["active_set_converged"] = sla.active_set_converged();
    j["unconverged_solves"] = sla.unconverged_solves();
    j["active_set_violations"] = sla.active_set_violations();
    j["active_set_holds"] = sla.holds();
    j["active_set_hold_releases"] = sla.hold_releases();
    j["wall_seconds"] = wall;
    j["setup_seconds"] = t_setup;
    j["solver_seconds"] = {{"analyze", st.analyze_s},
                           {"factorize", st.factor_s},
                           {"solve", st.solve_s},
                           {"update", st.update_s},
                           {"factorizations", st.factorizations},
                           {"solves", st.solves},
                           {"rank_one_updates", st.updates}};
    j["sla_seconds"] = {{"operator", sla.times().op},
                        {"operator_applications", sla.times().ops},
                        {"friction", sla.times().friction},
                        {"state", sla.times().state},
                        {"criteria", sla.times().criteria}};
    j["factor_nonzeros"] = st.nnz_factor;
    j["cholmod_peak_bytes"] = st.peak_bytes;
    if (const qs::Condensation* c = sla.condensation()) {
        j["zone"] = {{"elements", sla.zone_elements()},
                     {"margin_m", margin},
                     {"growths", zone_growths},
                     {"condensed_dofs", sla.condensed_dofs()},
                     {"condensed_nonzeros", double(c->schur().row.size())},
                     {"boundary_dofs", c->gamma_size()},
                     {"analyze_seconds", c->analyze_seconds()},
                     {"factorize_seconds", c->factor_seconds()},
                     {"factor_nonzeros", c->nnz_factor()},
                     {"factor_gflop", c->flops() * 1e-9},
                     {"cholmod_peak_bytes", c->peak_bytes()},
                     {"expansions", c->expansions()},
                     {"expand_seconds", c->expand_seconds()}};
    } else {
        j["zone"] = {{"elements", sim.el.n}, {"growths", zone_growths}};
    }
    j["peak_rss_bytes"] = peak_rss();
    write_text_atomic((dir / "summary.json").string(), j.dump(2) + "\n");
    std::printf("strength %.6g Pa (peak force %.6g N/m at displacement %.4g m), %ld broken pairs, "
                "stopped: %s\n",
                peak / ex.contact_width, peak, u_peak, broken_total, stop_reason.c_str());
    std::printf("%ld linear solves, %zu elements, %.1f s wall; outputs in %s\n", solves, sim.el.n,
                wall, opt.out_dir.c_str());
    return 0;
}

} // namespace mcafrac

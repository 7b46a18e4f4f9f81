#include "static/sla_run.hpp"

#include "app/run_common.hpp"
#include "app/setup.hpp"
#include "io/output.hpp"
#include "static/incremental.hpp"
#include "static/sla.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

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

/// summary.json → solver_seconds: the CHOLMOD calls' times and counts.
nlohmann::ordered_json solver_json(const qs::SolverStats& st) {
    return {{"analyze", st.analyze_s},
            {"factorize", st.factor_s},
            {"solve", st.solve_s},
            {"update", st.update_s},
            {"factorizations", st.factorizations},
            {"solves", st.solves},
            {"subset", st.subset_s},
            {"subset_solves", st.subset_solves},
            {"subset_mean_fraction", st.subset_mean_fraction()},
            {"rank_one_updates", st.updates}};
}

/// The body of the driven row (the punch).
int driven_body(const Simulation& sim, const Experiment& ex) {
    const Lattice& lat = sim.lattice();
    return lat.body.at(std::size_t(lat.groups.at(ex.driven_group).at(0)));
}

/// The breaking zone of run.zone = "auto": every element of the driven body, and the elements
/// within `margin` of the contact box.
std::vector<std::uint8_t> breaking_zone(const Simulation& sim, const Experiment& ex,
                                        double margin) {
    const Lattice& lat = sim.lattice();
    const std::size_t n = sim.el.n;
    std::vector<std::uint8_t> zone(n, 0);
    const int driven = driven_body(sim, ex);
    const qs::ContactBox box(sim);
    for (std::size_t e = 0; e < n; ++e)
        zone[e] = lat.body[e] == driven || box.distance(sim.el.x_ref[e], sim.el.y_ref[e]) <= margin;
    return zone;
}

/// The margin after a pair outside the zone was found: doubled, and at least enough to take in
/// both elements of the pair and two more element sizes.
double grown_margin(const Simulation& sim, double margin, std::size_t pair, double d,
                    double factor) {
    const qs::ContactBox box(sim);
    double need = 0;
    for (const int e : {sim.pr.i[pair], sim.pr.j[pair]})
        need = std::max(need, box.distance(sim.el.x_ref[e], sim.el.y_ref[e]));
    return std::max(factor * margin, need + 2 * d);
}

} // namespace

namespace qs {

std::vector<std::uint8_t> inner_zone(const Simulation& sim, const SideMargins& mg) {
    const ContactBox box(sim);
    std::vector<std::uint8_t> zone(sim.el.n, 0);
    for (std::size_t e = 0; e < sim.el.n; ++e)
        zone[e] = mg.contains(box, sim.el.x_ref[e], sim.el.y_ref[e]);
    return zone;
}

SideMargins grown_sides(const Simulation& sim, SideMargins mg, std::size_t pair, double d,
                        double factor) {
    const ContactBox box(sim);
    SideMargins out = mg;
    for (const int e : {sim.pr.i[pair], sim.pr.j[pair]}) {
        double dx, dy;
        int sx, sy;
        SideMargins::beyond(box, sim.el.x_ref[e], sim.el.y_ref[e], dx, sx, dy, sy);
        if (mg.contains(box, sim.el.x_ref[e], sim.el.y_ref[e]))
            continue;
        const double corner = dx > 0 && dy > 0 ? std::sqrt(2.0) : 1.0;
        if (dx > 0)
            out.side[sx] = std::max({out.side[sx], factor * mg.side[sx], corner * (dx + 2 * d)});
        if (dy > 0)
            out.side[sy] = std::max({out.side[sy], factor * mg.side[sy], corner * (dy + 2 * d)});
    }
    return out;
}

} // namespace qs

qs::SlaOptions sla_options(const Experiment& ex) {
    const Lattice& lat = ex.sim->lattice();
    qs::SlaOptions o;
    o.driven = ex.driven;
    o.driven_elements = lat.groups.at(ex.driven_group);
    o.support_elements = lat.groups.at(ex.support_group);
    o.rule = ex.sim->fracture();
    return o;
}

/// run.static_path = "incremental": the event-driven path of static/incremental.hpp with the
/// outputs of the proportional one (docs/quasi_static.md §3.3, §5).
int run_incremental(const Config& cfg, const RunOptions& opt, Experiment& ex,
                    std::chrono::steady_clock::time_point wall0) {
    Simulation& sim = *ex.sim;
    const fs::path dir(opt.out_dir);
    qs::IncrementalPath path(sim, incremental_options(ex));
    const double t_setup =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    const int frames = cfg.output.snapshots;
    const double umax = cfg.run.max_displacement;
    const double hold_u = ex.motion.velocity * ex.detachment_hold;
    CsvWriter load((dir / "load.csv").string(), load_columns());
    CsvWriter broken((dir / "broken_pairs.csv").string(), broken_pairs_columns());
    PvdSeries element_series((dir / "elements.pvd").string());
    PvdSeries pair_series((dir / "pairs.pvd").string());
    int frame = 0;
    long segments = 0, broken_total = 0, zero_segments = 0;
    double peak = 0, u_peak = 0, first_break_force = NAN, below_since = -1;
    std::string stop_reason = "max_displacement";
    auto snapshot = [&] {
        qs::write_static_state(path.model(), path.displacement(), path.state(), path.tensors(), 1.0,
                               sim);
        write_frame(dir.string(), sim, time_at(ex.motion, path.load()), cfg.output.pairs, frame,
                    element_series, pair_series);
    };
    // The elastic energy is not ½FU once friction dissipates: that column is left empty (NaN);
    // summary.json gives the driven row's work.
    auto record = [&](double f, double support) {
        load.row({double(segments), time_at(ex.motion, path.load()), path.load(), f,
                  f / ex.contact_width, support, 0.0, NAN, double(broken_total)});
        if (f > peak)
            peak = f, u_peak = path.load();
    };
    double next_frame_u = frames > 1 ? umax / (frames - 1) : 2 * umax;
    record(path.force(), path.support_force());
    if (frames > 0)
        snapshot();
    while (true) {
        // While the force is below the detachment fraction, load no further than the hold.
        double limit = umax;
        if (cfg.run.stop_at_detachment && below_since >= 0)
            limit = std::min(umax, below_since + hold_u);
        const qs::PathSegment seg = path.advance(limit);
        ++segments;
        zero_segments = seg.length > 0 ? 0 : zero_segments + 1;
        if (zero_segments > 100000)
            throw std::runtime_error("quasi-static incremental path: no progress in 100000 "
                                     "segments at U = " +
                                     std::to_string(path.load()) + " m");
        // The point reached, then (when its events dropped a traction) the state after them.
        record(seg.force_before, seg.support_before);
        if (!seg.broken.empty()) {
            if (broken_total == 0) {
                first_break_force = seg.force_before;
                if (frames > 0)
                    snapshot();
            }
            for (std::size_t k = 0; k < seg.broken.size(); ++k)
                broken.line(broken_pair_line(sim, segments, time_at(ex.motion, path.load()),
                                             seg.broken[k], seg.broken_index[k]));
            broken_total += long(seg.broken.size());
        }
        if (path.force() != seg.force_before)
            record(path.force(), path.support_force());
        if (frames > 1 && path.load() >= next_frame_u) {
            snapshot();
            while (next_frame_u <= path.load())
                next_frame_u += umax / (frames - 1);
        }
        if (opt.progress && segments % 500 == 0)
            std::fprintf(stderr, "mcafrac: %ld segments, u = %.4g m, F = %.4g N/m, broken %ld\n",
                         segments, path.load(), path.force(), broken_total);
        if (path.pending())
            continue;
        if (cfg.run.stop_at_detachment && broken_total > 0) {
            if (path.interface_open()) {
                stop_reason = "detached";
                break;
            }
            if (path.force() < cfg.run.detachment_fraction * peak) {
                if (below_since < 0)
                    below_since = path.load();
                else if (path.load() >= below_since + hold_u * (1 - 1e-12)) {
                    stop_reason = "detached";
                    break;
                }
            } else {
                below_since = -1;
            }
        }
        if (path.load() >= umax)
            break;
    }
    if (frames > 0)
        snapshot();
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    const qs::SolverStats& st = path.solver_stats();
    const qs::IncrementalPath::Counters& c = path.counters();
    nlohmann::ordered_json j;
    j["status"] = "completed";
    j["solver"] = "quasi_static";
    j["static_path"] = "incremental";
    j["config"] = opt.config_name;
    describe_sample(j, sim);
    j["steps"] = segments;
    describe_result(j, ex, cfg,
                    {path.load(), stop_reason, peak, u_peak, broken_total, first_break_force});
    j["initial_stiffness_N_per_m2"] = path.initial_stiffness();
    j["driven_work_J_per_m"] = path.work();
    j["segments"] = c.segments;
    j["release_segments"] = c.releases;
    j["linear_solves"] = c.linear_solves;
    j["gcr_iterations"] = c.iterations;
    j["unconverged_solves"] = c.unconverged;
    j["active_set_changes"] = c.face_changes;
    j["rate_rounds"] = c.rate_rounds;
    j["active_set_violations"] = c.rate_violations;
    j["fragments_released"] = c.fragments;
    j["mechanism_locks"] = c.mechanism_locks;
    j["wall_seconds"] = wall;
    j["setup_seconds"] = t_setup;
    j["solver_seconds"] = solver_json(st);
    j["factor_nonzeros"] = st.nnz_factor;
    j["peak_rss_bytes"] = peak_rss();
    write_text_atomic((dir / "summary.json").string(), j.dump(2) + "\n");
    std::printf("strength %.6g Pa (peak force %.6g N/m at displacement %.4g m), %ld broken pairs, "
                "stopped: %s\n",
                peak / ex.contact_width, peak, u_peak, broken_total, stop_reason.c_str());
    std::printf("%ld path segments (%ld releases), %zu elements, %.1f s wall; outputs in %s\n",
                segments, c.releases, sim.el.n, wall, opt.out_dir.c_str());
    return 0;
}

qs::IncrementalOptions incremental_options(const Experiment& ex) {
    const qs::SlaOptions so = sla_options(ex);
    qs::IncrementalOptions io;
    io.driven = so.driven;
    io.driven_elements = so.driven_elements;
    io.support_elements = so.support_elements;
    io.rule = so.rule;
    io.friction = ex.sim->model().friction;
    return io;
}

int run_quasi_static(const Config& cfg_in, const RunOptions& opt) {
    const auto wall0 = std::chrono::steady_clock::now();
    Experiment ex;
    const Config cfg = begin_run(cfg_in, opt, ex);
    Simulation& sim = *ex.sim;
    const fs::path dir(opt.out_dir);
    std::fprintf(stderr, ", quasi-static solver%s\n",
                 cfg.run.static_path == "incremental" ? ", incremental path" : "");
    if (cfg.run.static_path == "incremental")
        return run_incremental(cfg, opt, ex, wall0);

    qs::SlaOptions so = sla_options(ex);
    // The breaking zone (docs/quasi_static.md §4.2) and inside it the inner zone (§4.3), grown in
    // place when a pair outside them would break, so that the result is the uncondensed one.
    bool any_interface = false;
    for (std::size_t p = 0; p < sim.pr.m && !any_interface; ++p)
        any_interface = sim.pr.interface[p] != 0;
    bool use_zone = cfg.run.zone != "all" && any_interface && sim.fracture().enabled();
    // Automatic: half the contact width (docs/quasi_static.md §4.2).
    double margin = cfg.run.zone_margin > 0 ? cfg.run.zone_margin : 0.5 * ex.contact_width;
    bool use_inner = use_zone && cfg.run.zone == "auto";
    const double d = cfg.geometry.element_size;
    // Automatic: a quarter of the zone's margin, and at least four elements.
    qs::SideMargins inner_margin(cfg.run.inner_zone_margin > 0 ? cfg.run.inner_zone_margin
                                                               : std::max(0.25 * margin, 4 * d));
    int zone_growths = 0, inner_growths = 0;
    auto zone_for = [&](double mg) {
        std::vector<std::uint8_t> z;
        if (use_zone) {
            z = breaking_zone(sim, ex, mg);
            if (std::count(z.begin(), z.end(), 1) == std::ptrdiff_t(sim.el.n)) {
                use_zone = use_inner = false; // the zone covers the sample: no condensation
                z.clear();
            }
        }
        return z;
    };
    // True when an element of the inner zone `z` outside the driven body (which the breaking
    // zone holds whole) lies farther than `edge` from the contact box.
    auto reaches_zone_edge = [&](const std::vector<std::uint8_t>& z, double edge) {
        const Lattice& lat = sim.lattice();
        const int driven = driven_body(sim, ex);
        const qs::ContactBox box(sim);
        for (std::size_t e = 0; e < z.size(); ++e)
            if (z[e] && lat.body[e] != driven &&
                box.distance(sim.el.x_ref[e], sim.el.y_ref[e]) > edge)
                return true;
        return false;
    };
    // Empty once it would cover the zone (Sla then keeps one level).
    auto inner_for = [&](const qs::SideMargins& mg) {
        std::vector<std::uint8_t> z;
        if (use_inner)
            z = inner_zone(sim, mg);
        return z;
    };
    so.check_batch = cfg.run.zone_check_batch;
    so.zone_warning = cfg.run.zone_warning;
    so.blas_threads = cfg.run.blas_threads;
    const std::vector<std::uint8_t> bonded0 = sim.pr.bonded; // write_state changes them
    std::unique_ptr<qs::Sla> sla_ptr;
    const int frames = cfg.output.snapshots;
    const double umax = cfg.run.max_displacement;
    // The explicit detachment rule: after bonds have broken, the force stays below
    // detachment_fraction × peak while the driven row moves on by v0 × detachment_hold.
    const double hold_u = ex.motion.velocity * ex.detachment_hold;
    long solves = 0, broken_total = 0;
    double peak = 0, u_peak = 0, u = 0, first_break_force = NAN, initial_stiffness = 0;
    double t_setup = 0;
    // Equilibrium diagnostic (docs/quasi_static.md §8): |support − driven force| of the load
    // rows (N/m), the largest and that of the row with the largest force.
    double gap_max = 0, gap_at_peak = 0, row_peak = 0;
    int restarts = 0;
    std::string stop_reason;
    // A pair outside the zone found by a deferred check (SlaOptions::check_batch) after later
    // breaks were decided without it: the run starts again with a larger zone (exact, like the
    // growth in place; docs/quasi_static.md §4.4).
    for (;;) {
        try {
            sim.pr.bonded = bonded0;
            so.zone = zone_for(margin);
            so.inner_zone = inner_for(inner_margin);
            sla_ptr.reset();
            sla_ptr = std::make_unique<qs::Sla>(sim, so);
            qs::Sla& sla = *sla_ptr;
            if (use_inner && !sla.inner_condensation())
                use_inner = false; // the inner zone is the zone
            // The zone (with `outer`) and the inner zone, on stderr.
            auto describe_zone = [&](bool outer = true) {
                if (outer && sla.condensation())
                    std::fprintf(
                        stderr,
                        "mcafrac: breaking zone of %zu elements (margin %.4g m), condensed "
                        "problem of %lld DOFs\n",
                        sla.zone_elements(), margin, (long long)sla.condensed_dofs());
                else if (outer && zone_growths > 0)
                    std::fprintf(stderr, "mcafrac: the breaking zone is the whole sample\n");
                if (sla.inner_condensation())
                    std::fprintf(stderr,
                                 "mcafrac: inner zone of %zu elements (margins %.4g m left, %.4g m "
                                 "right, %.4g m below, %.4g m above), problem of %lld DOFs\n",
                                 sla.inner_elements(), inner_margin.side[0], inner_margin.side[1],
                                 inner_margin.side[2], inner_margin.side[3],
                                 (long long)sla.inner_dofs());
            };
            describe_zone();
            // Load rows wait for the support reaction of their solve (known once it is checked).
            struct Row {
                long solution;
                std::vector<double> values; ///< the support column is filled in later
            };
            std::vector<Row> rows;
            // Runs f (a solve, the search for the next break, a check); a pair outside the inner
            // zone (or the zone) that would break, or an open face outside it that would close,
            // grows the margin and condenses again at the current state, which is exact
            // (docs/quasi_static.md §4.2–4.3). A late one (found by a deferred check after later
            // breaks) goes on to the restart below.
            auto guarded = [&](auto&& f) {
                bool resolve =
                    false; // after a growth: solve on the new zone (which may grow it again)
                while (true) {
                    try {
                        if (resolve) {
                            resolve = false;
                            const long replaced = sla.solution_id();
                            sla.solve();
                            // The same state solved again on the grown zone: rows of the
                            // replaced solve take this one's support reaction.
                            for (Row& r : rows)
                                if (r.solution == replaced)
                                    r.solution = sla.solution_id();
                        }
                        return f();
                    } catch (const qs::ZoneTooSmall& z) {
                        if (z.late)
                            throw; // the run starts again (below)
                        const int i = sim.pr.i[z.pair], j = sim.pr.j[z.pair];
                        const bool inner = z.inner && use_inner;
                        const double mid_x = 0.5 * (sim.el.x_ref[i] + sim.el.x_ref[j]),
                                     mid_y = 0.5 * (sim.el.y_ref[i] + sim.el.y_ref[j]);
                        // The zone ×2 (a growth factorises the whole sample again), the inner
                        // zone ×1.5 on the sides the pair lies beyond (a factorisation of the
                        // zone's size, a few seconds, against every later solve on a larger
                        // factor).
                        if (inner) {
                            const qs::SideMargins grown =
                                grown_sides(sim, inner_margin, z.pair, d, 1.5);
                            std::fprintf(stderr,
                                         "mcafrac: %s (pair %d-%d at x = %.4g m, y = %.4g m); the "
                                         "inner zone margins grow from %.4g/%.4g/%.4g/%.4g m "
                                         "(left/right/below/above) to %.4g/%.4g/%.4g/%.4g m\n",
                                         z.what(), i, j, mid_x, mid_y, inner_margin.side[0],
                                         inner_margin.side[1], inner_margin.side[2],
                                         inner_margin.side[3], grown.side[0], grown.side[1],
                                         grown.side[2], grown.side[3]);
                            inner_margin = grown;
                        } else {
                            const double grown = grown_margin(sim, margin, z.pair, d, 2.0);
                            std::fprintf(stderr,
                                         "mcafrac: %s (pair %d-%d at x = %.4g m, y = %.4g m); the "
                                         "zone margin grows from %.4g m to %.4g m\n",
                                         z.what(), i, j, mid_x, mid_y, margin, grown);
                            margin = grown;
                        }
                        // The inner zone reaching the breaking zone's edge means the damage
                        // does: the zone grows too, now (once every solve so far is checked: a
                        // violation among them is late, a restart), not when a later check
                        // finds a pair outside it critical, after the breaks since.
                        bool outer = !inner;
                        if (inner && reaches_zone_edge(inner_for(inner_margin), margin - 2 * d)) {
                            try {
                                sla.check();
                            } catch (const qs::ZoneTooSmall& late) {
                                if (late.late)
                                    throw;
                            }
                            const double grown =
                                std::max(2 * margin, inner_margin.largest() + 2 * d);
                            std::fprintf(stderr,
                                         "mcafrac: the inner zone reaches the breaking zone's "
                                         "edge; the zone margin grows from %.4g m to %.4g m\n",
                                         margin, grown);
                            margin = grown;
                            outer = true;
                        }
                        if (inner)
                            ++inner_growths;
                        if (outer) {
                            ++zone_growths;
                            const std::vector<std::uint8_t> z1 = zone_for(margin);
                            sla.set_zone(z1, z1.empty() ? std::vector<std::uint8_t>{}
                                                        : inner_for(inner_margin));
                        } else {
                            sla.set_inner_zone(inner_for(inner_margin));
                        }
                        if (use_inner && !sla.inner_condensation())
                            use_inner = false;
                        describe_zone(outer);
                        resolve = true;
                    }
                }
            };
            t_setup =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

            CsvWriter load((dir / "load.csv").string(), load_columns());
            CsvWriter broken((dir / "broken_pairs.csv").string(), broken_pairs_columns());
            PvdSeries element_series((dir / "elements.pvd").string());
            PvdSeries pair_series((dir / "pairs.pvd").string());
            int frame = 0;
            solves = broken_total = 0;
            peak = u_peak = u = 0;
            gap_max = gap_at_peak = row_peak = 0;
            first_break_force = NAN;
            stop_reason = "max_displacement";
            auto snapshot = [&](double at) {
                guarded([&] { sla.check(); }); // the full state
                qs::write_state(sla, at, sim);
                write_frame(dir.string(), sim, time_at(ex.motion, at), cfg.output.pairs, frame,
                            element_series, pair_series);
            };
            // Frames: the unloaded state, the first break, then one each time the displacement
            // passes a multiple of max_displacement/(snapshots − 1), and the last state.
            double next_frame_u = frames > 1 ? umax / (frames - 1) : 2 * umax;
            std::map<long, double> support_of; // solution id → unit support force
            auto flush_rows = [&] {
                for (const auto& [id, f] : sla.take_checked_supports())
                    support_of[id] = f;
                std::size_t done = 0;
                for (Row& r : rows) {
                    const auto it = support_of.find(r.solution);
                    if (it == support_of.end())
                        break;
                    r.values[5] = r.values[2] * it->second;
                    const double gap = std::abs(r.values[5] - r.values[3]);
                    gap_max = std::max(gap_max, gap);
                    if (r.values[3] > row_peak)
                        row_peak = r.values[3], gap_at_peak = gap;
                    load.row(r.values);
                    ++done;
                }
                rows.erase(rows.begin(), rows.begin() + std::ptrdiff_t(done));
                // Later rows belong to the pending solves or later ones.
                const long keep = rows.empty() ? sla.solution_id() : rows.front().solution;
                support_of.erase(support_of.begin(), support_of.lower_bound(keep));
            };
            auto record = [&](double at) {
                const double f = at * sla.force();
                // Linear elastic: the energy is half the work of the driven row (other prescribed
                // displacements are zero).
                rows.push_back(
                    {sla.solution_id(),
                     {double(solves), time_at(ex.motion, at), at, f, f / ex.contact_width, NAN, 0.0,
                      0.5 * f * at, double(broken_total)}});
                flush_rows();
            };

            guarded([&] { return sla.solve(); });
            ++solves;
            initial_stiffness = sla.force();
            record(0.0);
            if (frames > 0)
                snapshot(0.0);
            std::vector<std::size_t> crit;
            while (true) {
                const double fmax = guarded([&] { return sla.critical(crit); });
                flush_rows();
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
                    broken.line(broken_pair_line(sim, solves, time_at(ex.motion, u), p,
                                                 u * sla.failure_index(p)));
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
                    std::fprintf(stderr,
                                 "mcafrac: %ld solves, u = %.4g m, F = %.4g N/m, broken %ld\n",
                                 solves, u, u * sla.force(), broken_total);
                if (opt.progress && solves % 100 == 0 && std::getenv("MCAFRAC_QS_DEBUG")) {
                    const qs::SolverStats& s1 = sla.solver_stats();
                    std::fprintf(
                        stderr,
                        "qs: %.1f s: %ld T solves %.1f s, %ld subset solves %.1f s (%.2f "
                        "of the factor), %ld factorisations %.1f s, updates %.1f s\n",
                        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0)
                            .count(),
                        s1.solves, s1.solve_s, s1.subset_solves, s1.subset_s,
                        s1.subset_mean_fraction(), s1.factorizations, s1.factor_s, s1.update_s);
                }
                if (cfg.run.stop_at_detachment &&
                    (sla.interface_open() ||
                     (u + hold_u) * sla.force() < cfg.run.detachment_fraction * peak)) {
                    stop_reason = "detached";
                    break;
                }
            }
            if (frames > 0)
                snapshot(u);
            guarded([&] { sla.check(); }); // the pending solves, before the result is taken
            flush_rows();
            if (!rows.empty())
                throw std::logic_error("quasi-static run: load rows without a checked solve");

            break;
        } catch (const qs::ZoneTooSmall& z) {
            if (!z.late)
                throw;
            const int i = sim.pr.i[z.pair], j = sim.pr.j[z.pair];
            const double grown = grown_margin(sim, margin, z.pair, d, 2.0);
            std::fprintf(stderr,
                         "mcafrac: %s (pair %d-%d at x = %.4g m, y = %.4g m), found by a "
                         "deferred check; the zone margin grows from %.4g m to %.4g m and the "
                         "run starts again\n",
                         z.what(), i, j, 0.5 * (sim.el.x_ref[i] + sim.el.x_ref[j]),
                         0.5 * (sim.el.y_ref[i] + sim.el.y_ref[j]), margin, grown);
            margin = grown;
            ++zone_growths;
            ++restarts;
            use_inner = use_zone && cfg.run.zone == "auto";
        }
    }
    qs::Sla& sla = *sla_ptr;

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
    j["drift_refactorizations"] = sla.drift_refactorizations();
    // Friction-driven mechanisms (docs/quasi_static.md §3.4).
    j["mechanism_sticks"] = sla.mechanism_sticks();
    j["mechanism_opens"] = sla.mechanism_opens();
    j["mechanisms_unresolved"] = sla.mechanisms_unresolved();
    // Support reaction against driven force: equal in a static equilibrium up to the share the
    // regularisation takes (a constant fraction, 3e-5 at 0.125 mm); more is a mechanism.
    j["equilibrium_gap_max_fraction"] = row_peak > 0 ? gap_max / row_peak : 0.0;
    j["equilibrium_gap_at_peak_fraction"] = row_peak > 0 ? gap_at_peak / row_peak : 0.0;
    j["active_set_violations"] = sla.active_set_violations();
    j["active_set_holds"] = sla.holds();
    j["active_set_hold_releases"] = sla.hold_releases();
    j["warm_starts"] = sla.warm_starts();
    j["wall_seconds"] = wall;
    j["setup_seconds"] = t_setup;
    j["solver_seconds"] = solver_json(st);
    j["sla_seconds"] = {
        {"operator", sla.times().op},           {"operator_applications", sla.times().ops},
        {"friction", sla.times().friction},     {"state", sla.times().state},
        {"criteria", sla.times().criteria},     {"check", sla.times().check},
        {"check_wait", sla.times().check_wait}, {"inner_expand", sla.times().inner_expand}};
    j["factor_nonzeros"] = st.nnz_factor;
    j["cholmod_peak_bytes"] = st.peak_bytes;
    if (const qs::Condensation* c = sla.condensation()) {
        j["zone"] = {{"elements", sla.zone_elements()},
                     {"margin_m", margin},
                     {"growths", zone_growths},
                     {"restarts", restarts},
                     {"check_batch", so.check_batch},
                     {"checks_beside_solves", sla.checks_beside()},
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
        if (const qs::Condensation* ci = sla.inner_condensation())
            j["zone"]["inner"] = {{"elements", sla.inner_elements()},
                                  {"margin_m", inner_margin.largest()},
                                  {"margins_m",
                                   {{"left", inner_margin.side[0]},
                                    {"right", inner_margin.side[1]},
                                    {"below", inner_margin.side[2]},
                                    {"above", inner_margin.side[3]}}},
                                  {"growths", inner_growths},
                                  {"dofs", sla.inner_dofs()},
                                  {"boundary_dofs", ci->gamma_size()},
                                  {"analyze_seconds", ci->analyze_seconds()},
                                  {"factorize_seconds", ci->factor_seconds()},
                                  {"factor_nonzeros", ci->nnz_factor()},
                                  {"expand_seconds", ci->expand_seconds()}};
        else
            j["zone"]["inner"] = {{"growths", inner_growths}};
    } else {
        j["zone"] = {{"elements", sim.el.n}, {"growths", zone_growths}, {"restarts", restarts}};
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

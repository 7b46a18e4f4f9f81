#include "app/run.hpp"

#include "app/run_common.hpp"
#include "app/setup.hpp"
#include "app/signals.hpp"
#include "io/checkpoint.hpp"
#include "io/file.hpp"
#include "io/output.hpp"
#include "io/progress.hpp"
#include "static/sla_run.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>

namespace fs = std::filesystem;

namespace mcafrac {

namespace {

/// The state arrays of a checkpoint must come with the constants that the configuration
/// builds: same counts, topology, masses, materials, bodies, constraints, reference positions.
void check_constants(const Checkpoint& ck, const Simulation& sim, const std::string& name) {
    const ElementStore &a = ck.el, &b = sim.el;
    const PairStore &p = ck.pr, &q = sim.pr;
    const bool same = a.n == b.n && p.m == q.m && a.mass == b.mass && a.inertia == b.inertia &&
                      a.material == b.material && a.body == b.body &&
                      a.prescribed == b.prescribed && a.x_ref == b.x_ref && a.y_ref == b.y_ref &&
                      p.i == q.i && p.j == q.j && p.interface == q.interface && p.eta == q.eta;
    if (!same)
        throw CheckpointError(name + ": its elements and pairs (" + std::to_string(a.n) + ", " +
                              std::to_string(p.m) +
                              ") do not match the sample its configuration "
                              "builds (" +
                              std::to_string(b.n) + ", " + std::to_string(q.m) + ")");
}

/// Runs `cfg_in` from the start, or from checkpoint `ck` (then cfg_in is the checkpoint's
/// resolved configuration and the outputs in opt.out_dir are continued).
int run_from(const Config& cfg_in, const RunOptions& opt, Checkpoint* ck) {
    const auto wall0 = std::chrono::steady_clock::now();
    StopSignals signals; // a signal during the set-up stops the run after its first step
    Experiment ex =
        build_experiment(cfg_in, opt.force); // may throw ConfigError: nothing written yet
    Simulation& sim = *ex.sim;
    const fs::path dir(opt.out_dir);
    const std::string ck_name = (dir / checkpoint_file).string();

    // The resolved configuration holds the values actually used, so that re-running it
    // reproduces this run exactly.
    const Config cfg = resolved_config(cfg_in, ex);
    const std::string resolved = to_toml(cfg);
    if (ck) {
        if (resolved != ck->config_text)
            throw CheckpointError(ck_name + ": its configuration does not resolve to itself in "
                                            "this build (written by another version?)");
        check_constants(*ck, sim, ck_name);
    } else {
        prepare_directory(opt.out_dir);
        write_text_atomic((dir / "config.resolved.toml").string(), resolved);
    }

    const Lattice& lat = sim.lattice();
    const long load_every = std::max(1L, ex.total_steps / std::max(1, cfg.output.load_rows));
    const int frames = cfg.output.snapshots;
    // A resumed run keeps the rows up to the checkpoint and appends after them.
    auto open_csv = [&](const char* name, const std::vector<std::string>& columns,
                        std::uint64_t bytes, std::uint64_t rows) {
        const std::string path = (dir / name).string();
        if (!ck)
            return std::make_unique<CsvWriter>(path, columns);
        try {
            return std::make_unique<CsvWriter>(path, columns.size(), bytes, rows);
        } catch (const std::runtime_error& e) {
            throw CheckpointError(e.what());
        }
    };
    const auto load = open_csv("load.csv", load_columns(), ck ? ck->loop.load_bytes : 0,
                               ck ? ck->loop.load_rows : 0);
    const auto broken = open_csv("broken_pairs.csv", broken_pairs_columns(),
                                 ck ? ck->loop.broken_bytes : 0, ck ? ck->loop.broken_rows : 0);
    PvdSeries element_series((dir / "elements.pvd").string());
    PvdSeries pair_series((dir / "pairs.pvd").string());
    int frame = 0;
    // The steps do not store σ̄, the occupancy and the committed geometry r, n (setup.cpp:
    // set_store_fields(false)); every output that reads them and the checkpoint bring them up
    // to date first (Simulation::update_fields, a no-op when they are).
    auto snapshot = [&]() {
        sim.update_fields();
        write_frame(opt.out_dir, sim, sim.time(), cfg.output.pairs, frame, element_series,
                    pair_series);
    };
    auto frame_due = [&](long step) {
        if (frames <= 0)
            return false;
        if (frames == 1)
            return step == ex.total_steps;
        // Frames k = 0 … frames−1 at steps round(k·total/(frames−1)).
        const double spacing = double(ex.total_steps) / (frames - 1);
        const long k = std::lround(step / spacing);
        return std::lround(k * spacing) == step;
    };

    auto log_breaks = [&]() {
        for (const BreakEvent& b : sim.last_breaks())
            broken->line(broken_pair_line(sim, sim.steps(), sim.time(), b.pair, b.index));
    };

    // Records before the first break, for the quasi-static check: kinetic, elastic, top and
    // bottom forces.
    std::vector<std::array<double, 4>> pre_break;
    auto record = [&]() {
        sim.update_fields(); // elastic_energy reads the occupancy
        const double force = component(sim.reaction(ex.driven_group), ex.driven);
        const double support = -component(sim.reaction(ex.support_group), ex.driven);
        const double u = ex.motion.displacement(sim.time());
        const double ke = sim.kinetic_energy(), w = sim.elastic_energy();
        if (sim.broken_pairs() == 0)
            pre_break.push_back({ke, w, force, support});
        load->row({double(sim.steps()), sim.time(), u, force, force / ex.contact_width, support, ke,
                   w, double(sim.broken_pairs())});
    };

    double c_p_max = 0;
    for (const auto& c : sim.model().constants)
        c_p_max = std::max(c_p_max, c.c_p);
    const double speed_limit = 0.1 * c_p_max; // a strain of order 0.1: far beyond small strain

    print_sample(opt.config_name, sim);
    std::fprintf(stderr, ", dt = %.4g s (%.2f of critical), %ld steps\n", sim.time_step(),
                 sim.time_step() / ex.critical_time_step, ex.total_steps);

    LoadMonitor monitor(cfg.run.detachment_fraction, ex.detachment_hold);
    bool profile_written = false;
    double wall_before = 0; // wall time of the sessions before a resume
    if (ck) {
        // Restore: the stores (constants checked equal above), the counters, the loop state.
        // The reference path's work arrays stay as this Simulation sized them.
        auto r_new = std::move(sim.pr.r_new), nx_new = std::move(sim.pr.nx_new),
             ny_new = std::move(sim.pr.ny_new);
        sim.el = std::move(ck->el);
        sim.pr = std::move(ck->pr);
        sim.pr.r_new = std::move(r_new), sim.pr.nx_new = std::move(nx_new);
        sim.pr.ny_new = std::move(ny_new);
        PhaseTimers timers;
        for (int p = 0; p < static_cast<int>(Phase::count); ++p)
            if (static_cast<std::size_t>(p) < ck->phase_seconds.size())
                timers.set_seconds(Phase(p), ck->phase_seconds[p]);
        sim.restore(ck->time, ck->steps, ck->broken_total, timers);
        const RunLoopState& l = ck->loop;
        monitor.restore({l.peak, l.u_peak, l.low_since, l.first_break, l.detached});
        profile_written = l.profile_written;
        frame = static_cast<int>(l.frame);
        element_series.restore(l.element_frames);
        if (cfg.output.pairs)
            pair_series.restore(l.pair_frames);
        pre_break = l.pre_break;
        wall_before = ck->wall_seconds;
        std::fprintf(stderr, "mcafrac: resuming %s from step %ld (t = %.6g s)\n",
                     opt.out_dir.c_str(), sim.steps(), sim.time());
    } else {
        sim.initialize();
        record();
        if (frame_due(0))
            snapshot();
    }
    auto wall_now = [&]() {
        return wall_before +
               std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    };
    // Checkpoint at the end of a step: the CSV files are synced first so that the row counts
    // and sizes it records are on disk. The stores are moved into the Checkpoint and back (no
    // copy of the large arrays).
    Checkpoint out;
    auto save_checkpoint = [&]() {
        sim.update_fields();
        load->sync();
        broken->sync();
        out.config_text = resolved;
        out.config_name = opt.config_name;
        out.time = sim.time();
        out.steps = sim.steps();
        out.broken_total = sim.broken_pairs();
        out.wall_seconds = wall_now();
        out.phase_seconds.clear();
        for (int p = 0; p < static_cast<int>(Phase::count); ++p)
            out.phase_seconds.push_back(sim.timers().seconds(Phase(p)));
        const LoadMonitor::State m = monitor.state();
        out.loop = {m.peak,
                    m.u_peak,
                    m.low_since,
                    m.first_break,
                    m.detached,
                    profile_written,
                    frame,
                    element_series.entries(),
                    pair_series.entries(),
                    pre_break,
                    load->bytes(),
                    load->rows(),
                    broken->bytes(),
                    broken->rows()};
        std::swap(out.el, sim.el);
        std::swap(out.pr, sim.pr);
        try {
            write_checkpoint(opt.out_dir, out);
        } catch (...) {
            std::swap(out.el, sim.el);
            std::swap(out.pr, sim.pr);
            throw;
        }
        std::swap(out.el, sim.el);
        std::swap(out.pr, sim.pr);
    };
    const long checkpoint_every = cfg.run.checkpoint_every;
    const double checkpoint_interval = cfg.run.checkpoint_interval;
    auto last_checkpoint = std::chrono::steady_clock::now();
    auto checkpoint_due = [&](long s) {
        if (checkpoint_every > 0 && s % checkpoint_every == 0)
            return true;
        return checkpoint_interval > 0 &&
               std::chrono::duration<double>(std::chrono::steady_clock::now() - last_checkpoint)
                       .count() >= checkpoint_interval;
    };
    int stopped_by = 0; // signal number when interrupted
    Progress progress(ex.total_steps, "steps", opt.progress);
    progress.set_start(sim.steps());
    int status = 0;
    std::string failure, stop_reason = "max_displacement";
    // Stress profile along the support body's surface row (paper Figs. 4–5).
    auto write_profile = [&](const std::string& path, double nominal) {
        sim.update_fields();
        std::vector<int> row = lat.groups.at(ex.support_body + ".top");
        std::sort(row.begin(), row.end(), [&](int a, int b) { return sim.el.x[a] < sim.el.x[b]; });
        CsvWriter csv(path, {"x_m", "von_mises_Pa", "sigma_xx_Pa", "sigma_yy_Pa", "sigma_xy_Pa",
                             "sigma_zz_Pa", "nominal_stress_Pa", "broken_pairs"});
        for (const int e : row) {
            const Stress st{sim.el.sxx[e], sim.el.syy[e], sim.el.sxy[e], sim.el.szz[e]};
            csv.row({sim.el.x_ref[e], st.von_mises(), st.xx, st.yy, st.xy, st.zz, nominal,
                     double(sim.broken_pairs())});
        }
    };
    for (long s = sim.steps() + 1; s <= ex.total_steps; ++s) {
        sim.step();
        log_breaks();
        const double force = component(sim.reaction(ex.driven_group), ex.driven);
        monitor.update(sim.time(), force, ex.motion.displacement(sim.time()), sim.broken_pairs());
        if (!profile_written && cfg.output.profile_stress > 0 &&
            force / ex.contact_width >= cfg.output.profile_stress) {
            write_profile((dir / "profile.csv").string(), force / ex.contact_width);
            profile_written = true;
        }
        bool last = s == ex.total_steps;
        if (cfg.run.stop_at_detachment && monitor.detached()) {
            last = true;
            stop_reason = "detached";
        }
        if (s % load_every == 0 || last)
            record();
        if (frame_due(s) || (last && s != ex.total_steps && frames > 0))
            snapshot();
        if (s % 100 == 0 || last) {
            const int bad = sim.find_blow_up(speed_limit);
            if (bad >= 0) {
                char buf[256];
                std::snprintf(buf, sizeof buf,
                              "numerical blow-up at step %ld (t = %.6g s): element %d (body '%s', "
                              "row %d, column %d) has speed %.3g m/s or a non-finite state",
                              s, sim.time(), bad, lat.body_names[sim.el.body[bad]].c_str(),
                              lat.row[bad], lat.column[bad],
                              std::hypot(sim.el.vx[bad], sim.el.vy[bad]));
                failure = buf;
                status = 1;
                stop_reason = "blow-up";
                sim.update_fields();
                write_vtu((dir / "vtu" / "blowup_elements.vtu").string(), element_grid(sim));
                break;
            }
            char extra[96];
            std::snprintf(extra, sizeof extra, "F = %.4g N/m, broken %ld", force,
                          sim.broken_pairs());
            progress.update(s, extra);
        }
        if (last)
            break;
        if (StopSignals::pending() != 0) {
            stopped_by = StopSignals::pending();
            save_checkpoint();
            stop_reason = "interrupted";
            break;
        }
        if (checkpoint_due(s)) {
            save_checkpoint();
            last_checkpoint = std::chrono::steady_clock::now();
        }
    }
    if (status == 0 && stopped_by == 0)
        progress.finish(sim.steps());
    // Quasi-static check (shared note §8): kinetic ≪ elastic energy, and the driven and the
    // supported rows carry the same force, over the loading stage before the first break. Only
    // records with at least a quarter of the last pre-break elastic energy count, so that the
    // start-up transient does not dominate.
    double max_ke_ratio = 0, max_mismatch = 0;
    if (!pre_break.empty()) {
        const double w_last = pre_break.back()[1];
        for (const auto& [ke, w, top, bottom] : pre_break)
            if (w > 0 && w >= 0.25 * w_last) {
                max_ke_ratio = std::max(max_ke_ratio, ke / w);
                max_mismatch = std::max(max_mismatch, std::abs(top - bottom) / std::abs(top));
            }
    }
    const bool quasi_static = max_ke_ratio < 0.01 && max_mismatch < 0.01;
    if (!quasi_static && stopped_by == 0)
        std::fprintf(stderr,
                     "mcafrac: warning: the loading is not quasi-static before the first break "
                     "(kinetic/elastic energy up to %.3g, top/bottom force mismatch up to %.3g; "
                     "both should stay below 0.01): lower loading.velocity\n",
                     max_ke_ratio, max_mismatch);

    const double peak = monitor.peak(), u_at_peak = monitor.displacement_at_peak();
    const double wall = wall_now();
    nlohmann::ordered_json j;
    j["status"] = status != 0 ? "failed" : (stopped_by != 0 ? "interrupted" : "completed");
    if (status != 0)
        j["error"] = failure;
    if (stopped_by != 0) {
        j["signal"] = StopSignals::name(stopped_by);
        j["checkpoint"] = checkpoint_file;
    }
    j["solver"] = "explicit";
    j["config"] = opt.config_name;
    describe_sample(j, sim);
    j["steps"] = sim.steps();
    j["time_step_s"] = sim.time_step();
    j["critical_time_step_s"] = ex.critical_time_step;
    j["end_time_s"] = sim.time();
    describe_result(j, ex, cfg,
                    {ex.motion.displacement(sim.time()), stop_reason, peak, u_at_peak,
                     sim.broken_pairs(), monitor.first_break_force()});
    j["max_kinetic_to_elastic_before_break"] = max_ke_ratio;
    j["max_reaction_mismatch_before_break"] = max_mismatch;
    j["quasi_static"] = quasi_static;
    j["wall_seconds"] = wall;
    j["element_steps_per_second"] = wall > 0 ? double(sim.el.n) * sim.steps() / wall : 0.0;
    for (int p = 0; p < static_cast<int>(Phase::count); ++p)
        j["phase_seconds"][std::string(phase_names[p])] = sim.timers().seconds(Phase(p));
    write_text_atomic((dir / "summary.json").string(), j.dump(2) + "\n");

    if (stopped_by != 0) {
        std::fprintf(stderr,
                     "mcafrac: interrupted (%s) after step %ld; checkpoint written: continue "
                     "with `mcafrac run --resume %s`\n",
                     StopSignals::name(stopped_by), sim.steps(), opt.out_dir.c_str());
        return 128 + stopped_by;
    }
    // A finished run (completed or failed) has nothing to resume.
    std::error_code ec;
    fs::remove(dir / checkpoint_file, ec);
    fs::remove(dir / checkpoint_previous_file, ec);
    if (status != 0) {
        std::fprintf(stderr, "mcafrac: error: %s\n", failure.c_str());
        return status;
    }
    std::printf("strength %.6g Pa (peak force %.6g N/m at displacement %.4g m), %ld broken pairs, "
                "stopped: %s\n",
                peak / ex.contact_width, peak, u_at_peak, sim.broken_pairs(), stop_reason.c_str());
    std::printf("%ld steps, %zu elements, %.1f s wall; outputs in %s\n", sim.steps(), sim.el.n,
                wall, opt.out_dir.c_str());
    return 0;
}

} // namespace

int run_experiment(const Config& cfg, const RunOptions& opt) {
    if (cfg.run.solver == "quasi_static")
        return run_quasi_static(cfg, opt);
    return run_from(cfg, opt, nullptr);
}

int resume_experiment(const std::string& dir, RunOptions opt) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
        throw ConfigError("--resume", "'" + dir + "' is not a run directory (no such directory)");
    check_writable(dir, "--resume");
    // The last checkpoint, or the one before it when the last is missing or damaged.
    const std::string last = (fs::path(dir) / checkpoint_file).string();
    const std::string previous = (fs::path(dir) / checkpoint_previous_file).string();
    Checkpoint ck;
    try {
        ck = read_checkpoint(last);
    } catch (const CheckpointError& e) {
        if (!fs::exists(previous, ec))
            throw;
        ck = read_checkpoint(previous);
        std::fprintf(stderr, "mcafrac: warning: %s; using %s\n", e.what(), previous.c_str());
    }
    const std::string resolved_path = (fs::path(dir) / "config.resolved.toml").string();
    std::string resolved;
    try {
        resolved = read_file(resolved_path);
    } catch (const std::runtime_error& e) {
        throw CheckpointError(resolved_path + ": missing or unreadable, needed to check the "
                                              "checkpoint");
    }
    if (config_hash(resolved) != config_hash(ck.config_text)) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%016llx, not %016llx",
                      static_cast<unsigned long long>(config_hash(ck.config_text)),
                      static_cast<unsigned long long>(config_hash(resolved)));
        throw CheckpointError(last + ": written for another configuration than " + resolved_path +
                              " (config hash " + buf + ")");
    }
    const Config cfg = parse_config(ck.config_text, {}, last);
    opt.out_dir = dir;
    opt.config_name = ck.config_name;
    opt.progress = opt.progress && cfg.output.progress;
    return run_from(cfg, opt, &ck);
}

} // namespace mcafrac

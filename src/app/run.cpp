#include "app/run.hpp"

#include "app/setup.hpp"
#include "io/output.hpp"
#include "io/progress.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

namespace fs = std::filesystem;

namespace mcafrac {

namespace {

double component(const Reaction& r, Component c) {
    return c == Component::x ? r.fx : (c == Component::y ? r.fy : r.torque);
}

/// Creates `dir` and removes the outputs of an earlier run in it.
void prepare_directory(const std::string& dir) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir))
        throw ConfigError("--out", "cannot create output directory '" + dir + "': " + ec.message());
    const std::string probe = dir + "/.mcafrac-write-test";
    if (std::FILE* f = std::fopen(probe.c_str(), "w"))
        std::fclose(f), fs::remove(probe, ec);
    else
        throw ConfigError("--out", "output directory '" + dir + "' is not writable");
    for (const char* name :
         {"load.csv", "summary.json", "config.resolved.toml", "elements.pvd", "pairs.pvd"})
        fs::remove(fs::path(dir) / name, ec);
    fs::remove_all(fs::path(dir) / "vtu", ec);
    fs::create_directories(fs::path(dir) / "vtu", ec);
}

} // namespace

int run_experiment(const Config& cfg_in, const RunOptions& opt) {
    const auto wall0 = std::chrono::steady_clock::now();
    Experiment ex = build_experiment(cfg_in); // may throw ConfigError: nothing written yet
    prepare_directory(opt.out_dir);
    Simulation& sim = *ex.sim;
    const fs::path dir(opt.out_dir);

    // The resolved configuration holds the values actually used, so that re-running it
    // reproduces this run exactly.
    Config cfg = cfg_in;
    cfg.loading.velocity = ex.motion.velocity;
    cfg.loading.ramp_time = ex.motion.ramp_time;
    write_text_atomic((dir / "config.resolved.toml").string(), to_toml(cfg));

    const Lattice& lat = sim.lattice();
    std::fprintf(stderr, "mcafrac: %s: %zu elements (", opt.config_name.c_str(), sim.el.n);
    for (std::size_t b = 0; b < lat.body_names.size(); ++b)
        std::fprintf(stderr, "%s%s %zu in %d rows", b ? ", " : "", lat.body_names[b].c_str(),
                     lat.count_in_body(int(b)), lat.rows_in_body(int(b)));
    std::fprintf(stderr, "), %zu pairs, dt = %.4g s (%.2f of critical), %ld steps\n", sim.pr.m,
                 sim.time_step(), sim.time_step() / ex.critical_time_step, ex.total_steps);

    const long load_every = std::max(1L, ex.total_steps / std::max(1, cfg.output.load_rows));
    const int frames = cfg.output.snapshots;
    CsvWriter load((dir / "load.csv").string(),
                   {"step", "time_s", "displacement_m", "force_N_per_m", "nominal_stress_Pa",
                    "support_force_N_per_m", "kinetic_energy_J_per_m", "elastic_energy_J_per_m",
                    "broken_pairs"});
    PvdSeries element_series((dir / "elements.pvd").string());
    PvdSeries pair_series((dir / "pairs.pvd").string());
    int frame = 0;
    auto snapshot = [&]() {
        char name[64];
        std::snprintf(name, sizeof name, "%s_%06d.vtu", "elements", frame);
        write_vtu((dir / "vtu" / name).string(), element_grid(sim));
        element_series.add(sim.time(), std::string("vtu/") + name);
        if (cfg.output.pairs) {
            std::snprintf(name, sizeof name, "%s_%06d.vtu", "pairs", frame);
            write_vtu((dir / "vtu" / name).string(), pair_grid(sim));
            pair_series.add(sim.time(), std::string("vtu/") + name);
        }
        ++frame;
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

    double peak = -std::numeric_limits<double>::infinity(), u_at_peak = 0;
    auto record = [&]() {
        const double force = component(sim.reaction(ex.driven_group), ex.driven);
        const double support = -component(sim.reaction(ex.support_group), ex.driven);
        const double u = ex.motion.displacement(sim.time());
        load.row({double(sim.steps()), sim.time(), u, force, force / ex.contact_width, support,
                  sim.kinetic_energy(), sim.elastic_energy(), 0.0});
    };

    double c_p_max = 0;
    for (const auto& c : sim.model().constants)
        c_p_max = std::max(c_p_max, c.c_p);
    const double speed_limit = 0.1 * c_p_max; // a strain of order 0.1: far beyond small strain

    sim.initialize();
    record();
    if (frame_due(0))
        snapshot();
    Progress progress(ex.total_steps, "steps", opt.progress);
    int status = 0;
    std::string failure;
    for (long s = 1; s <= ex.total_steps; ++s) {
        sim.step();
        const double force = component(sim.reaction(ex.driven_group), ex.driven);
        if (force > peak) {
            peak = force;
            u_at_peak = ex.motion.displacement(sim.time());
        }
        if (s % load_every == 0 || s == ex.total_steps)
            record();
        if (frame_due(s))
            snapshot();
        if (s % 100 == 0 || s == ex.total_steps) {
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
                write_vtu((dir / "vtu" / "blowup_elements.vtu").string(), element_grid(sim));
                break;
            }
            char extra[64];
            std::snprintf(extra, sizeof extra, "F = %.4g N/m", force);
            progress.update(s, extra);
        }
    }
    if (status == 0)
        progress.finish();

    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    nlohmann::ordered_json j;
    j["status"] = status == 0 ? "completed" : "failed";
    if (status != 0)
        j["error"] = failure;
    j["config"] = opt.config_name;
    j["elements"] = sim.el.n;
    for (std::size_t b = 0; b < lat.body_names.size(); ++b) {
        j["elements_per_body"][lat.body_names[b]] = lat.count_in_body(int(b));
        j["rows_per_body"][lat.body_names[b]] = lat.rows_in_body(int(b));
    }
    std::size_t interface_pairs = 0;
    for (std::size_t p = 0; p < sim.pr.m; ++p)
        interface_pairs += sim.pr.interface[p];
    j["pairs"] = sim.pr.m;
    j["interface_pairs"] = interface_pairs;
    j["steps"] = sim.steps();
    j["time_step_s"] = sim.time_step();
    j["critical_time_step_s"] = ex.critical_time_step;
    j["end_time_s"] = sim.time();
    j["final_displacement_m"] = ex.motion.displacement(sim.time());
    j["loading_velocity_m_per_s"] = ex.motion.velocity;
    j["ramp_time_s"] = ex.motion.ramp_time;
    j["peak_force_N_per_m"] = peak;
    j["peak_nominal_stress_Pa"] = peak / ex.contact_width;
    j["displacement_at_peak_m"] = u_at_peak;
    j["wall_seconds"] = wall;
    j["element_steps_per_second"] = wall > 0 ? double(sim.el.n) * sim.steps() / wall : 0.0;
    for (int p = 0; p < static_cast<int>(Phase::count); ++p)
        j["phase_seconds"][std::string(phase_names[p])] = sim.timers().seconds(Phase(p));
    write_text_atomic((dir / "summary.json").string(), j.dump(2) + "\n");

    if (status != 0) {
        std::fprintf(stderr, "mcafrac: error: %s\n", failure.c_str());
        return status;
    }
    std::printf("peak force %.6g N/m, peak nominal stress %.6g Pa at displacement %.4g m\n", peak,
                peak / ex.contact_width, u_at_peak);
    std::printf("%ld steps, %zu elements, %.1f s wall; outputs in %s\n", sim.steps(), sim.el.n,
                wall, opt.out_dir.c_str());
    return 0;
}

} // namespace mcafrac

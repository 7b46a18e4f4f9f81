#include "app/run.hpp"

#include "app/run_common.hpp"
#include "app/setup.hpp"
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

namespace fs = std::filesystem;

namespace mcafrac {

int run_experiment(const Config& cfg_in, const RunOptions& opt) {
    if (cfg_in.run.solver == "quasi_static")
        return run_quasi_static(cfg_in, opt);
    const auto wall0 = std::chrono::steady_clock::now();
    Experiment ex;
    const Config cfg = begin_run(cfg_in, opt, ex);
    Simulation& sim = *ex.sim;
    const fs::path dir(opt.out_dir);
    const Lattice& lat = sim.lattice();
    std::fprintf(stderr, ", dt = %.4g s (%.2f of critical), %ld steps\n", sim.time_step(),
                 sim.time_step() / ex.critical_time_step, ex.total_steps);

    const long load_every = std::max(1L, ex.total_steps / std::max(1, cfg.output.load_rows));
    const int frames = cfg.output.snapshots;
    CsvWriter load((dir / "load.csv").string(), load_columns());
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

    CsvWriter broken((dir / "broken_pairs.csv").string(), broken_pairs_columns());
    auto log_breaks = [&]() {
        for (const BreakEvent& b : sim.last_breaks())
            broken.line(broken_pair_line(sim, sim.steps(), sim.time(), b.pair, b.index));
    };

    // Records before the first break, for the quasi-static check: kinetic, elastic, top and
    // bottom forces.
    std::vector<std::array<double, 4>> pre_break;
    auto record = [&]() {
        const double force = component(sim.reaction(ex.driven_group), ex.driven);
        const double support = -component(sim.reaction(ex.support_group), ex.driven);
        const double u = ex.motion.displacement(sim.time());
        const double ke = sim.kinetic_energy(), w = sim.elastic_energy();
        if (sim.broken_pairs() == 0)
            pre_break.push_back({ke, w, force, support});
        load.row({double(sim.steps()), sim.time(), u, force, force / ex.contact_width, support, ke,
                  w, double(sim.broken_pairs())});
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
    std::string failure, stop_reason = "max_displacement";
    // Stress profile along the support body's surface row (paper Figs. 4–5).
    bool profile_written = false;
    auto write_profile = [&](const std::string& path, double nominal) {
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
    LoadMonitor monitor(cfg.run.detachment_fraction, ex.detachment_hold);
    for (long s = 1; s <= ex.total_steps; ++s) {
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
    }
    if (status == 0)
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
    if (!quasi_static)
        std::fprintf(stderr,
                     "mcafrac: warning: the loading is not quasi-static before the first break "
                     "(kinetic/elastic energy up to %.3g, top/bottom force mismatch up to %.3g; "
                     "both should stay below 0.01): lower loading.velocity\n",
                     max_ke_ratio, max_mismatch);

    const double peak = monitor.peak(), u_at_peak = monitor.displacement_at_peak();
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    nlohmann::ordered_json j;
    j["status"] = status == 0 ? "completed" : "failed";
    if (status != 0)
        j["error"] = failure;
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

} // namespace mcafrac

#include "app/run_common.hpp"

#include "io/checkpoint.hpp"
#include "io/config.hpp"
#include "io/output.hpp"

#include <cstdio>
#include <filesystem>

namespace fs = std::filesystem;

namespace mcafrac {

double component(const Reaction& r, Component c) {
    return c == Component::x ? r.fx : (c == Component::y ? r.fy : r.torque);
}

void check_writable(const std::string& dir, const std::string& option) {
    std::error_code ec;
    const std::string probe = dir + "/.mcafrac-write-test";
    if (std::FILE* f = std::fopen(probe.c_str(), "w"))
        std::fclose(f), fs::remove(probe, ec);
    else
        throw ConfigError(option, "output directory '" + dir + "' is not writable");
}

void prepare_directory(const std::string& dir) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir))
        throw ConfigError("--out", "cannot create output directory '" + dir + "': " + ec.message());
    check_writable(dir, "--out");
    for (const char* name :
         {"load.csv", "summary.json", "config.resolved.toml", "elements.pvd", "pairs.pvd",
          "broken_pairs.csv", "profile.csv", checkpoint_file, checkpoint_previous_file})
        fs::remove(fs::path(dir) / name, ec);
    fs::remove_all(fs::path(dir) / "vtu", ec);
    fs::create_directories(fs::path(dir) / "vtu", ec);
}

std::vector<std::string> load_columns() {
    return {"step",
            "time_s",
            "displacement_m",
            "force_N_per_m",
            "nominal_stress_Pa",
            "support_force_N_per_m",
            "kinetic_energy_J_per_m",
            "elastic_energy_J_per_m",
            "broken_pairs"};
}

std::vector<std::string> broken_pairs_columns() {
    return {"step", "time_s", "i", "j", "x_m", "y_m", "criterion_value", "kind"};
}

std::string broken_pair_line(const Simulation& sim, long step, double time, std::size_t p,
                             double f) {
    const int i = sim.pr.i[p], j = sim.pr.j[p];
    char buf[256];
    std::snprintf(buf, sizeof buf, "%ld,%.10g,%d,%d,%.10g,%.10g,%.10g,%s", step, time, i, j,
                  0.5 * (sim.el.x[i] + sim.el.x[j]), 0.5 * (sim.el.y[i] + sim.el.y[j]), f,
                  sim.pr.interface[p] ? "interface" : "bulk");
    return buf;
}

void describe_sample(nlohmann::ordered_json& j, const Simulation& sim) {
    const Lattice& lat = sim.lattice();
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
}

void write_frame(const std::string& dir, const Simulation& sim, double t, bool pairs, int& frame,
                 PvdSeries& elements, PvdSeries& pair_series) {
    char name[64];
    std::snprintf(name, sizeof name, "elements_%06d.vtu", frame);
    write_vtu((fs::path(dir) / "vtu" / name).string(), element_grid(sim));
    elements.add(t, std::string("vtu/") + name);
    if (pairs) {
        std::snprintf(name, sizeof name, "pairs_%06d.vtu", frame);
        write_vtu((fs::path(dir) / "vtu" / name).string(), pair_grid(sim));
        pair_series.add(t, std::string("vtu/") + name);
    }
    ++frame;
}

void print_sample(const std::string& name, const Simulation& sim) {
    const Lattice& lat = sim.lattice();
    std::fprintf(stderr, "mcafrac: %s: %zu elements (", name.c_str(), sim.el.n);
    for (std::size_t b = 0; b < lat.body_names.size(); ++b)
        std::fprintf(stderr, "%s%s %zu in %d rows", b ? ", " : "", lat.body_names[b].c_str(),
                     lat.count_in_body(int(b)), lat.rows_in_body(int(b)));
    std::fprintf(stderr, "), %zu pairs", sim.pr.m);
}

void describe_result(nlohmann::ordered_json& j, const Experiment& ex, const Config& cfg,
                     const RunResult& r) {
    j["final_displacement_m"] = r.final_displacement;
    j["loading_velocity_m_per_s"] = ex.motion.velocity;
    j["ramp_time_s"] = ex.motion.ramp_time;
    j["stop_reason"] = r.stop_reason;
    j["peak_force_N_per_m"] = r.peak;
    j["peak_nominal_stress_Pa"] = r.peak / ex.contact_width;
    j["strength_Pa"] = r.peak / ex.contact_width;
    j["displacement_at_peak_m"] = r.displacement_at_peak;
    j["broken_pairs"] = r.broken;
    if (r.broken > 0)
        j["initiation_stress_Pa"] = r.first_break_force / ex.contact_width;
    j["criterion"] = cfg.fracture.criterion;
    j["threshold_factor"] = ex.threshold_factor;
}

Config resolved_config(const Config& cfg_in, const Experiment& ex) {
    Config cfg = cfg_in;
    cfg.loading.velocity = ex.motion.velocity;
    cfg.loading.ramp_time = ex.motion.ramp_time;
    return cfg;
}

Config begin_run(const Config& cfg_in, const RunOptions& opt, Experiment& ex) {
    ex = build_experiment(cfg_in, opt.force); // may throw ConfigError: nothing written yet
    prepare_directory(opt.out_dir);
    const Config cfg = resolved_config(cfg_in, ex);
    write_text_atomic((fs::path(opt.out_dir) / "config.resolved.toml").string(), to_toml(cfg));
    print_sample(opt.config_name, *ex.sim);
    return cfg;
}

} // namespace mcafrac

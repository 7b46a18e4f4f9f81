// mcafrac command-line interface: `mcafrac run`, `mcafrac verify`.
// Exit codes: 0 success, 1 run failure, 2 bad input.
#include "app/run.hpp"
#include "io/checkpoint.hpp"
#include "io/config.hpp"
#include "study/corner.hpp"
#include "study/study.hpp"
#include "verify/cases.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <unistd.h>

namespace {

constexpr int exit_bad_input = 2;
constexpr int exit_failure = 1;

int do_run(const std::string& config_path, const std::vector<std::string>& sets,
           std::string out_dir, bool quiet, bool force, const std::string& resume_dir) {
    using namespace mcafrac;
    try {
        if (!resume_dir.empty()) {
            // The configuration comes from the checkpoint (and must match the directory's).
            if (!config_path.empty() || !sets.empty() || !out_dir.empty())
                throw ConfigError("--resume", "takes the configuration and the output directory "
                                              "from the run directory; do not also give a "
                                              "config file, --set or -o");
            RunOptions opt;
            opt.progress = !quiet;
            opt.force = force;
            return resume_experiment(resume_dir, opt);
        }
        if (config_path.empty())
            throw ConfigError("run", "a configuration file (or --resume DIR) is required");
        const Config cfg = load_config(config_path, sets);
        if (out_dir.empty())
            out_dir = "output/" + std::filesystem::path(config_path).stem().string();
        RunOptions opt;
        opt.out_dir = out_dir;
        opt.config_name = config_path;
        opt.progress = !quiet && cfg.output.progress;
        opt.force = force;
        return run_experiment(cfg, opt);
    } catch (const ConfigError& e) {
        std::fprintf(stderr, "mcafrac: error: %s\n", e.what());
        return exit_bad_input;
    } catch (const CheckpointError& e) {
        std::fprintf(stderr, "mcafrac: error: %s\n", e.what());
        return exit_bad_input;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "mcafrac: run failed: %s\n", e.what());
        return exit_failure;
    }
}

int do_study(const std::string& study_path, std::string out_dir, int jobs, bool quiet) {
    using namespace mcafrac;
    try {
        const study::StudySpec spec = study::load_study(study_path);
        if (out_dir.empty())
            out_dir = "output/" + std::filesystem::path(study_path).stem().string();
        study::StudyOptions opt;
        opt.out_dir = out_dir;
        opt.jobs = jobs;
        opt.progress = !quiet;
        opt.executable = std::filesystem::read_symlink("/proc/self/exe").string();
        opt.report_script = std::string(MCAFRAC_SOURCE_DIR) + "/scripts/study_report.py";
        if (const char* s = std::getenv("MCAFRAC_REPORT_SCRIPT"))
            opt.report_script = s;
        return study::run_study(spec, opt);
    } catch (const ConfigError& e) {
        std::fprintf(stderr, "mcafrac: error: %s\n", e.what());
        return exit_bad_input;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "mcafrac: study failed: %s\n", e.what());
        return exit_failure;
    }
}

int do_corner(double e, double theta, double nu_p, double nu_h) {
    std::printf("%s", mcafrac::corner::corner_report(e, theta, nu_p, nu_h).c_str());
    return 0;
}

int do_verify(const std::string& json_path, const std::vector<std::string>& only, bool list) {
    using namespace mcafrac::verify;
    if (list) {
        for (const auto& c : all_cases())
            std::printf("%-16s %s\n", c.name.c_str(), c.description.c_str());
        return 0;
    }
    nlohmann::ordered_json report = nlohmann::ordered_json::array();
    int failed = 0, checks = 0, cases = 0;
    for (const auto& c : all_cases()) {
        if (!only.empty() && std::find(only.begin(), only.end(), c.name) == only.end())
            continue;
        const CaseResult r = c.run();
        ++cases;
        std::printf("%s %s  (%.1f s)  %s\n", r.passed() ? "PASS" : "FAIL", r.name.c_str(),
                    r.seconds, c.description.c_str());
        std::printf("  %-78s %14s %10s %10s %9s\n", "quantity", "measured", "expected", "error",
                    "tolerance");
        nlohmann::ordered_json jc;
        jc["case"] = r.name;
        jc["passed"] = r.passed();
        jc["seconds"] = r.seconds;
        for (const auto& k : r.checks) {
            ++checks;
            failed += k.passed() ? 0 : 1;
            std::printf("  %-78s %14.8g %10.4g %10.3g %9.2g%s%s\n", k.quantity.c_str(), k.measured,
                        k.expected, k.error(), k.tolerance, k.relative ? " rel" : " abs",
                        k.passed() ? "" : "  <-- FAIL");
            jc["checks"].push_back({{"quantity", k.quantity},
                                    {"measured", k.measured},
                                    {"expected", k.expected},
                                    {"error", k.error()},
                                    {"tolerance", k.tolerance},
                                    {"relative", k.relative},
                                    {"passed", k.passed()}});
        }
        report.push_back(jc);
        std::fflush(stdout);
    }
    if (cases == 0) {
        std::fprintf(stderr, "mcafrac: error: no verification case matches\n");
        return exit_bad_input;
    }
    std::printf("verify: %d cases, %d checks, %d passed, %d failed\n", cases, checks,
                checks - failed, failed);
    if (!json_path.empty()) {
        std::ofstream out(json_path);
        out << report.dump(2) << "\n";
        if (!out) {
            std::fprintf(stderr, "mcafrac: error: cannot write %s\n", json_path.c_str());
            return exit_failure;
        }
    }
    return failed == 0 ? 0 : exit_failure;
}

} // namespace

int main(int argc, char** argv) {
    CLI::App app{"mcafrac: 2D Movable Cellular Automaton simulations of deformation and fracture "
                 "of elastic solids, with a mesh-dependent fracture criterion."};
    app.require_subcommand(1);
    app.set_version_flag("--version", std::string("mcafrac 0.1.0 (config version ") +
                                          std::to_string(mcafrac::config_version) + ")");

    std::string config_path, out_dir;
    std::vector<std::string> sets;
    bool quiet = false;
    CLI::App* run = app.add_subcommand("run", "run a simulation described by a TOML config");
    run->add_option("config", config_path, "configuration file (TOML)");
    run->add_option("--set", sets, "override a config key: --set geometry.element_size=1e-3")
        ->type_name("KEY=VALUE");
    run->add_option("-o,--out", out_dir, "output directory (default: output/<config name>)");
    run->add_flag("-q,--quiet", quiet, "no progress display");
    bool force = false;
    run->add_flag("--force", force, "run even if the memory estimate exceeds the available memory");
    std::string resume_dir;
    run->add_option("--resume", resume_dir,
                    "continue the interrupted run in DIR from its checkpoint (bit-identical "
                    "results)")
        ->type_name("DIR");

    std::string json_path;
    std::vector<std::string> only;
    bool list = false;
    CLI::App* verify = app.add_subcommand(
        "verify", "run the verification cases and print measured vs expected values");
    verify->add_option("--json", json_path, "also write the results as JSON to FILE")
        ->type_name("FILE");
    verify->add_option("--case", only, "run only this case (repeatable)")->type_name("NAME");
    verify->add_flag("--list", list, "list the cases and exit");

    std::string study_path, study_out;
    int jobs = 0;
    bool study_quiet = false;
    CLI::App* study = app.add_subcommand(
        "study", "run a size study (strength vs element size, fits, mesh-dependent rerun, report)");
    study->add_option("study", study_path, "study file (TOML)")->required();
    study->add_option("-o,--out", study_out, "study directory (default: output/<study name>)");
    study->add_option("-j,--jobs", jobs, "parallel runs (default: number of cores)")
        ->check(CLI::NonNegativeNumber);
    study->add_flag("-q,--quiet", study_quiet, "no progress display");

    double corner_e = 1.0, corner_theta = 90.0, nu_p = 0.3, nu_h = 0.3;
    CLI::App* corner = app.add_subcommand(
        "corner", "stress-singularity exponents at the punch corner (Rao Eqs. 10-11, bonded "
                  "Williams/Bogy corner)");
    corner->add_option("--e", corner_e, "stiffness ratio E_punch / E_half_space")
        ->check(CLI::PositiveNumber);
    corner->add_option("--theta", corner_theta, "punch corner angle in degrees (Rao, Eq. 10)")
        ->check(CLI::Range(1.0, 179.0));
    corner->add_option("--nu-punch", nu_p, "Poisson ratio of the punch")
        ->check(CLI::Range(-0.99, 0.49));
    corner->add_option("--nu-half-space", nu_h, "Poisson ratio of the half-space")
        ->check(CLI::Range(-0.99, 0.49));

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int code = app.exit(e);
        return code == 0 ? 0 : exit_bad_input;
    }
    if (*run)
        return do_run(config_path, sets, out_dir, quiet, force, resume_dir);
    if (*study)
        return do_study(study_path, study_out, jobs, study_quiet);
    if (*corner)
        return do_corner(corner_e, corner_theta, nu_p, nu_h);
    return do_verify(json_path, only, list);
}

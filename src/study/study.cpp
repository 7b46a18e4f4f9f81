#include "study/study.hpp"

#include "app/signals.hpp"
#include "core/criteria.hpp"
#include "io/checkpoint.hpp"
#include "io/config.hpp"
#include "io/file.hpp"
#include "io/output.hpp"
#include "io/progress.hpp"
#include "study/corner.hpp"
#include "study/fit.hpp"

#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <set>
#include <spawn.h>
#include <sstream>
#include <sys/wait.h>
#include <thread>
#include <tuple>
#include <unistd.h>

extern char** environ;

namespace fs = std::filesystem;

namespace mcafrac::study {

namespace {

/// Wall-time interval of the checkpoints of a study's runs (s).
constexpr double study_checkpoint_seconds = 120;

// ---------------------------------------------------------------------------------------------
// Study file

std::string fmt(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.10g", v);
    return buf;
}

/// A TOML scalar as the text of a --set value.
std::string scalar_text(const toml::node& n, const std::string& key) {
    if (auto s = n.value<std::string>())
        return "\"" + *s + "\"";
    if (n.is_boolean())
        return *n.value<bool>() ? "true" : "false";
    if (n.is_integer())
        return std::to_string(*n.value<std::int64_t>());
    if (n.is_floating_point()) {
        char buf[40];
        std::snprintf(buf, sizeof buf, "%.17g", *n.value<double>());
        std::string t = buf;
        if (t.find_first_of(".en") == std::string::npos)
            t += ".0";
        return t;
    }
    throw ConfigError(key, "must be a string, number or boolean");
}

std::vector<double> number_list(const toml::table& t, const std::string& name,
                                const std::string& key, bool required) {
    const toml::node* n = t.get(name);
    if (!n) {
        if (required)
            throw ConfigError(key, "is required (a list of numbers)");
        return {};
    }
    const toml::array* a = n->as_array();
    if (!a || a->empty())
        throw ConfigError(key, "must be a non-empty list of numbers");
    std::vector<double> out;
    for (const auto& v : *a) {
        auto x = v.value<double>();
        if (!x || !std::isfinite(*x) || *x <= 0)
            throw ConfigError(key, "every entry must be a positive number");
        out.push_back(*x);
    }
    return out;
}

void check_keys(const toml::table& t, const std::string& prefix,
                const std::set<std::string>& known) {
    for (const auto& [k, v] : t) {
        (void)v;
        const std::string name(k.str());
        if (!known.count(name)) {
            std::string list;
            for (const auto& s : known)
                list += (list.empty() ? "" : ", ") + s;
            throw ConfigError(prefix + name, "unknown key (known: " + list + ")");
        }
    }
}

double positive(const toml::table& t, const std::string& name, const std::string& key,
                double fallback) {
    const toml::node* n = t.get(name);
    if (!n)
        return fallback;
    auto x = n->value<double>();
    if (!x || !std::isfinite(*x) || *x < 0)
        throw ConfigError(key, "must be a non-negative number");
    return *x;
}

// ---------------------------------------------------------------------------------------------
// Runs

struct RunSpec {
    std::string name;
    std::string mode;
    double e = 1, d = 0, lambda = 0;
    bool mesh = false;
    std::vector<std::string> sets;
    double weight = 1; ///< relative cost ∝ d⁻³ (elements × steps)
};

struct RunResult {
    bool ok = false;
    double strength = 0, wall = 0, factor = 1;
    double u_peak = 0; ///< displacement at the peak force (m)
    long broken = 0;
    bool scaled = false; ///< derived from another run by exact scaling (not run)
};

std::string run_name(const std::string& mode, double e, double d, bool mesh) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%s_e%g_d%gmm%s", mode.c_str(), e, d * 1e3, mesh ? "_mesh" : "");
    return buf;
}

std::string args_text(const RunSpec& r, const std::string& base) {
    std::string t = "run " + base + "\n";
    for (const auto& s : r.sets)
        t += "--set " + s + "\n";
    return t;
}

/// The content of a file, or "" when it is missing or unreadable (an unfinished run's
/// directory may lack any of its files).
std::string read_text(const fs::path& p) {
    try {
        return read_file(p.string());
    } catch (const std::runtime_error&) {
        return {};
    }
}

/// An interrupted run of exactly these arguments that left a checkpoint to resume from.
bool resumable(const fs::path& dir, const std::string& args) {
    std::error_code ec;
    return read_text(dir / "study_args.txt") == args &&
           (fs::exists(dir / checkpoint_file, ec) ||
            fs::exists(dir / checkpoint_previous_file, ec));
}

/// A finished run: its summary says "completed" and it was run with exactly these arguments.
bool reusable(const fs::path& dir, const std::string& args) {
    if (!fs::exists(dir / "summary.json") || read_text(dir / "study_args.txt") != args)
        return false;
    try {
        const auto j = nlohmann::json::parse(read_text(dir / "summary.json"));
        return j.value("status", "") == "completed";
    } catch (const std::exception&) {
        return false;
    }
}

RunResult read_result(const fs::path& dir) {
    RunResult r;
    try {
        const auto j = nlohmann::json::parse(read_text(dir / "summary.json"));
        r.ok = j.value("status", "") == "completed";
        r.strength = j.value("strength_Pa", 0.0);
        r.wall = j.value("wall_seconds", 0.0);
        r.broken = j.value("broken_pairs", 0L);
        r.factor = j.value("threshold_factor", 1.0);
        r.u_peak = j.value("displacement_at_peak_m", 0.0);
    } catch (const std::exception&) {
        r.ok = false;
    }
    return r;
}

/// Runs every spec not already finished, at most `jobs` at a time, each as
/// `executable run base --set … -q -o DIR/runs/<name>` with its output in log.txt.
/// Returns the names of the runs that failed.
std::vector<std::string> execute(const std::vector<RunSpec>& runs, const StudySpec& spec,
                                 const StudyOptions& opt, Progress& progress, double& done_weight,
                                 int& done_runs, int total_runs) {
    const fs::path root = fs::path(opt.out_dir) / "runs";
    std::vector<std::string> failed;
    std::map<pid_t, const RunSpec*> running;
    const int threads = std::max(1u, std::thread::hardware_concurrency());
    const int jobs = opt.jobs > 0 ? opt.jobs : threads;
    const std::string omp = "OMP_NUM_THREADS=" + std::to_string(std::max(1, threads / jobs));
    std::vector<std::string> env_store;
    for (char** e = environ; *e; ++e)
        if (std::strncmp(*e, "OMP_NUM_THREADS=", 16) != 0)
            env_store.push_back(*e);
    env_store.push_back(omp);
    std::vector<char*> envp;
    for (auto& s : env_store)
        envp.push_back(s.data());
    envp.push_back(nullptr);

    auto report = [&]() {
        char extra[64];
        std::snprintf(extra, sizeof extra, "runs %d/%d", done_runs, total_runs);
        progress.update(static_cast<long>(done_weight), extra);
    };
    // A stop signal is forwarded once to the running runs (each in its own process group, so a
    // terminal's Ctrl-C reaches them only through here): they checkpoint and exit, and the
    // next `mcafrac study` resumes them.
    bool forwarded = false;
    auto finish_one = [&]() {
        int status = 0;
        const pid_t pid = waitpid(-1, &status, 0);
        if (StopSignals::pending() != 0 && !forwarded) {
            forwarded = true;
            for (const auto& [child, spec_of_child] : running)
                kill(child, StopSignals::pending());
        }
        if (pid <= 0)
            return;
        const RunSpec* r = running.at(pid);
        running.erase(pid);
        const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
        if (!ok && StopSignals::pending() != 0) {
            std::fprintf(stderr, "mcafrac study: run %s interrupted (resumed by the next study)\n",
                         r->name.c_str());
            return;
        }
        if (!ok) {
            failed.push_back(r->name);
            std::fprintf(stderr, "mcafrac study: run %s failed (see %s)\n", r->name.c_str(),
                         (root / r->name / "log.txt").c_str());
        }
        done_weight += r->weight;
        ++done_runs;
        report();
    };

    for (const RunSpec& r : runs) {
        if (StopSignals::pending() != 0)
            break;
        const fs::path dir = root / r.name;
        const std::string args = args_text(r, spec.base_config);
        if (reusable(dir, args)) {
            done_weight += r.weight;
            ++done_runs;
            report();
            continue;
        }
        while (static_cast<int>(running.size()) >= jobs)
            finish_one();
        // An interrupted run with a checkpoint is resumed (bit-identical to an uninterrupted
        // one); any other unfinished run is redone from scratch, never trusted.
        const bool resume = resumable(dir, args);
        std::vector<std::string> argv_store{opt.executable, "run"};
        if (resume) {
            argv_store.insert(argv_store.end(), {"--resume", dir.string(), "-q"});
        } else {
            std::error_code ec;
            fs::remove_all(dir, ec);
            fs::create_directories(dir);
            write_text_atomic((dir / "study_args.txt").string(), args);
            argv_store.push_back(spec.base_config);
            for (const auto& s : r.sets) {
                argv_store.push_back("--set");
                argv_store.push_back(s);
            }
            argv_store.insert(argv_store.end(), {"-q", "-o", dir.string()});
        }
        std::vector<char*> argv;
        for (auto& s : argv_store)
            argv.push_back(s.data());
        argv.push_back(nullptr);
        posix_spawn_file_actions_t actions;
        posix_spawn_file_actions_init(&actions);
        const std::string log = (dir / "log.txt").string();
        posix_spawn_file_actions_addopen(&actions, 1, log.c_str(),
                                         O_WRONLY | O_CREAT | (resume ? O_APPEND : O_TRUNC), 0644);
        posix_spawn_file_actions_adddup2(&actions, 1, 2);
        posix_spawnattr_t attr;
        posix_spawnattr_init(&attr);
        posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
        posix_spawnattr_setpgroup(&attr, 0);
        pid_t pid = 0;
        const int rc =
            posix_spawn(&pid, opt.executable.c_str(), &actions, &attr, argv.data(), envp.data());
        posix_spawn_file_actions_destroy(&actions);
        posix_spawnattr_destroy(&attr);
        if (rc != 0) {
            std::fprintf(stderr, "mcafrac study: cannot start %s: %s\n", opt.executable.c_str(),
                         std::strerror(rc));
            failed.push_back(r.name);
            continue;
        }
        running[pid] = &r;
    }
    while (!running.empty())
        finish_one();
    return failed;
}

// ---------------------------------------------------------------------------------------------
// Paper values (Table 1) for the report.

const std::map<double, std::pair<double, double>> paper_table1{
    {0.2, {0.30, 0.31}}, {1.0, {0.40, 0.41}}, {10.0, {0.44, 0.47}}};

/// A number for the report: 4 significant digits.
std::string show(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.4g", v);
    return buf;
}

std::string paper_value(double e, const std::string& mode) {
    for (const auto& [pe, sq] : paper_table1)
        if (std::abs(pe - e) < 1e-9 * pe)
            return fmt(mode == "tension" ? sq.first : sq.second);
    return "–";
}

} // namespace

StudySpec load_study(const std::string& path) {
    StudySpec spec;
    spec.source = path;
    toml::table doc;
    try {
        doc = toml::parse_file(path);
    } catch (const toml::parse_error& e) {
        const auto& pos = e.source().begin;
        throw ConfigError(path + ":" + std::to_string(pos.line), std::string(e.description()));
    }
    check_keys(doc, "", {"version", "study"});
    const auto version = doc["version"].value<std::int64_t>();
    if (!version)
        throw ConfigError("version", "is required (integer), this build reads version 1");
    if (*version != 1)
        throw ConfigError("version",
                          "this build reads study version 1, got " + std::to_string(*version));
    const toml::table* st = doc["study"].as_table();
    if (!st)
        throw ConfigError("study", "the [study] table is required");
    check_keys(*st, "study.",
               {"base", "element_sizes", "stiffness_ratios", "modes", "overrides", "profile_stress",
                "reference_size", "mesh_dependent", "solver"});
    const auto base = (*st)["base"].value<std::string>();
    if (!base)
        throw ConfigError("study.base", "is required: the run config every run starts from");
    fs::path bp(*base);
    if (bp.is_relative())
        bp = fs::path(path).parent_path() / bp;
    spec.base_config = bp.lexically_normal().string();
    spec.element_sizes = number_list(*st, "element_sizes", "study.element_sizes", true);
    spec.stiffness_ratios = number_list(*st, "stiffness_ratios", "study.stiffness_ratios", false);
    if (spec.stiffness_ratios.empty())
        spec.stiffness_ratios = {1.0};
    if (const toml::node* m = st->get("modes")) {
        const toml::array* a = m->as_array();
        if (!a || a->empty())
            throw ConfigError("study.modes", "must be a non-empty list of \"tension\"/\"shear\"");
        for (const auto& v : *a) {
            auto s = v.value<std::string>();
            if (!s || (*s != "tension" && *s != "shear"))
                throw ConfigError("study.modes", "entries must be \"tension\" or \"shear\"");
            spec.modes.push_back(*s);
        }
    } else {
        spec.modes = {"tension", "shear"};
    }
    spec.profile_stress = positive(*st, "profile_stress", "study.profile_stress", 0.0);
    spec.reference_size = positive(*st, "reference_size", "study.reference_size", 1e-3);
    if (spec.reference_size <= 0)
        throw ConfigError("study.reference_size", "must be positive");
    if (const toml::node* sv = st->get("solver")) {
        const auto v = sv->value<std::string>();
        if (!v || (*v != "explicit" && *v != "quasi_static"))
            throw ConfigError("study.solver", "must be \"explicit\" or \"quasi_static\"");
        spec.solver = *v;
    }
    if (const toml::node* o = st->get("overrides")) {
        const toml::table* t = o->as_table();
        if (!t)
            throw ConfigError("study.overrides", "must be a table of \"config.key\" = value");
        for (const auto& [k, v] : *t) {
            const std::string key(k.str());
            if (v.is_table()) // a nested table: flatten one level ("fracture.threshold")
                for (const auto& [k2, v2] : *v.as_table())
                    spec.overrides.push_back(key + "." + std::string(k2.str()) + "=" +
                                             scalar_text(v2, "study.overrides." + key));
            else
                spec.overrides.push_back(key + "=" + scalar_text(v, "study.overrides." + key));
        }
    }
    // Every run uses the study's solver (docs/quasi_static.md), after the overrides.
    if (st->get("solver"))
        spec.overrides.push_back("run.solver=" + spec.solver);
    if (const toml::node* m = st->get("mesh_dependent")) {
        const toml::table* t = m->as_table();
        if (!t)
            throw ConfigError("study.mesh_dependent", "must be a table");
        check_keys(*t, "study.mesh_dependent.", {"enabled", "size_exponent", "scaled_rerun"});
        if (const toml::node* sc = t->get("scaled_rerun")) {
            if (!sc->is_boolean())
                throw ConfigError("study.mesh_dependent.scaled_rerun", "must be true or false");
            spec.scaled_rerun = *sc->value<bool>();
        }
        if (const toml::node* en = t->get("enabled")) {
            if (!en->is_boolean())
                throw ConfigError("study.mesh_dependent.enabled", "must be true or false");
            spec.mesh_dependent = *en->value<bool>();
        }
        if (const toml::node* ex = t->get("size_exponent")) {
            if (auto s = ex->value<std::string>()) {
                if (*s != "fitted")
                    throw ConfigError("study.mesh_dependent.size_exponent",
                                      "must be \"fitted\" or a number");
            } else if (auto x = ex->value<double>()) {
                spec.fitted_exponent = false;
                spec.size_exponent = *x;
            } else {
                throw ConfigError("study.mesh_dependent.size_exponent",
                                  "must be \"fitted\" or a number");
            }
        }
    }
    // Every run's configuration must be valid before anything starts: the same overrides as the
    // runs get (mode, size, punch modulus e·E_h).
    const Config base_cfg = load_config(spec.base_config, spec.overrides);
    if (base_cfg.geometry.sample != "punch")
        throw ConfigError("study.base", "the base config must use sample = \"punch\"");
    const double E_h = base_cfg.materials.at("half_space").youngs_modulus;
    for (const auto& mode : spec.modes)
        for (double e : spec.stiffness_ratios)
            for (double d : spec.element_sizes) {
                std::vector<std::string> sets = spec.overrides;
                sets.push_back("loading.mode=\"" + mode + "\"");
                sets.push_back("geometry.element_size=" + fmt(d));
                sets.push_back("materials.punch.youngs_modulus=" + fmt(e * E_h));
                load_config(spec.base_config, sets);
            }
    return spec;
}

int run_study(const StudySpec& spec, const StudyOptions& opt) {
    const auto wall0 = std::chrono::steady_clock::now();
    std::error_code ec;
    fs::create_directories(fs::path(opt.out_dir) / "runs", ec);
    if (ec)
        throw ConfigError("--out", "cannot create '" + opt.out_dir + "': " + ec.message());
    const Config base = load_config(spec.base_config, spec.overrides);
    const double E_h = base.materials.at("half_space").youngs_modulus;
    const double a = 0.5 * base.geometry.punch_width;

    auto common_sets = [&](const std::string& mode, double e, double d) {
        // Runs write a checkpoint every study_checkpoint_seconds (a later override wins), so an
        // interrupted study resumes them instead of redoing them.
        std::vector<std::string> sets = {"run.checkpoint_interval=" +
                                         fmt(study_checkpoint_seconds)};
        sets.insert(sets.end(), spec.overrides.begin(), spec.overrides.end());
        sets.push_back("loading.mode=\"" + mode + "\"");
        sets.push_back("geometry.element_size=" + fmt(d));
        sets.push_back("materials.punch.youngs_modulus=" + fmt(e * E_h));
        sets.push_back("output.progress=false");
        return sets;
    };
    double total_weight = 0;
    std::vector<RunSpec> series;
    const double dmax = *std::max_element(spec.element_sizes.begin(), spec.element_sizes.end());
    for (const auto& mode : spec.modes)
        for (double e : spec.stiffness_ratios)
            for (double d : spec.element_sizes) {
                RunSpec r;
                r.name = run_name(mode, e, d, false);
                r.mode = mode;
                r.e = e;
                r.d = d;
                r.sets = common_sets(mode, e, d);
                r.sets.push_back("fracture.size_exponent=0.0");
                if (mode == "tension" && spec.profile_stress > 0)
                    r.sets.push_back("output.profile_stress=" + fmt(spec.profile_stress));
                r.weight = 100.0 * std::pow(dmax / d, 3);
                total_weight += r.weight;
                series.push_back(r);
            }
    const int total_runs = static_cast<int>(series.size()) * (spec.mesh_dependent ? 2 : 1);
    const double grand_total = total_weight * (spec.mesh_dependent ? 2 : 1);
    Progress progress(static_cast<long>(grand_total), "work", opt.progress);
    double done_weight = 0;
    int done_runs = 0;
    std::fprintf(stderr, "mcafrac study: %d runs (%zu sizes × %zu ratios × %zu modes%s) in %s\n",
                 total_runs, spec.element_sizes.size(), spec.stiffness_ratios.size(),
                 spec.modes.size(), spec.mesh_dependent ? ", and the mesh-dependent rerun" : "",
                 opt.out_dir.c_str());
    StopSignals signals;
    auto interrupted = [&]() {
        std::fprintf(stderr,
                     "mcafrac study: interrupted (%s); run the same command again to resume\n",
                     StopSignals::name(StopSignals::pending()));
        return 128 + StopSignals::pending();
    };
    std::vector<std::string> failed =
        execute(series, spec, opt, progress, done_weight, done_runs, total_runs);
    if (StopSignals::pending() != 0)
        return interrupted();

    // Power-law fits of the constant-threshold series (paper Eqs. 6, 7; Table 1).
    const fs::path dir(opt.out_dir);
    struct Key {
        std::string mode;
        double e;
        bool operator<(const Key& o) const { return std::tie(mode, e) < std::tie(o.mode, o.e); }
    };
    std::map<Key, fit::PowerLaw> fits;
    std::map<std::string, RunResult> results;
    std::string strength_text =
        "mode,e,d,strength_Pa,broken_pairs,wall_s,threshold_factor,size_exponent\n";
    std::string runs_text = "name,mode,e,d,size_exponent,status\n";
    auto collect = [&](const std::vector<RunSpec>& runs) {
        for (const RunSpec& r : runs) {
            const auto known = results.find(r.name); // a scaled rerun (not run)
            const RunResult res = known != results.end() && known->second.scaled
                                      ? known->second
                                      : read_result(dir / "runs" / r.name);
            results[r.name] = res;
            runs_text += r.name + "," + r.mode + "," + fmt(r.e) + "," + fmt(r.d) + "," +
                         fmt(r.lambda) + "," +
                         (res.scaled ? "scaled"
                          : res.ok   ? "completed"
                                     : "failed") +
                         "\n";
            if (!res.ok)
                continue;
            strength_text += r.mode + "," + fmt(r.e) + "," + fmt(r.d) + "," + fmt(res.strength) +
                             "," + std::to_string(res.broken) + "," + fmt(res.wall) + "," +
                             fmt(res.factor) + "," + fmt(r.lambda) + "\n";
        }
    };
    collect(series);
    std::string table1 = "e,mode,exponent,exponent_stderr,points\n";
    for (const auto& mode : spec.modes)
        for (double e : spec.stiffness_ratios) {
            std::vector<double> ds, ys;
            for (const RunSpec& r : series)
                if (r.mode == mode && r.e == e && results[r.name].ok) {
                    ds.push_back(r.d);
                    ys.push_back(results[r.name].strength);
                }
            if (ds.size() < 2)
                continue;
            const fit::PowerLaw f = fit::fit_power_law(ds, ys, spec.reference_size);
            fits[{mode, e}] = f;
            table1 += fmt(e) + "," + mode + "," + fmt(f.exponent) + "," + fmt(f.exponent_stderr) +
                      "," + std::to_string(f.points) + "\n";
        }
    write_text_atomic((dir / "table1.csv").string(), table1);

    // Mesh-dependent rerun (paper Eq. 12 with the working sign): Y(d) = Y0 (d0/d)^λ.
    std::vector<RunSpec> rerun;
    if (spec.mesh_dependent) {
        for (const RunSpec& r0 : series) {
            double lambda = spec.size_exponent;
            if (spec.fitted_exponent) {
                auto it = fits.find({r0.mode, r0.e});
                if (it == fits.end())
                    continue;
                lambda = it->second.exponent;
            }
            RunSpec r = r0;
            r.name = run_name(r0.mode, r0.e, r0.d, true);
            r.mesh = true;
            r.lambda = lambda;
            r.sets = common_sets(r0.mode, r0.e, r0.d);
            r.sets.push_back("fracture.size_exponent=" + fmt(lambda));
            r.sets.push_back("fracture.reference_size=" + fmt(spec.reference_size));
            rerun.push_back(r);
        }
        // Quasi-static: every strength of the criteria scales with Y(d), so every critical load
        // factor scales by the same s = (d0/d)^λ; the breaks, their order and the peak are those
        // of the constant-threshold run, the peak force × s (docs/quasi_static.md §7). Exact
        // while the scaled peak comes before max_displacement (only the stopping rule, whose
        // hold and max_displacement are displacements, does not scale).
        std::vector<RunSpec> to_run;
        for (const RunSpec& r : rerun) {
            const RunResult& r0 = results[run_name(r.mode, r.e, r.d, false)];
            const double s = size_factor(r.d, spec.reference_size, r.lambda);
            if (base.run.solver == "quasi_static" && spec.scaled_rerun && r0.ok &&
                s * r0.u_peak < base.run.max_displacement) {
                RunResult res = r0;
                res.strength = s * r0.strength;
                res.factor = s;
                res.u_peak = s * r0.u_peak;
                res.wall = 0;
                res.scaled = true;
                results[r.name] = res;
                done_weight += r.weight;
                ++done_runs;
            } else {
                to_run.push_back(r);
            }
        }
        const auto more = execute(to_run, spec, opt, progress, done_weight, done_runs, total_runs);
        if (StopSignals::pending() != 0)
            return interrupted();
        failed.insert(failed.end(), more.begin(), more.end());
        collect(rerun);
    }
    progress.finish(static_cast<long>(done_weight));
    write_text_atomic((dir / "strength.csv").string(), strength_text);
    write_text_atomic((dir / "runs.csv").string(), runs_text);

    // Invariance of the rerun (Fig. 6b): deviation of each strength from the mean of its series.
    std::string inv = "mode,e,d,strength_Pa,deviation\n";
    std::map<Key, double> worst_dev;
    for (const auto& mode : spec.modes)
        for (double e : spec.stiffness_ratios) {
            std::vector<const RunSpec*> group;
            std::vector<double> ys;
            for (const RunSpec& r : rerun)
                if (r.mode == mode && r.e == e && results[r.name].ok) {
                    group.push_back(&r);
                    ys.push_back(results[r.name].strength);
                }
            if (ys.empty())
                continue;
            const auto dev = fit::deviations_from_mean(ys);
            for (std::size_t k = 0; k < group.size(); ++k) {
                inv += mode + "," + fmt(e) + "," + fmt(group[k]->d) + "," + fmt(ys[k]) + "," +
                       fmt(dev[k]) + "\n";
                worst_dev[{mode, e}] = std::max(worst_dev[{mode, e}], std::abs(dev[k]));
            }
        }
    write_text_atomic((dir / "invariance.csv").string(), inv);

    // Stress profiles under the punch (Figs. 4–5) and the fit of Eq. 9.
    std::string prof = "e,d,x_m,von_mises_Pa,nominal_stress_Pa\n";
    std::string prof_fit_rows;
    for (const RunSpec& r : series) {
        const fs::path pf = dir / "runs" / r.name / "profile.csv";
        if (r.mode != "tension" || !fs::exists(pf))
            continue;
        std::ifstream in(pf);
        std::string line;
        std::getline(in, line); // header
        std::vector<double> xs, ps;
        while (std::getline(in, line)) {
            std::vector<double> v;
            std::stringstream ss(line);
            std::string cell;
            while (std::getline(ss, cell, ','))
                v.push_back(std::stod(cell));
            if (v.size() < 7)
                continue;
            prof += fmt(r.e) + "," + fmt(r.d) + "," + fmt(v[0]) + "," + fmt(v[1]) + "," +
                    fmt(v[6]) + "\n";
            xs.push_back(v[0]);
            ps.push_back(v[1]);
        }
        try {
            const fit::ProfileFit f = fit::fit_punch_profile(xs, ps, a);
            prof_fit_rows += "| " + show(r.e) + " | " + show(r.d * 1e3) + " | " + show(f.lambda) +
                             " ± " + show(f.lambda_stderr) + " | " + std::to_string(f.points) +
                             " |\n";
        } catch (const std::exception& ex) {
            prof_fit_rows += "| " + fmt(r.e) + " | " + fmt(r.d * 1e3) +
                             " | not fitted: " + ex.what() + " | – |\n";
        }
    }
    write_text_atomic((dir / "profiles.csv").string(), prof);

    nlohmann::ordered_json sj;
    sj["study"] = spec.source;
    sj["base_config"] = spec.base_config;
    sj["half_space_width"] = base.geometry.half_space_width;
    sj["half_space_height"] = base.geometry.half_space_height;
    sj["punch_width"] = base.geometry.punch_width;
    sj["punch_height"] = base.geometry.punch_height;
    sj["element_sizes"] = spec.element_sizes;
    sj["stiffness_ratios"] = spec.stiffness_ratios;
    sj["modes"] = spec.modes;
    sj["reference_size"] = spec.reference_size;
    sj["profile_stress"] = spec.profile_stress;
    sj["solver"] = spec.solver;
    write_text_atomic((dir / "study.json").string(), sj.dump(2) + "\n");

    // Figures (matplotlib); a failing script leaves the CSV files intact.
    std::string figures_note;
    if (!opt.report_script.empty() && fs::exists(opt.report_script)) {
        const std::string cmd = "/usr/bin/python3 '" + opt.report_script + "' '" + opt.out_dir +
                                "' > '" + (dir / "figures.log").string() + "' 2>&1";
        const int rc = std::system(cmd.c_str());
        if (rc != 0) {
            figures_note = "The figure script failed (see figures.log); the CSV files are intact.";
            std::fprintf(stderr, "mcafrac study: warning: %s\n", figures_note.c_str());
        }
    } else {
        figures_note = "No figure script found; the CSV files are complete.";
    }

    // Report.
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    std::string md = "# mcafrac study report\n\nStudy file: `" + spec.source +
                     "`; base run config: `" + spec.base_config + "`.\n\n";
    md += "Sizes d = ";
    for (double d : spec.element_sizes)
        md += show(d * 1e3) + " ";
    md += "mm; e = E_punch/E_half-space ∈ {";
    for (std::size_t k = 0; k < spec.stiffness_ratios.size(); ++k)
        md += (k ? ", " : "") + show(spec.stiffness_ratios[k]);
    md += "}. Strength = peak nominal stress (force / 2a0).\n\n";
    md += "## Table 1: strength ∝ d^s (tension), d^q (shear), constant threshold\n\n";
    md += "| e | mode | exponent (ours) | ± stderr | points | paper |\n|---|---|---|---|---|---|\n";
    for (const auto& [k, f] : fits)
        md += "| " + show(k.e) + " | " + k.mode + " | " + show(f.exponent) + " | " +
              show(f.exponent_stderr) + " | " + std::to_string(f.points) + " | " +
              paper_value(k.e, k.mode) + " |\n";
    md += "\n## Stress profile under the punch (Eq. 9, Fig. 5)\n\n";
    if (prof_fit_rows.empty())
        md += "No profiles (set study.profile_stress and include tension).\n";
    else
        md += "Fit of p(x) = C (a² − x²)^(−λ) to the von Mises stress of the half-space surface at "
              "a nominal stress of " +
              show(spec.profile_stress / 1e6) +
              " MPa (paper: λ ≈ 0.39).\n\n| e | d (mm) | λ | points |\n|---|---|---|---|\n" +
              prof_fit_rows;
    md += "\n## Corner exponents (Eqs. 10–11)\n\n```\n";
    for (double e : spec.stiffness_ratios)
        md += corner::corner_report(e, 90.0, base.materials.at("punch").poisson_ratio,
                                    base.materials.at("half_space").poisson_ratio) +
              "\n";
    md += "```\n";
    if (spec.mesh_dependent) {
        md += "\n## Mesh-dependent threshold Y(d) = Y0 (d0/d)^λ (Eq. 12, Fig. 6)\n\n";
        md += "d0 = " + show(spec.reference_size * 1e3) + " mm; λ = " +
              (spec.fitted_exponent ? "the fitted exponent of each series"
                                    : show(spec.size_exponent)) +
              ".\n\n| e | mode | max |deviation| from the mean |\n|---|---|---|\n";
        for (const auto& [k, w] : worst_dev)
            md += "| " + show(k.e) + " | " + k.mode + " | " + show(100 * w) + " % |\n";
        md += "\nGoal: within ±1 % (the paper reached ±2 %). Per-size values: invariance.csv.\n";
    }
    md += "\n## Figures\n\n";
    if (fs::exists(dir / "figures.md"))
        md += read_text(dir / "figures.md") + "\n";
    if (!figures_note.empty())
        md += figures_note + "\n";
    md += "\n## Runs\n\n" + std::to_string(total_runs) + " runs (runs.csv), study wall time " +
          format_duration(wall) + ".\n";
    if (!failed.empty()) {
        md += "\nFailed runs: ";
        for (const auto& f : failed)
            md += f + " ";
        md += "\n";
    }
    write_text_atomic((dir / "report.md").string(), md);
    std::printf("study: %d runs, %zu failed, wall %s; report in %s\n", total_runs, failed.size(),
                format_duration(wall).c_str(), (dir / "report.md").c_str());
    for (const auto& [k, f] : fits)
        std::printf("  %s e=%g: exponent %.4f ± %.4f (%d sizes), paper %s\n", k.mode.c_str(), k.e,
                    f.exponent, f.exponent_stderr, f.points, paper_value(k.e, k.mode).c_str());
    for (const auto& [k, w] : worst_dev)
        std::printf("  mesh-dependent %s e=%g: max |deviation| %.2f %%\n", k.mode.c_str(), k.e,
                    100 * w);
    return failed.empty() ? 0 : 1;
}

} // namespace mcafrac::study

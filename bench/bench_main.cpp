// mcafrac-bench: cost of one MCA time step on a bonded hexagonal block (docs/performance.md).
//
//   mcafrac-bench [--sizes 10000,100000,1000000] [--threads 1,2] [--steps N] [--repeats R]
//                 [--warmup W] [--path fast|reference] [--phased] [--json FILE]
//
// For each size N a square block of about N elements (d = 1 mm, steel, plane strain, ζ = 0.1)
// is built: bottom row fixed in x and y, top row pulled up at 0.05 m/s from the first step, the
// von Mises criterion evaluated on every bonded pair at every step with a threshold so high that
// nothing breaks, no output. For each thread count the same simulation runs W warm-up steps and
// then R timed blocks of N steps; the figures are medians over the R blocks. Peak memory is the
// process's ru_maxrss after the size was run (sizes run in the given order, so it is the peak of
// the largest size so far); bytes per element is Simulation::memory_bytes()/N (capacities of every
// store and fast-path array, pairs included). The fast path runs its fused sweep by default, timed
// as one phase (`fused`: kinematics, mean stress, pair update, tensors, forces and the second half
// kick; `kbc` is then the imposed velocities only); --phased runs
// the same kernels phase by phase, for the per-phase split.
#include "core/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/resource.h>
#include <vector>

namespace {

using namespace mcafrac;

struct Options {
    std::vector<long> sizes{10000, 100000, 1000000};
    std::vector<int> threads{1, 2};
    long steps = 0; ///< 0: chosen per size (about 2e7 element-steps per block, 20..1000 steps)
    int repeats = 5;
    int warmup = 5;
    StepPath path = StepPath::fast;
    bool phased = false; ///< fast path phase by phase (per-phase times) instead of the fused sweep
    std::string json;
};

[[noreturn]] void usage(const char* msg) {
    std::fprintf(stderr,
                 "mcafrac-bench: %s\n"
                 "usage: mcafrac-bench [--sizes N1,N2,...] [--threads T1,T2,...] [--steps N]\n"
                 "                     [--repeats R] [--warmup W] [--path fast|reference]\n"
                 "                     [--phased] [--json FILE]\n",
                 msg);
    std::exit(2);
}

template <class T> std::vector<T> parse_list(const std::string& s) {
    std::vector<T> out;
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, ',')) {
        char* end = nullptr;
        const double v = std::strtod(item.c_str(), &end); // accepts 1e6
        if (end == item.c_str() || *end != '\0' || !(v > 0))
            usage(("bad list item '" + item + "'").c_str());
        out.push_back(static_cast<T>(std::llround(v)));
    }
    if (out.empty())
        usage("empty list");
    return out;
}

Options parse(int argc, char** argv) {
    Options o;
    for (int a = 1; a < argc; ++a) {
        const std::string arg = argv[a];
        auto value = [&]() -> std::string {
            if (a + 1 >= argc)
                usage(("missing value after " + arg).c_str());
            return argv[++a];
        };
        if (arg == "--sizes")
            o.sizes = parse_list<long>(value());
        else if (arg == "--threads")
            o.threads = parse_list<int>(value());
        else if (arg == "--steps")
            o.steps = parse_list<long>(value()).front();
        else if (arg == "--repeats")
            o.repeats = parse_list<int>(value()).front();
        else if (arg == "--warmup")
            o.warmup = static_cast<int>(std::strtol(value().c_str(), nullptr, 10));
        else if (arg == "--path") {
            const std::string p = value();
            if (p == "fast")
                o.path = StepPath::fast;
            else if (p == "reference")
                o.path = StepPath::reference;
            else
                usage("--path must be fast or reference");
        } else if (arg == "--phased")
            o.phased = true;
        else if (arg == "--json")
            o.json = value();
        else if (arg == "-h" || arg == "--help")
            usage("help");
        else
            usage(("unknown option " + arg).c_str());
    }
    return o;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const std::size_t k = v.size();
    return k % 2 ? v[k / 2] : 0.5 * (v[k / 2 - 1] + v[k / 2]);
}

constexpr double d = 1e-3; ///< element size (m)

/// A bonded square block of about `n` elements, loaded as described at the top of this file.
Simulation make_block(long n) {
    const double h = 0.5 * std::sqrt(3.0) * d;
    // Rows alternate `cols` and `cols − 1` sites; a square block has rows·h ≈ cols·d.
    const long cols = std::max<long>(3, std::lround(std::sqrt(n * h / d)));
    const long rows = std::max<long>(2, std::lround(static_cast<double>(n) / (cols - 0.5)));
    Lattice lat = build_lattice(block_sample(d, cols * d, rows * h));
    const Material steel{"steel", 200e9, 0.3, 7800.0};
    Model model = Model::make(d, Plane::strain, {steel}, 0.1, 0.3);
    const double dt = 0.8 * model.critical_time_step();
    Simulation sim(std::move(lat), std::move(model), dt);
    sim.add_boundary({"block.bottom", Component::x, {}});
    sim.add_boundary({"block.bottom", Component::y, {}});
    sim.add_boundary({"block.top", Component::y, {0.05, 0.0}});
    FractureRule rule;
    rule.params.kind = CriterionKind::von_mises;
    rule.params.tensile_strength = 1e15; // Pa: evaluated on every bonded pair, never reached
    sim.set_fracture(rule);
    sim.set_record_work(false);  // as in `mcafrac run`: no output reads σ_v, τ_v, Δr, Δl, Δϑ
    sim.set_store_fields(false); // and σ̄, the occupancy only at output steps (none here)
    return sim;
}

struct Result {
    long n = 0, pairs = 0, steps = 0;
    int threads = 1;
    double ns_per_element_step = 0, element_steps_per_second = 0;
    double cpu_ns_per_element_step = 0; ///< process CPU time (all threads) per element-step
    double phase_ns[static_cast<int>(Phase::count)] = {};
    double bytes_per_element = 0;
    double peak_rss_mb = 0;
    long broken = 0;
};

/// CPU time of the whole process (all threads), s.
double cpu_seconds() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

/// The 1-minute load average (a busy machine makes the wall times meaningless).
double load_average() {
    double l = -1;
    if (FILE* f = std::fopen("/proc/loadavg", "r")) {
        if (std::fscanf(f, "%lf", &l) != 1)
            l = -1;
        std::fclose(f);
    }
    return l;
}

double peak_rss_mb() {
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    return static_cast<double>(ru.ru_maxrss) / 1024.0; // ru_maxrss is in KiB on Linux
}

} // namespace

int main(int argc, char** argv) {
    const Options opt = parse(argc, argv);
    const double load_at_start = load_average();
    std::vector<Result> results;
    constexpr int nphase = static_cast<int>(Phase::count);
    std::printf("mcafrac-bench: %s path%s, %d repeats (medians), load average %.2f\n",
                opt.path == StepPath::fast ? "fast" : "reference",
                opt.path == StepPath::fast ? (opt.phased ? " phase by phase" : " fused") : "",
                opt.repeats, load_at_start);
    std::printf("%9s %8s %3s %6s %9s %10s %7s | %6s %6s %6s %6s %6s %6s %6s %6s %6s | %7s %8s\n",
                "N", "pairs", "thr", "steps", "ns/el-st", "el-st/s", "cpu ns", "kd", "kin", "mean",
                "pair", "tens", "crit", "force", "kbc", "fused", "B/el", "RSS MB");
    for (const long size : opt.sizes) {
        Simulation sim = make_block(size);
        sim.set_step_path(opt.path);
        sim.set_fused(!opt.phased);
        const long n = static_cast<long>(sim.el.n);
        const long steps = opt.steps > 0 ? opt.steps : std::clamp<long>(20000000L / n, 20L, 1000L);
        sim.initialize();
        std::printf("# N = %ld: %s kernels, %.1f %% of the elements and %.1f %% of the pairs in "
                    "runs\n",
                    n, FastPath::isa_name(sim.fast_path().vector_isa()),
                    100 * sim.fast_path().run_fraction_elements(),
                    100 * sim.fast_path().run_fraction_pairs());
        for (const int t : opt.threads) {
            sim.set_threads(t);
            if (sim.threads() != t)
                std::fprintf(stderr, "mcafrac-bench: running %d threads, not %d\n", sim.threads(),
                             t);
            for (int w = 0; w < opt.warmup; ++w)
                sim.step();
            std::vector<double> wall, cpu;
            std::vector<std::vector<double>> phase(nphase);
            for (int r = 0; r < opt.repeats; ++r) {
                const PhaseTimers before = sim.timers();
                const double c0 = cpu_seconds();
                const auto t0 = std::chrono::steady_clock::now();
                for (long s = 0; s < steps; ++s)
                    sim.step();
                const auto t1 = std::chrono::steady_clock::now();
                const double c1 = cpu_seconds();
                const double es = static_cast<double>(n) * static_cast<double>(steps);
                wall.push_back(std::chrono::duration<double>(t1 - t0).count() / es * 1e9);
                cpu.push_back((c1 - c0) / es * 1e9);
                for (int p = 0; p < nphase; ++p) {
                    const Phase ph = static_cast<Phase>(p);
                    phase[p].push_back((sim.timers().seconds(ph) - before.seconds(ph)) / es * 1e9);
                }
            }
            Result res;
            res.n = n;
            res.pairs = static_cast<long>(sim.pr.m);
            res.steps = steps;
            res.threads = t;
            res.ns_per_element_step = median(wall);
            res.element_steps_per_second = 1e9 / res.ns_per_element_step;
            res.cpu_ns_per_element_step = median(cpu);
            for (int p = 0; p < nphase; ++p)
                res.phase_ns[p] = median(phase[p]);
            res.bytes_per_element = static_cast<double>(sim.memory_bytes()) / n;
            res.peak_rss_mb = peak_rss_mb();
            res.broken = sim.broken_pairs();
            results.push_back(res);
            std::printf("%9ld %8ld %3d %6ld %9.2f %10.3e %7.2f |", res.n, res.pairs, t, steps,
                        res.ns_per_element_step, res.element_steps_per_second,
                        res.cpu_ns_per_element_step);
            for (int p = 0; p < nphase; ++p)
                std::printf(" %6.2f", res.phase_ns[p]);
            std::printf(" | %7.0f %8.1f\n", res.bytes_per_element, res.peak_rss_mb);
            std::fflush(stdout);
            if (res.broken != 0)
                std::fprintf(stderr, "mcafrac-bench: warning: %ld pairs broke\n", res.broken);
        }
    }
    // Speed-up of each thread count over the first one, per size.
    for (const Result& r : results)
        for (const Result& base : results)
            if (base.n == r.n && base.threads == opt.threads.front() && r.threads != base.threads)
                std::printf("N = %ld: %d threads %.2fx the %d-thread rate\n", r.n, r.threads,
                            base.ns_per_element_step / r.ns_per_element_step, base.threads);
    if (!opt.json.empty()) {
        std::ofstream f(opt.json);
        if (!f) {
            std::fprintf(stderr, "mcafrac-bench: cannot write %s\n", opt.json.c_str());
            return 1;
        }
        f << "{\n  \"load_average_at_start\": " << load_at_start
          << ",\n  \"load_average_at_end\": " << load_average() << ",\n  \"path\": \""
          << (opt.path == StepPath::fast ? "fast" : "reference")
          << "\",\n  \"fused\": " << (opt.phased ? "false" : "true")
          << ",\n  \"repeats\": " << opt.repeats << ",\n  \"results\": [\n";
        for (std::size_t k = 0; k < results.size(); ++k) {
            const Result& r = results[k];
            f << "    {\"elements\": " << r.n << ", \"pairs\": " << r.pairs
              << ", \"threads\": " << r.threads << ", \"steps\": " << r.steps
              << ", \"ns_per_element_step\": " << r.ns_per_element_step
              << ", \"element_steps_per_second\": " << r.element_steps_per_second
              << ", \"cpu_ns_per_element_step\": " << r.cpu_ns_per_element_step
              << ", \"bytes_per_element\": " << r.bytes_per_element
              << ", \"peak_rss_mb\": " << r.peak_rss_mb << ", \"broken_pairs\": " << r.broken
              << ", \"phase_ns_per_element_step\": {";
            for (int p = 0; p < nphase; ++p)
                f << (p ? ", " : "") << "\"" << phase_names[p] << "\": " << r.phase_ns[p];
            f << "}}" << (k + 1 < results.size() ? "," : "") << "\n";
        }
        f << "  ]\n}\n";
    }
    return 0;
}

#include "app/setup.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>

namespace mcafrac {

namespace {

double sample_height(const Config& cfg) {
    const auto& g = cfg.geometry;
    return g.sample == "punch" ? g.half_space_height + g.punch_height : g.height;
}

} // namespace

void LoadMonitor::update(double t, double force, double displacement, long broken) {
    if (force > peak_) {
        peak_ = force;
        u_peak_ = displacement;
    }
    if (broken > 0 && std::isnan(first_break_))
        first_break_ = force;
    if (broken == 0 || peak_ <= 0 || force >= fraction_ * peak_) {
        low_since_ = -1;
        return;
    }
    if (low_since_ < 0)
        low_since_ = t;
    if (t - low_since_ >= hold_)
        detached_ = true;
}

double loading_velocity(const Config& cfg) {
    return cfg.loading.velocity > 0 ? cfg.loading.velocity
                                    : cfg.loading.strain_rate * sample_height(cfg);
}

double estimated_elements(const Config& cfg) {
    const auto& g = cfg.geometry;
    const double cell = 0.5 * std::sqrt(3.0) * g.element_size * g.element_size;
    const double area = g.sample == "punch" ? g.half_space_width * g.half_space_height +
                                                  g.punch_width * g.punch_height
                                            : g.width * g.height;
    return area / cell;
}

double estimated_memory(const Config& cfg) {
    const bool qs = cfg.run.solver == "quasi_static";
    const double per_element = !qs                     ? bytes_per_element_estimate
                               : cfg.run.zone == "all" ? quasi_static_bytes_per_element_estimate
                                                       : condensed_bytes_per_element_estimate;
    return estimated_elements(cfg) * per_element;
}

double available_memory() {
    std::ifstream in("/proc/meminfo");
    std::string key;
    double kb = 0;
    std::string unit;
    while (in >> key >> kb >> unit)
        if (key == "MemAvailable:")
            return kb * 1024.0;
    return 0.0;
}

Experiment build_experiment(const Config& cfg, bool force) {
    if (!force) {
        const double need = estimated_memory(cfg), have = available_memory();
        if (have > 0 && need > 0.9 * have) {
            char buf[256];
            std::snprintf(buf, sizeof buf,
                          "d = %g m gives about %.3g elements, needing about %.1f GiB with the "
                          "%s solver, more than 90 %% of the %.1f GiB available (use a larger "
                          "element size, or --force)",
                          cfg.geometry.element_size, estimated_elements(cfg), need / (1u << 30),
                          cfg.run.solver.c_str(), have / (1u << 30));
            throw ConfigError("geometry.element_size", buf);
        }
    }
    const auto& g = cfg.geometry;
    const double d = g.element_size;
    Experiment ex;
    LatticeSpec spec;
    std::vector<Material> materials;
    std::string support_body, driven_body;
    if (g.sample == "punch") {
        spec =
            punch_sample(d, g.half_space_width, g.half_space_height, g.punch_width, g.punch_height);
        materials = {cfg.materials.at("half_space"), cfg.materials.at("punch")};
        support_body = "half_space";
        driven_body = "punch";
        ex.contact_width = g.punch_width;
    } else {
        spec = block_sample(d, g.width, g.height, "block");
        materials = {cfg.materials.at("block")};
        support_body = driven_body = "block";
        ex.contact_width = g.width;
    }
    ex.sample_height = sample_height(cfg);
    Lattice lattice;
    try {
        lattice = build_lattice(spec);
    } catch (const std::invalid_argument& e) {
        throw ConfigError("geometry.element_size", e.what());
    }
    ex.driven_group = driven_body + ".top";
    ex.support_group = support_body + ".bottom";
    ex.support_body = support_body;
    // The support element nearest the sample's axis, pinned in x in tension.
    const auto& bottom = lattice.groups.at(ex.support_group);
    const int pin = *std::min_element(bottom.begin(), bottom.end(), [&](int a, int b) {
        return std::abs(lattice.position[a].x) < std::abs(lattice.position[b].x);
    });
    lattice.groups[ex.support_group + ".pin"] = {pin};

    Model model =
        Model::make(d, cfg.model.plane, materials, cfg.model.damping_ratio, cfg.fracture.friction);
    ex.critical_time_step = model.critical_time_step();
    double dt = cfg.run.time_step_factor * ex.critical_time_step;
    if (cfg.run.time_step > 0) {
        if (cfg.run.time_step > ex.critical_time_step) {
            char buf[160];
            std::snprintf(buf, sizeof buf,
                          "%.6g s is above the stable limit %.6g s for d = %g m (use at most "
                          "that, or 0 for automatic)",
                          cfg.run.time_step, ex.critical_time_step, d);
            throw ConfigError("run.time_step", buf);
        }
        dt = cfg.run.time_step;
    }

    // Ramp over ≳ 5 fundamental periods (shared note §8): 10·L/c with the slowest wave speed of
    // the loading mode (P waves in tension, S waves in shear).
    double c_p = std::numeric_limits<double>::infinity(), c_s = c_p;
    for (const auto& c : model.constants) {
        c_p = std::min(c_p, c.c_p);
        c_s = std::min(c_s, c.c_s);
    }
    const double c_load = cfg.loading.mode == "shear" ? c_s : c_p;
    const double ramp =
        cfg.loading.ramp_time > 0 ? cfg.loading.ramp_time : 10.0 * ex.sample_height / c_load;
    ex.motion = {loading_velocity(cfg), ramp};

    ex.sim = std::make_unique<Simulation>(std::move(lattice), std::move(model), dt);
    Simulation& sim = *ex.sim;
    // No output of a run reads the step's work values pr.sigma_v, pr.tau_v, pr.dr, pr.dl or
    // el.dvol: the fast path need not store them (docs/performance.md).
    sim.set_record_work(false);
    // σ̄, the occupancy and the committed r, n are read by the outputs only: the run driver
    // asks for them (Simulation::update_fields) at the steps that write one.
    sim.set_store_fields(false);

    // Fracture: one criterion, strengths scaled by the mesh-dependent factor (d0/d)^λ.
    const auto& fr = cfg.fracture;
    ex.threshold_factor = size_factor(d, fr.reference_size, fr.size_exponent);
    FractureRule rule;
    rule.params.kind = parse_criterion(fr.criterion);
    rule.params.tensile_strength = fr.threshold;
    rule.params.compressive_strength = fr.compressive_strength;
    rule.params = scaled(rule.params, ex.threshold_factor);
    rule.params.max_normal_use_principal = fr.max_normal_stress == "principal";
    rule.interface_only = fr.pairs == "interface";
    rule.face_tensor = fr.pair_tensor == "face";
    sim.set_fracture(rule);
    // Detached: the force must stay low for several wave transits, so that ringing after the
    // last break cannot end the run early.
    ex.detachment_hold =
        cfg.run.detachment_hold > 0 ? cfg.run.detachment_hold : 10.0 * ex.sample_height / c_load;
    if (cfg.loading.mode == "tension") {
        // Punch top row pulled up, free sideways, rigid-platen rotation; half-space bottom row
        // held vertically, free sideways but for one pinned element (shared note §13).
        ex.driven = Component::y;
        sim.add_boundary({ex.driven_group, Component::y, ex.motion});
        sim.add_boundary({ex.driven_group, Component::theta, {}});
        sim.add_boundary({ex.support_group, Component::y, {}});
        sim.add_boundary({ex.support_group + ".pin", Component::x, {}});
    } else {
        // Shear: top row moved sideways at fixed height; bottom row fixed in x and y (the
        // paper leaves it free in x, which cannot carry shear: docs/model.md, A7).
        ex.driven = Component::x;
        sim.add_boundary({ex.driven_group, Component::x, ex.motion});
        sim.add_boundary({ex.driven_group, Component::y, {}});
        sim.add_boundary({ex.driven_group, Component::theta, {}});
        sim.add_boundary({ex.support_group, Component::x, {}});
        sim.add_boundary({ex.support_group, Component::y, {}});
    }

    // Time to reach max_displacement with the ramped motion.
    const double umax = cfg.run.max_displacement;
    const double v0 = ex.motion.velocity;
    if (v0 * 0.5 * ramp >= umax) { // reached within the ramp: solve U(t) = umax by bisection
        double lo = 0, hi = ramp;
        for (int k = 0; k < 200; ++k) {
            const double mid = 0.5 * (lo + hi);
            (ex.motion.displacement(mid) < umax ? lo : hi) = mid;
        }
        ex.end_time = hi;
    } else {
        ex.end_time = ramp + (umax - 0.5 * v0 * ramp) / v0;
    }
    ex.total_steps = static_cast<long>(std::ceil(ex.end_time / dt - 1e-9));
    if (cfg.run.max_steps > 0)
        ex.total_steps = std::min(ex.total_steps, cfg.run.max_steps);
    return ex;
}

} // namespace mcafrac

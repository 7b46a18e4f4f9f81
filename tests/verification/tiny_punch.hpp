// The tiny punch of the quasi-static verification tests: 16 × 8 mm half-space, 6 × 4 mm punch,
// d = 1 mm (167 elements), punch modulus e × 200 GPa, von Mises, max_displacement 0.1 mm.
#pragma once

#include "io/config.hpp"
#include "static/sla_run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace mcafrac {

inline Config tiny_punch(double e, const std::string& mode) {
    char text[640];
    std::snprintf(text, sizeof text,
                  "version = 1\n[geometry]\nelement_size = 1e-3\nhalf_space_width = 0.016\n"
                  "half_space_height = 0.008\npunch_width = 0.006\npunch_height = 0.004\n"
                  "[materials.punch]\nyoungs_modulus = %g\n[loading]\nmode = \"%s\"\n"
                  "strain_rate = 0.3\n[fracture]\ncriterion = \"von_mises\"\n"
                  "[run]\nmax_displacement = 1e-4\n",
                  200e9 * e, mode.c_str());
    return parse_config(text);
}

/// `mcafrac run` of the quasi-static solver on `cfg` into `dir` (no progress display): its
/// summary.json.
inline nlohmann::json quasi_static_summary(const Config& cfg, const std::filesystem::path& dir) {
    RunOptions ro;
    ro.out_dir = dir.string();
    ro.progress = false;
    EXPECT_EQ(run_quasi_static(cfg, ro), 0);
    std::ifstream in(dir / "summary.json");
    return nlohmann::json::parse(in);
}

} // namespace mcafrac

// `mcafrac study`: a sweep of ordinary runs over element sizes × stiffness ratios × loading modes,
// the power-law fits of strength vs size (paper Eqs. 6–7, Table 1), the stress profiles (Figs.
// 4–5, Eq. 9), the corner exponents (Eqs. 10–11) and the mesh-dependent rerun (Eq. 12, Fig. 6).
// Every run is a `mcafrac run` in its own directory DIR/runs/<name>/; finished runs are reused.
#pragma once

#include <string>
#include <vector>

namespace mcafrac::study {

/// The study file (TOML, `version = 1`, table [study]); see docs/study.md.
struct StudySpec {
    std::string source;                   ///< study file path (for messages)
    std::string base_config;              ///< run config every run starts from (resolved path)
    std::vector<double> element_sizes;    ///< d (m)
    std::vector<double> stiffness_ratios; ///< e = E_punch / E_half_space
    std::vector<std::string> modes;       ///< "tension", "shear"
    std::vector<std::string> overrides;   ///< extra "key=value" for every run
    double profile_stress = 0;            ///< nominal stress of the profiles (Pa); 0 = none
    double reference_size = 1e-3;         ///< d0 of the fits and of Y(d) (m)
    bool mesh_dependent = true;           ///< rerun the series with Y(d) = Y0 (d0/d)^λ
    bool fitted_exponent = true;          ///< λ from this study's fit (per mode and e) …
    double size_exponent = 0.4;           ///< … or this value
    std::string solver = "explicit";      ///< run.solver of every run: "explicit" | "quasi_static"
    /// Quasi-static runs: the mesh-dependent rerun by exact scaling of the constant-threshold
    /// runs (docs/quasi_static.md §7) where that is exact, instead of running them again.
    bool scaled_rerun = true;
};

/// Reads and validates a study file. Throws ConfigError naming the key.
StudySpec load_study(const std::string& path);

struct StudyOptions {
    std::string out_dir;
    int jobs = 0; ///< parallel runs; 0 = number of cores
    bool progress = true;
    std::string executable;    ///< the mcafrac binary that runs each case
    std::string report_script; ///< scripts/study_report.py
};

/// Runs (or resumes) the study. Returns 0 on success, 1 if a run failed.
int run_study(const StudySpec& spec, const StudyOptions& opt);

} // namespace mcafrac::study

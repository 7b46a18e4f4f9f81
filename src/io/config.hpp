// Typed, versioned run configuration (TOML). Parameters only: no physics here.
// Every key, its unit, default and valid range is listed in docs/config.md.
#pragma once

#include "core/material.hpp"

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace mcafrac {

/// Bad input: names the offending key (dotted path, or the file) and the reason.
class ConfigError : public std::runtime_error {
public:
    ConfigError(std::string key, const std::string& reason)
        : std::runtime_error(key + ": " + reason), key_(std::move(key)) {}
    const std::string& key() const { return key_; }

private:
    std::string key_;
};

/// The schema version this build reads (`version` key).
inline constexpr int config_version = 1;

struct Config {
    int version = config_version;

    struct Geometry {
        std::string sample = "punch"; ///< "punch" (paper Fig. 1) or "block"
        double element_size = 2e-3;   ///< d (m)
        // sample = "punch"
        double half_space_width = 0.1;    ///< W (m)
        double half_space_height = 0.125; ///< H (m)
        double punch_width = 0.02;        ///< 2a0 (m)
        double punch_height = 0.03;       ///< h (m)
        // sample = "block"
        double width = 0.04;  ///< block width (m)
        double height = 0.04; ///< block height (m)
        bool operator==(const Geometry&) const = default;
    } geometry;

    /// Materials by name. sample = "punch" needs "punch" and "half_space"; "block" needs "block".
    /// Defaults: E = 200 GPa, ν = 0.3, ρ = 7800 kg/m³ for each required name.
    std::map<std::string, Material> materials;

    struct ModelSection {
        Plane plane = Plane::strain;
        double damping_ratio = 0.1; ///< ζ, pair Kelvin–Voigt damping ratio, in [0, 1)
        bool operator==(const ModelSection&) const = default;
    } model;

    struct Loading {
        std::string mode = "tension"; ///< "tension" | "shear"
        double strain_rate = 0.3;     ///< ε̇ (1/s), used when velocity is not given
        /// Driven-row speed v0 (m/s). 0 in the file means "not given": then
        /// v0 = strain_rate·(sample height). The resolved config always holds the value used.
        double velocity = 0.0;
        /// Duration of the C¹ start-up ramp (s); 0 = automatic, 10·(sample height)/c_P.
        double ramp_time = 0.0;
        bool operator==(const Loading&) const = default;
    } loading;

    struct Fracture {
        std::string criterion = "none";    ///< "none" | "von_mises" | "drucker_prager" |
                                           ///< "mohr_coulomb" | "max_normal"
        double threshold = 200e6;          ///< Y or σ_t (Pa), > 0
        double compressive_strength = 0.0; ///< σ_c (Pa) for DP/MC; 0 = not given (required then)
        std::string pairs = "all";         ///< "all" | "interface"
        double size_exponent = 0.0;        ///< λ in Y(d) = Y0 (d0/d)^λ (signed)
        double reference_size = 1e-3;      ///< d0 (m), > 0
        double friction = 0.3;             ///< μ of unbonded faces, ≥ 0
        /// Pair stress tensor the criteria see: "mean" = ½(σ̄_i + σ̄_j) (note A6, default), or
        /// "face" = the face's own σ_ij, τ_ij in the pair frame with σ_tt, σ_zz averaged.
        std::string pair_tensor = "mean";
        /// max_normal only: "face" = face stress σ_ij ≥ σ_t (default), "principal" = σ1 ≥ σ_t.
        std::string max_normal_stress = "face";
        bool operator==(const Fracture&) const = default;
    } fracture;

    struct Run {
        double max_displacement = 2e-5;    ///< stop when the driven row has moved this far (m), > 0
        double time_step = 0.0;            ///< Δt (s); 0 = automatic (factor × critical)
        double time_step_factor = 0.8;     ///< safety factor on the critical step, in (0, 1]
        long max_steps = 0;                ///< hard cap on steps; 0 = none
        bool stop_at_detachment = true;    ///< end once the punch has detached
        double detachment_fraction = 0.05; ///< detached: force below this fraction of the peak …
        double detachment_hold = 0.0;      ///< … for this long (s); 0 = automatic
        /// Write a checkpoint every this many steps (0 = not by step count).
        long checkpoint_every = 0;
        /// Write a checkpoint every this many seconds of wall time (0 = not by time).
        double checkpoint_interval = 0.0;
        /// "explicit" (time stepping, default) | "quasi_static" (sequentially linear breaking,
        /// docs/quasi_static.md)
        std::string solver = "explicit";
        /// Quasi-static path: "proportional" (one solve per break, the load proportional to the
        /// driven displacement between breaks, holonomic friction; zones and condensation) |
        /// "incremental" (the event-driven path with the explicit law in rate form and friction
        /// offsets; the whole sample, no zones). docs/quasi_static.md §3.3
        std::string static_path = "proportional";
        /// Quasi-static breaking zone: "auto" (the driven body and the other bodies within
        /// zone_margin of the contact; the problem is condensed onto it, and once more onto the
        /// inner zone within inner_zone_margin of the contact; a pair outside them that would
        /// break grows them) | "single" (the zone only) | "all" (no condensation).
        /// docs/quasi_static.md §4.2–4.3
        std::string zone = "auto";
        double zone_margin = 0.0;       ///< m; 0 = automatic (half the contact width)
        double inner_zone_margin = 0.0; ///< m; 0 = automatic (a quarter of zone_margin)
        /// Solves whose check outside the zone is done together (one back substitution for
        /// all; a violation found late restarts the run with a larger zone). ≥ 1
        int zone_check_batch = 16;
        /// A checked solve in which a pair outside the zone reaches this fraction of the zone's
        /// largest failure index grows the zone in place, before a later check would find it
        /// critical and restart the run; 0 = off. [0, 1); docs/quasi_static.md §4.4
        double zone_warning = 0.9;
        /// Quasi-static: BLAS threads of the zone's one-time factorisation and of the batched
        /// back substitutions (≥ 1). Faster on an idle machine; the results then differ from one
        /// thread's at round-off, and beside another busy process threaded BLAS is several
        /// times slower.
        int blas_threads = 1;
        bool operator==(const Run&) const = default;
    } run;

    struct Output {
        int snapshots = 20; ///< number of VTU frames over the run (≥ 0; first and last included)
        int load_rows = 2000; ///< approximate number of rows in load.csv (≥ 1)
        bool pairs = true;    ///< also write the pairs as VTU lines
        bool progress = true; ///< progress display on stderr
        /// Nominal stress (Pa) at which the stress profile of the support body's surface row is
        /// written to profile.csv (the first time it is reached); 0 = no profile.
        double profile_stress = 0.0;
        bool operator==(const Output&) const = default;
    } output;

    bool operator==(const Config&) const = default;
};

/// Parses a TOML document. `overrides` are "dotted.key=value" strings (the CLI's --set), applied
/// before validation; a value that is not valid TOML is taken as a bare string. `source` names
/// the document in messages. Throws ConfigError naming the key for syntax errors, unknown keys,
/// wrong types and invalid values.
Config parse_config(const std::string& text, const std::vector<std::string>& overrides = {},
                    const std::string& source = "<config>");

/// Reads and parses a file (ConfigError with the file name when it cannot be read).
Config load_config(const std::string& path, const std::vector<std::string>& overrides = {});

/// The fully resolved configuration as TOML (every key, defaults filled in), such that
/// parse_config(to_toml(c)) == c.
std::string to_toml(const Config& c);

} // namespace mcafrac

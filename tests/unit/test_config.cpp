// Tests of the TOML configuration module (src/io/config.cpp): defaults, every key, round trip,
// --set overrides and the catalogue of malformed inputs in tests/fixtures/bad_config.
#include "io/config.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#ifndef MCAFRAC_FIXTURE_DIR
#error "MCAFRAC_FIXTURE_DIR must name the tests/fixtures directory"
#endif

namespace mcafrac {
namespace {

/// The ConfigError thrown by parse_config (fails the test when nothing is thrown).
ConfigError parse_error(const std::string& text, const std::vector<std::string>& overrides = {}) {
    try {
        parse_config(text, overrides, "test.toml");
    } catch (const ConfigError& e) {
        return e;
    }
    ADD_FAILURE() << "no ConfigError for:\n" << text;
    return ConfigError("", "");
}

/// A document setting every key to a value different from its default.
const char* const every_key_toml = R"(version = 1

[geometry]
sample = "punch"
element_size = 1e-3
half_space_width = 0.2
half_space_height = 0.25
punch_width = 0.04
punch_height = 0.05
width = 0.06
height = 0.07

[materials.punch]
youngs_modulus = 70e9
poisson_ratio = 0.33
density = 2700

[materials.half_space]
youngs_modulus = 110e9
poisson_ratio = -0.2
density = 4500.5

[model]
plane = "stress"
damping_ratio = 0.25

[loading]
mode = "shear"
strain_rate = 1.5
velocity = 0.02
ramp_time = 1e-5

[fracture]
criterion = "drucker_prager"
threshold = 150e6
compressive_strength = 450e6
pairs = "interface"
size_exponent = -0.5
reference_size = 2e-3
friction = 0.0

[run]
max_displacement = 5e-5
time_step = 1e-8
time_step_factor = 1
max_steps = 123456789012
stop_at_detachment = false
detachment_fraction = 0.1
detachment_hold = 2e-6

[output]
snapshots = 0
load_rows = 1
pairs = false
progress = false
)";

Config every_key_expected() {
    Config c;
    c.geometry = {"punch", 1e-3, 0.2, 0.25, 0.04, 0.05, 0.06, 0.07};
    c.materials["punch"] = {"punch", 70e9, 0.33, 2700};
    c.materials["half_space"] = {"half_space", 110e9, -0.2, 4500.5};
    c.model = {Plane::stress, 0.25};
    c.loading = {"shear", 1.5, 0.02, 1e-5};
    c.fracture = {"drucker_prager", 150e6, 450e6, "interface", -0.5, 2e-3, 0.0};
    c.run = {5e-5, 1e-8, 1.0, 123456789012L, false, 0.1, 2e-6};
    c.output = {0, 1, false, false};
    return c;
}

TEST(Config, MinimalFileGivesDefaults) {
    const Config c = parse_config("version = 1\n");
    Config expected;
    expected.materials["punch"] = {"punch", 200e9, 0.3, 7800};
    expected.materials["half_space"] = {"half_space", 200e9, 0.3, 7800};
    EXPECT_EQ(c, expected);
    EXPECT_EQ(c.version, config_version);
    EXPECT_EQ(c.geometry.sample, "punch");
    EXPECT_DOUBLE_EQ(c.geometry.element_size, 2e-3);
    EXPECT_EQ(c.model.plane, Plane::strain);
    EXPECT_EQ(c.fracture.criterion, "none");
    EXPECT_EQ(c.output.load_rows, 2000);
}

TEST(Config, BlockSampleGetsOnlyTheBlockMaterial) {
    const Config c = parse_config("version = 1\ngeometry.sample = \"block\"\n");
    ASSERT_EQ(c.materials.size(), 1u);
    EXPECT_EQ(c.materials.at("block"), (Material{"block", 200e9, 0.3, 7800}));
}

TEST(Config, PartialMaterialGetsDefaultsForMissingKeys) {
    const Config c = parse_config("version = 1\n[materials.punch]\npoisson_ratio = 0.25\n");
    EXPECT_EQ(c.materials.at("punch"), (Material{"punch", 200e9, 0.25, 7800}));
    EXPECT_EQ(c.materials.at("half_space"), (Material{"half_space", 200e9, 0.3, 7800}));
}

TEST(Config, EveryKeyIsRead) {
    const Config c = parse_config(every_key_toml);
    const Config expected = every_key_expected();
    EXPECT_EQ(c.geometry, expected.geometry);
    EXPECT_EQ(c.materials, expected.materials);
    EXPECT_EQ(c.model, expected.model);
    EXPECT_EQ(c.loading, expected.loading);
    EXPECT_EQ(c.fracture, expected.fracture);
    EXPECT_EQ(c.run, expected.run);
    EXPECT_EQ(c.output, expected.output);
    EXPECT_EQ(c, expected);
}

TEST(Config, BlockGeometryKeysAreRead) {
    const Config c =
        parse_config("version = 1\n[geometry]\nsample = \"block\"\nwidth = 0.01\nheight = 0.02\n"
                     "element_size = 0.01\n[materials.block]\nyoungs_modulus = 1e9\n");
    EXPECT_EQ(c.geometry.sample, "block");
    EXPECT_DOUBLE_EQ(c.geometry.width, 0.01);
    EXPECT_DOUBLE_EQ(c.geometry.height, 0.02);
    EXPECT_DOUBLE_EQ(c.materials.at("block").youngs_modulus, 1e9);
}

TEST(Config, IntegerAcceptedForFloat) {
    const Config c = parse_config("version = 1\nrun.time_step_factor = 1\n");
    EXPECT_DOUBLE_EQ(c.run.time_step_factor, 1.0);
}

TEST(Config, ResolvedTomlHeaderAndSectionOrder) {
    const std::string t = to_toml(parse_config("version = 1\n"));
    EXPECT_EQ(t.rfind("# mcafrac resolved configuration\n", 0), 0u);
    const std::vector<std::string> order = {
        "version = 1",       "[geometry]", "[materials.half_space]",
        "[materials.punch]", "[model]",    "[loading]",
        "[fracture]",        "[run]",      "[output]"};
    std::size_t at = 0;
    for (const auto& marker : order) {
        const std::size_t found = t.find(marker, at);
        ASSERT_NE(found, std::string::npos) << marker << " missing or out of order in\n" << t;
        at = found;
    }
}

TEST(Config, FloatsStayFloatsInResolvedToml) {
    const std::string t = to_toml(parse_config("version = 1\n"));
    EXPECT_NE(t.find("density = 7800.0"), std::string::npos) << t;
    EXPECT_NE(t.find("max_displacement = 2e-05"), std::string::npos) << t;
    EXPECT_NE(t.find("velocity = 0.0"), std::string::npos) << t;
}

TEST(Config, RoundTripDefaults) {
    const Config c = parse_config("version = 1\n");
    EXPECT_EQ(parse_config(to_toml(c)), c);
}

TEST(Config, RoundTripEveryKeyChanged) {
    const Config c = parse_config(every_key_toml);
    const std::string t = to_toml(c);
    EXPECT_EQ(parse_config(t), c) << t;
}

TEST(Config, RoundTripBlockAndAwkwardDoubles) {
    Config c = parse_config("version = 1\ngeometry.sample = \"block\"\n");
    c.geometry.width = 0.1 + 0.2; // 0.30000000000000004
    c.geometry.height = 1.0 / 3.0;
    c.geometry.element_size = 1e-3 / 7.0;
    c.materials.at("block").youngs_modulus = 1e300;
    c.materials.at("block").density = std::nextafter(7800.0, 8000.0);
    c.fracture.size_exponent = -0.0;
    c.loading.strain_rate = 1234567.0;
    c.run.max_steps = 9007199254740993L; // not representable as a double
    const std::string t = to_toml(c);
    EXPECT_EQ(parse_config(t), c) << t;
}

TEST(Config, UnselectedGeometryKeysRoundTrip) {
    const Config c = parse_config("version = 1\ngeometry.width = 0.5\ngeometry.height = 0.6\n");
    EXPECT_DOUBLE_EQ(c.geometry.width, 0.5);
    EXPECT_EQ(parse_config(to_toml(c)), c);
}

TEST(Config, OverrideFloat) {
    const Config c = parse_config("version = 1\n", {"geometry.element_size=0.001"});
    EXPECT_DOUBLE_EQ(c.geometry.element_size, 1e-3);
}

TEST(Config, OverrideBareAndQuotedString) {
    EXPECT_EQ(parse_config("version = 1\n", {"model.plane=stress"}).model.plane, Plane::stress);
    EXPECT_EQ(parse_config("version = 1\n", {"model.plane=\"stress\""}).model.plane, Plane::stress);
    EXPECT_EQ(parse_config("version = 1\n", {" loading.mode = shear "}).loading.mode, "shear");
}

TEST(Config, OverrideBool) {
    const Config c = parse_config("version = 1\n", {"output.progress=false"});
    EXPECT_FALSE(c.output.progress);
}

TEST(Config, OverrideCreatesTables) {
    const Config c = parse_config("version = 1\n", {"materials.punch.density=2700"});
    EXPECT_DOUBLE_EQ(c.materials.at("punch").density, 2700);
    EXPECT_DOUBLE_EQ(c.materials.at("punch").youngs_modulus, 200e9);
}

TEST(Config, OverrideBeatsFileValue) {
    const Config c = parse_config("version = 1\n[run]\nmax_steps = 10\n",
                                  {"run.max_steps=20", "run.max_steps=30"});
    EXPECT_EQ(c.run.max_steps, 30);
}

TEST(Config, OverrideUnknownKeyIsError) {
    const ConfigError e = parse_error("version = 1\n", {"run.max_step=20"});
    EXPECT_EQ(e.key(), "run.max_step");
    EXPECT_NE(std::string(e.what()).find("did you mean run.max_steps?"), std::string::npos);
}

TEST(Config, OverrideValueIsValidated) {
    const ConfigError e = parse_error("version = 1\n", {"model.damping_ratio=1.5"});
    EXPECT_EQ(e.key(), "model.damping_ratio");
    const ConfigError t = parse_error("version = 1\n", {"output.snapshots=many"});
    EXPECT_EQ(t.key(), "output.snapshots");
    EXPECT_NE(std::string(t.what()).find("expected integer, found string"), std::string::npos);
}

TEST(Config, MalformedOverride) {
    EXPECT_EQ(parse_error("version = 1\n", {"geometry.element_size"}).key(),
              "geometry.element_size");
    EXPECT_EQ(parse_error("version = 1\n", {"=3"}).key(), "=3");
    EXPECT_EQ(parse_error("version = 1\n", {"geometry..x=3"}).key(), "geometry..x=3");
}

TEST(Config, SyntaxErrorNamesSourceAndLine) {
    const ConfigError e = parse_error("version = 1\n\n[run\n");
    EXPECT_EQ(e.key(), "test.toml:3");
}

TEST(Config, ErrorMessageHasFilePosition) {
    const ConfigError e = parse_error("version = 1\n[model]\n\ndamping_ratio = 2.0\n");
    EXPECT_EQ(e.key(), "model.damping_ratio");
    EXPECT_NE(std::string(e.what()).find("(test.toml:4)"), std::string::npos) << e.what();
}

TEST(Config, LoadConfigMissingFile) {
    const std::string path = "/nonexistent/mcafrac/case.toml";
    try {
        load_config(path);
        FAIL() << "no error";
    } catch (const ConfigError& e) {
        EXPECT_EQ(e.key(), path);
        EXPECT_NE(std::string(e.what()).find("cannot read file: No such file"), std::string::npos)
            << e.what();
    }
}

TEST(Config, LoadConfigReadsFileAndAppliesOverrides) {
    const auto path = std::filesystem::temp_directory_path() / "mcafrac_test_config_load.toml";
    {
        std::ofstream out(path);
        out << every_key_toml;
    }
    const Config c = load_config(path.string(), {"output.snapshots=7"});
    std::filesystem::remove(path);
    Config expected = every_key_expected();
    expected.output.snapshots = 7;
    EXPECT_EQ(c, expected);
}

struct Expectation {
    std::string key;
    std::string substring;
};

/// Parses the first line "# expect: <key> | <substring>"; "<file>" in the key is the file path.
Expectation read_expectation(const std::filesystem::path& file) {
    std::ifstream in(file);
    std::string line;
    std::getline(in, line);
    const std::string prefix = "# expect: ";
    const auto bar = line.find(" | ");
    if (line.rfind(prefix, 0) != 0 || bar == std::string::npos)
        return {};
    Expectation e{line.substr(prefix.size(), bar - prefix.size()), line.substr(bar + 3)};
    if (e.key.rfind("<file>", 0) == 0)
        e.key = file.string() + e.key.substr(6);
    return e;
}

TEST(Config, BadConfigCatalogue) {
    const std::filesystem::path dir = std::filesystem::path(MCAFRAC_FIXTURE_DIR) / "bad_config";
    std::vector<std::filesystem::path> files;
    for (const auto& entry : std::filesystem::directory_iterator(dir))
        if (entry.path().extension() == ".toml")
            files.push_back(entry.path());
    std::sort(files.begin(), files.end());

    int checked = 0;
    for (const auto& file : files) {
        SCOPED_TRACE(file.filename().string());
        const Expectation expect = read_expectation(file);
        ASSERT_FALSE(expect.key.empty()) << "first line must be '# expect: <key> | <substring>'";
        try {
            load_config(file.string());
            ADD_FAILURE() << "no ConfigError";
        } catch (const ConfigError& e) {
            EXPECT_EQ(e.key(), expect.key) << e.what();
            EXPECT_NE(std::string(e.what()).find(expect.substring), std::string::npos)
                << "message: " << e.what() << "\nexpected to contain: " << expect.substring;
        }
        ++checked;
    }
    EXPECT_GE(checked, 30);
}

} // namespace
} // namespace mcafrac

namespace mcafrac {
namespace {

TEST(Config, RunSolverChoices) {
    EXPECT_EQ(parse_config("version = 1\n").run.solver, "explicit");
    EXPECT_EQ(parse_config("version = 1\n[run]\nsolver = \"quasi_static\"\n").run.solver,
              "quasi_static");
    EXPECT_EQ(parse_config("version = 1\n", {"run.solver=quasi_static"}).run.solver,
              "quasi_static");
    const ConfigError e = parse_error("version = 1\n[run]\nsolver = \"implicit\"\n");
    EXPECT_EQ(e.key(), "run.solver");
    EXPECT_NE(std::string(e.what()).find("quasi_static"), std::string::npos) << e.what();
}

} // namespace
} // namespace mcafrac

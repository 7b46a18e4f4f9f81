// TOML configuration: one schema table (section, key, type, unit, valid range) drives the
// unknown-key check, the typed reading with range checks, and the resolved-config writer.
#include "io/config.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string_view>
#include <utility>
#include <variant>

namespace mcafrac {
namespace {

constexpr double inf = std::numeric_limits<double>::infinity();

// ---------------------------------------------------------------------------------------------
// Formatting helpers

/// Shortest text that reads back to exactly `v` ("0.02", "2e-05", "200000000000" -> "2e+11").
std::string format_number(double v) {
    char buf[64];
    const auto res = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, res.ptr);
}

/// A TOML float literal for `v` that round-trips exactly and is never read back as an integer.
std::string toml_float(double v) {
    std::string s = format_number(v);
    if (s.find_first_of(".en") == std::string::npos) // 'n' covers nan / inf
        s += ".0";
    return s;
}

std::string toml_string(std::string_view s) {
    std::string out = "\"";
    for (const char ch : s) {
        const auto u = static_cast<unsigned char>(ch);
        if (ch == '"' || ch == '\\') {
            out += '\\';
            out += ch;
        } else if (u < 0x20 || u == 0x7f) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", u);
            out += buf;
        } else {
            out += ch;
        }
    }
    return out + "\"";
}

/// A key as written in a TOML table header: bare when possible, quoted otherwise.
std::string toml_key(std::string_view k) {
    const bool bare = !k.empty() && std::all_of(k.begin(), k.end(), [](char ch) {
        return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-';
    });
    return bare ? std::string(k) : toml_string(k);
}

/// The items joined by `sep`.
std::string join(const std::vector<std::string>& items, std::string_view sep) {
    std::string out;
    for (std::size_t i = 0; i < items.size(); ++i) {
        if (i > 0)
            out += sep;
        out += items[i];
    }
    return out;
}

std::string quoted_list(const std::vector<std::string>& items) {
    std::vector<std::string> quoted;
    for (const auto& item : items)
        quoted.push_back(toml_string(item));
    return join(quoted, ", ");
}

std::string type_name(toml::node_type t) {
    switch (t) {
    case toml::node_type::table:
        return "table";
    case toml::node_type::array:
        return "array";
    case toml::node_type::string:
        return "string";
    case toml::node_type::integer:
        return "integer";
    case toml::node_type::floating_point:
        return "float";
    case toml::node_type::boolean:
        return "boolean";
    case toml::node_type::date:
        return "date";
    case toml::node_type::time:
        return "time";
    case toml::node_type::date_time:
        return "date-time";
    case toml::node_type::none:
        break;
    }
    return "nothing";
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
    std::vector<std::size_t> row(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j)
        row[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        std::size_t diag = row[0];
        row[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            const std::size_t up = row[j];
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] != b[j - 1] ? 1 : 0)});
            diag = up;
        }
    }
    return row[b.size()];
}

/// Whether `candidate` is a plausible intended spelling of the unknown `key` (same depth): a few
/// edits (at most a third of its last component, at least 2), the same last component in another
/// table (a misplaced key), or a truncated last component in the same table.
bool plausible(const std::string& key, const std::string& candidate, std::size_t distance) {
    const auto split = [](const std::string& k) {
        const auto dot = k.rfind('.');
        return dot == std::string::npos
                   ? std::pair<std::string, std::string>{"", k}
                   : std::pair<std::string, std::string>{k.substr(0, dot), k.substr(dot + 1)};
    };
    const auto [key_table, key_name] = split(key);
    const auto [table, name] = split(candidate);
    return distance <= std::max<std::size_t>(2, name.size() / 3) || key_name == name ||
           (key_table == table && key_name.size() >= 4 && name.rfind(key_name, 0) == 0);
}

/// "; did you mean X?" for the closest plausible candidate, or "".
std::string suggestion(const std::string& key, const std::vector<std::string>& candidates) {
    const auto depth = [](const std::string& k) { return std::count(k.begin(), k.end(), '.'); };
    const std::string* best = nullptr;
    std::size_t best_distance = 0;
    for (const auto& c : candidates) {
        if (depth(c) != depth(key))
            continue;
        const std::size_t d = edit_distance(key, c);
        if (plausible(key, c, d) && (!best || d < best_distance)) {
            best = &c;
            best_distance = d;
        }
    }
    return best ? "; did you mean " + *best + "?" : "";
}

std::string dotted(const std::vector<std::string>& path) {
    return join(path, ".");
}

// ---------------------------------------------------------------------------------------------
// Schema

/// Valid interval of a numeric key; an infinite bound means "no bound on that side".
struct Range {
    double lo = -inf;
    double hi = inf;
    bool lo_open = false;
    bool hi_open = false;

    bool contains(double v) const {
        return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
    }
    std::string describe() const {
        if (std::isfinite(lo) && std::isfinite(hi))
            return std::string("in ") + (lo_open ? "(" : "[") + format_number(lo) + ", " +
                   format_number(hi) + (hi_open ? ")" : "]");
        if (std::isfinite(lo))
            return (lo_open ? "> " : ">= ") + format_number(lo);
        if (std::isfinite(hi))
            return (hi_open ? "< " : "<= ") + format_number(hi);
        return "finite";
    }
};

Range any() {
    return {};
}
Range gt(double lo) {
    return {lo, inf, true, false};
}
Range ge(double lo) {
    return {lo, inf, false, false};
}
/// between('(', -1, 0.5, ')') is the open interval (-1, 0.5).
Range between(char open, double lo, double hi, char close) {
    return {lo, hi, open == '(', close == ')'};
}

const std::vector<std::string> plane_names = {"strain", "stress"}; // index = Plane value
static_assert(static_cast<int>(Plane::strain) == 0 && static_cast<int>(Plane::stress) == 1);

/// Where a key's value lives in Config, which also fixes its TOML type.
using Ref = std::variant<double*, long*, int*, bool*, std::string*, Plane*>;

struct Field {
    std::string name; ///< key inside its table
    Ref ref;
    std::string unit = {};                 ///< SI unit, written as a comment by to_toml
    Range range = {};                      ///< numeric keys
    std::vector<std::string> choices = {}; ///< string keys: the allowed values
};

struct Section {
    std::vector<std::string> path; ///< table path, e.g. {"materials", "punch"}
    std::vector<Field> fields;
};

Material default_material(const std::string& name) {
    return {name, 200e9, 0.3, 7800.0};
}

std::vector<std::string> required_materials(const std::string& sample) {
    if (sample == "block")
        return {"block"};
    return {"half_space", "punch"};
}

Section material_section(const std::string& name, Material& m) {
    return {{"materials", name},
            {
                {"youngs_modulus", &m.youngs_modulus, "Pa", gt(0)},
                {"poisson_ratio", &m.poisson_ratio, "", between('(', -1, 0.5, ')')},
                {"density", &m.density, "kg/m^3", gt(0)},
            }};
}

/// Every section of `c` (except `version`) in file order, with fields pointing into `c`.
/// Material sections are generated for the names present in c.materials.
std::vector<Section> schema(Config& c) {
    auto& g = c.geometry;
    auto& l = c.loading;
    auto& f = c.fracture;
    auto& r = c.run;
    auto& o = c.output;
    std::vector<Section> s;
    s.push_back({{"geometry"},
                 {
                     {"sample", &g.sample, "", any(), {"punch", "block"}},
                     {"element_size", &g.element_size, "m", gt(0)},
                     {"half_space_width", &g.half_space_width, "m", gt(0)},
                     {"half_space_height", &g.half_space_height, "m", gt(0)},
                     {"punch_width", &g.punch_width, "m", gt(0)},
                     {"punch_height", &g.punch_height, "m", gt(0)},
                     {"width", &g.width, "m", gt(0)},
                     {"height", &g.height, "m", gt(0)},
                 }});
    for (auto& [name, m] : c.materials)
        s.push_back(material_section(name, m));
    s.push_back({{"model"},
                 {
                     {"plane", &c.model.plane, "", any(), plane_names},
                     {"damping_ratio", &c.model.damping_ratio, "", between('[', 0, 1, ')')},
                 }});
    s.push_back({{"loading"},
                 {
                     {"mode", &l.mode, "", any(), {"tension", "shear"}},
                     {"strain_rate", &l.strain_rate, "1/s", gt(0)},
                     {"velocity", &l.velocity, "m/s", ge(0)},
                     {"ramp_time", &l.ramp_time, "s", ge(0)},
                 }});
    s.push_back({{"fracture"},
                 {
                     {"criterion",
                      &f.criterion,
                      "",
                      any(),
                      {"none", "von_mises", "drucker_prager", "mohr_coulomb", "max_normal"}},
                     {"threshold", &f.threshold, "Pa", gt(0)},
                     {"compressive_strength", &f.compressive_strength, "Pa", ge(0)},
                     {"pairs", &f.pairs, "", any(), {"all", "interface"}},
                     {"size_exponent", &f.size_exponent, "", any()},
                     {"reference_size", &f.reference_size, "m", gt(0)},
                     {"friction", &f.friction, "", ge(0)},
                     {"pair_tensor", &f.pair_tensor, "", any(), {"mean", "face"}},
                     {"max_normal_stress", &f.max_normal_stress, "", any(), {"face", "principal"}},
                 }});
    s.push_back({{"run"},
                 {
                     {"max_displacement", &r.max_displacement, "m", gt(0)},
                     {"time_step", &r.time_step, "s", ge(0)},
                     {"time_step_factor", &r.time_step_factor, "", between('(', 0, 1, ']')},
                     {"max_steps", &r.max_steps, "", ge(0)},
                     {"stop_at_detachment", &r.stop_at_detachment},
                     {"detachment_fraction", &r.detachment_fraction, "", between('(', 0, 1, ')')},
                     {"detachment_hold", &r.detachment_hold, "s", ge(0)},
                     {"checkpoint_every", &r.checkpoint_every, "", ge(0)},
                     {"checkpoint_interval", &r.checkpoint_interval, "s", ge(0)},
                     {"solver", &r.solver, "", any(), {"explicit", "quasi_static"}},
                     {"static_path", &r.static_path, "", any(), {"proportional", "incremental"}},
                     {"zone", &r.zone, "", any(), {"auto", "single", "all"}},
                     {"zone_margin", &r.zone_margin, "m", ge(0)},
                     {"inner_zone_margin", &r.inner_zone_margin, "m", ge(0)},
                     {"zone_check_batch", &r.zone_check_batch, "", ge(1)},
                     {"zone_warning", &r.zone_warning, "", between('[', 0, 1, ')')},
                     {"blas_threads", &r.blas_threads, "", ge(1)},
                 }});
    s.push_back({{"output"},
                 {
                     {"snapshots", &o.snapshots, "", ge(0)},
                     {"load_rows", &o.load_rows, "", ge(1)},
                     {"pairs", &o.pairs},
                     {"progress", &o.progress},
                     {"profile_stress", &o.profile_stress, "Pa", ge(0)},
                 }});
    return s;
}

const char* expected_type(const Ref& ref) {
    struct {
        const char* operator()(double*) const { return "float"; }
        const char* operator()(long*) const { return "integer"; }
        const char* operator()(int*) const { return "integer"; }
        const char* operator()(bool*) const { return "boolean"; }
        const char* operator()(std::string*) const { return "string"; }
        const char* operator()(Plane*) const { return "string"; }
    } visitor;
    return std::visit(visitor, ref);
}

std::string value_text(const Ref& ref) {
    struct {
        std::string operator()(double* v) const { return toml_float(*v); }
        std::string operator()(long* v) const { return std::to_string(*v); }
        std::string operator()(int* v) const { return std::to_string(*v); }
        std::string operator()(bool* v) const { return *v ? "true" : "false"; }
        std::string operator()(std::string* v) const { return toml_string(*v); }
        std::string operator()(Plane* v) const {
            return toml_string(plane_names.at(static_cast<std::size_t>(*v)));
        }
    } visitor;
    return std::visit(visitor, ref);
}

// ---------------------------------------------------------------------------------------------
// Reading

/// Validating reader over one parsed document (overrides already applied).
class Reader {
public:
    explicit Reader(const toml::table& doc) : doc_(doc) {}

    /// Throws ConfigError(key, reason), adding the file position when the key is in the file.
    [[noreturn]] void fail(const std::string& key, const std::string& reason) const {
        std::string where;
        if (const toml::node* n = find(key)) {
            const auto& src = n->source();
            if (src.path && src.begin.line > 0)
                where = " (" + *src.path + ":" + std::to_string(src.begin.line) + ")";
        }
        throw ConfigError(key, reason + where);
    }

    /// The node at a dotted key, or nullptr.
    const toml::node* find(std::string_view key) const {
        const toml::node* n = &doc_;
        while (n) {
            const auto dot = key.find('.');
            const toml::table* t = n->as_table();
            n = t ? t->get(key.substr(0, dot)) : nullptr;
            if (dot == std::string_view::npos)
                return n;
            key.remove_prefix(dot + 1);
        }
        return nullptr;
    }

    int read_version() const {
        const toml::node* n = doc_.get("version");
        if (!n)
            fail("version", "required key missing (this build reads version " +
                                std::to_string(config_version) + ")");
        if (!n->is_integer())
            fail("version", "expected integer, found " + type_name(n->type()));
        const auto v = n->as_integer()->get();
        if (v != config_version)
            fail("version", "version " + std::to_string(v) +
                                " is not supported; this build reads version " +
                                std::to_string(config_version));
        return config_version;
    }

    /// Every key of the document must be `version`, a table of the schema or a field of one.
    void check_known_keys(const std::vector<Section>& known) const {
        std::vector<std::string> candidates = {"version"};
        for (const auto& s : known) {
            for (std::size_t i = 1; i <= s.path.size(); ++i)
                candidates.push_back(dotted({s.path.begin(), s.path.begin() + i}));
            for (const auto& f : s.fields)
                candidates.push_back(dotted(s.path) + "." + f.name);
        }
        std::vector<std::string> path;
        check_table(doc_, path, known, candidates);
    }

    /// Reads every field of `s` present in the document into the Config the fields point to.
    void read(const Section& s) const {
        for (const auto& f : s.fields) {
            const std::string key = dotted(s.path) + "." + f.name;
            if (const toml::node* n = find(key))
                std::visit([&](auto* target) { assign(key, f, *n, *target); }, f.ref);
        }
    }

private:
    void check_table(const toml::table& t, std::vector<std::string>& path,
                     const std::vector<Section>& known,
                     const std::vector<std::string>& candidates) const {
        for (auto&& [k, node] : t) {
            path.emplace_back(k.str());
            const std::string key = dotted(path);
            const auto is_field = [&](const Section& s) {
                return s.path.size() + 1 == path.size() &&
                       std::equal(s.path.begin(), s.path.end(), path.begin()) &&
                       std::any_of(s.fields.begin(), s.fields.end(),
                                   [&](const Field& f) { return f.name == path.back(); });
            };
            const auto is_table = [&](const Section& s) {
                return path.size() <= s.path.size() &&
                       std::equal(path.begin(), path.end(), s.path.begin());
            };
            if (key == "version" || std::any_of(known.begin(), known.end(), is_field)) {
                // value type is checked when the field is read
            } else if (std::any_of(known.begin(), known.end(), is_table)) {
                if (!node.is_table())
                    fail(key, "expected table, found " + type_name(node.type()));
                check_table(*node.as_table(), path, known, candidates);
            } else {
                fail(key, "unknown key" + suggestion(key, candidates));
            }
            path.pop_back();
        }
    }

    [[noreturn]] void wrong_type(const std::string& key, const Field& f,
                                 const toml::node& n) const {
        fail(key,
             std::string("expected ") + expected_type(f.ref) + ", found " + type_name(n.type()));
    }

    void check_range(const std::string& key, const Range& range, double v,
                     const std::string& text) const {
        if (!range.contains(v))
            fail(key, "must be " + range.describe() + ", got " + text);
    }

    void assign(const std::string& key, const Field& f, const toml::node& n, double& out) const {
        if (n.is_integer())
            out = static_cast<double>(n.as_integer()->get());
        else if (n.is_floating_point())
            out = n.as_floating_point()->get();
        else
            wrong_type(key, f, n);
        if (!std::isfinite(out))
            fail(key, "must be a finite number, got " + format_number(out));
        check_range(key, f.range, out, format_number(out));
    }

    void assign(const std::string& key, const Field& f, const toml::node& n, long& out) const {
        if (!n.is_integer())
            wrong_type(key, f, n);
        const std::int64_t v = n.as_integer()->get();
        check_range(key, f.range, static_cast<double>(v), std::to_string(v));
        out = static_cast<long>(v);
    }

    void assign(const std::string& key, const Field& f, const toml::node& n, int& out) const {
        if (!n.is_integer())
            wrong_type(key, f, n);
        const std::int64_t v = n.as_integer()->get();
        Range range = f.range;
        range.hi = std::min(range.hi, static_cast<double>(INT_MAX));
        check_range(key, range, static_cast<double>(v), std::to_string(v));
        out = static_cast<int>(v);
    }

    void assign(const std::string& key, const Field& f, const toml::node& n, bool& out) const {
        if (!n.is_boolean())
            wrong_type(key, f, n);
        out = n.as_boolean()->get();
    }

    /// The index of the string value in f.choices.
    std::size_t choice(const std::string& key, const Field& f, const toml::node& n) const {
        if (!n.is_string())
            wrong_type(key, f, n);
        const std::string& v = n.as_string()->get();
        const auto it = std::find(f.choices.begin(), f.choices.end(), v);
        if (it == f.choices.end())
            fail(key, "must be one of " + quoted_list(f.choices) + "; got " + toml_string(v));
        return static_cast<std::size_t>(it - f.choices.begin());
    }

    void assign(const std::string& key, const Field& f, const toml::node& n,
                std::string& out) const {
        out = f.choices.at(choice(key, f, n));
    }

    void assign(const std::string& key, const Field& f, const toml::node& n, Plane& out) const {
        out = static_cast<Plane>(choice(key, f, n));
    }

    const toml::table& doc_;
};

/// Material names given in the document's [materials] table.
std::vector<std::string> material_names(const toml::table& doc) {
    std::vector<std::string> names;
    if (const toml::table* t = doc["materials"].as_table())
        for (auto&& [k, node] : *t)
            names.emplace_back(k.str());
    return names;
}

/// Constraints between keys, checked once every key has passed its own range check.
void check_relations(const Config& c, const Reader& r) {
    const auto& g = c.geometry;
    using Dim = std::pair<const char*, double>;
    const std::vector<Dim> dims = g.sample == "punch"
                                      ? std::vector<Dim>{{"punch_width", g.punch_width},
                                                         {"punch_height", g.punch_height},
                                                         {"half_space_width", g.half_space_width},
                                                         {"half_space_height", g.half_space_height}}
                                      : std::vector<Dim>{{"width", g.width}, {"height", g.height}};
    if (g.sample == "punch" && g.punch_width >= g.half_space_width)
        r.fail("geometry.punch_width", format_number(g.punch_width) +
                                           " m must be smaller than geometry.half_space_width = " +
                                           format_number(g.half_space_width) + " m");
    const auto smallest = std::min_element(
        dims.begin(), dims.end(), [](const Dim& a, const Dim& b) { return a.second < b.second; });
    if (g.element_size > smallest->second)
        r.fail("geometry.element_size", format_number(g.element_size) +
                                            " m is larger than geometry." + smallest->first +
                                            " = " + format_number(smallest->second) + " m");

    const auto& f = c.fracture;
    if (f.criterion == "drucker_prager" || f.criterion == "mohr_coulomb") {
        if (f.compressive_strength <= 0)
            r.fail("fracture.compressive_strength",
                   "must be given (> 0) when fracture.criterion = " + toml_string(f.criterion));
        if (f.compressive_strength < f.threshold)
            r.fail("fracture.compressive_strength",
                   "must be >= fracture.threshold = " + format_number(f.threshold) + " Pa, got " +
                       format_number(f.compressive_strength) + " Pa");
    }
}

std::string trim(std::string_view s) {
    const auto b = s.find_first_not_of(" \t");
    const auto e = s.find_last_not_of(" \t");
    return b == std::string_view::npos ? std::string() : std::string(s.substr(b, e - b + 1));
}

/// Sets "dotted.key=value" in `doc`, creating intermediate tables. The value is parsed as a
/// TOML value; when that fails it is taken as a bare string.
void apply_override(toml::table& doc, const std::string& override_text) {
    const auto eq = override_text.find('=');
    if (eq == std::string::npos)
        throw ConfigError(override_text, "override must have the form dotted.key=value");
    const std::string key = trim(std::string_view(override_text).substr(0, eq));
    const std::string text = trim(std::string_view(override_text).substr(eq + 1));

    std::vector<std::string> parts;
    for (std::size_t start = 0;;) {
        const auto dot = key.find('.', start);
        parts.push_back(trim(std::string_view(key).substr(start, dot - start)));
        if (dot == std::string::npos)
            break;
        start = dot + 1;
    }
    if (std::any_of(parts.begin(), parts.end(), [](const std::string& p) { return p.empty(); }))
        throw ConfigError(override_text, "override has an empty key (expected dotted.key=value)");

    toml::table* t = &doc;
    for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
        if (toml::node* n = t->get(parts[i]); !n || !n->is_table())
            t->insert_or_assign(parts[i], toml::table{});
        t = t->get(parts[i])->as_table();
    }
    try {
        toml::table parsed = toml::parse(std::string_view("v = " + text + "\n"));
        if (toml::node* v = parsed.get("v"); v && parsed.size() == 1) {
            v->visit([&](auto& value) { t->insert_or_assign(parts.back(), value); });
            return;
        }
    } catch (const toml::parse_error&) {
        // not a TOML value: a bare string
    }
    t->insert_or_assign(parts.back(), text);
}

} // namespace

Config parse_config(const std::string& text, const std::vector<std::string>& overrides,
                    const std::string& source) {
    toml::table doc;
    try {
        doc = toml::parse(std::string_view(text), std::string_view(source));
    } catch (const toml::parse_error& e) {
        const auto& pos = e.source().begin;
        throw ConfigError(source + ":" + std::to_string(pos.line),
                          std::string(e.description()) + " (column " + std::to_string(pos.column) +
                              ")");
    }
    for (const auto& o : overrides)
        apply_override(doc, o);

    const Reader reader(doc);
    Config c;
    c.version = reader.read_version();

    // Structure: accept any material name here; names the sample does not use fail below.
    Config all_names;
    for (const auto& name : material_names(doc))
        all_names.materials[name] = {};
    for (const auto& name : {"punch", "half_space", "block"})
        all_names.materials[name] = {};
    reader.check_known_keys(schema(all_names));

    for (const auto& s : schema(c)) // c.materials is still empty: no material sections
        reader.read(s);

    const auto required = required_materials(c.geometry.sample);
    for (const auto& name : material_names(doc)) {
        if (std::find(required.begin(), required.end(), name) == required.end()) {
            std::vector<std::string> candidates;
            for (const auto& n : required)
                candidates.push_back("materials." + n);
            reader.fail("materials." + name,
                        "material not used by geometry.sample = " + toml_string(c.geometry.sample) +
                            " (it uses " + quoted_list(required) + ")" +
                            suggestion("materials." + name, candidates));
        }
    }
    for (const auto& name : required) {
        Material& m = c.materials[name] = default_material(name);
        reader.read(material_section(name, m));
    }

    check_relations(c, reader);
    return c;
}

Config load_config(const std::string& path, const std::vector<std::string>& overrides) {
    std::FILE* file = std::fopen(path.c_str(), "rb");
    if (!file)
        throw ConfigError(path, std::string("cannot read file: ") + std::strerror(errno));
    std::string text;
    char buf[65536];
    std::size_t n = 0;
    while ((n = std::fread(buf, 1, sizeof buf, file)) > 0)
        text.append(buf, n);
    const bool failed = std::ferror(file) != 0;
    const int err = errno;
    std::fclose(file);
    if (failed)
        throw ConfigError(path, std::string("cannot read file: ") + std::strerror(err));
    return parse_config(text, overrides, path);
}

std::string to_toml(const Config& c) {
    Config copy = c; // schema() needs mutable access; nothing is modified
    std::string out = "# mcafrac resolved configuration\n";
    out += "version = " + std::to_string(c.version) + "\n";
    for (const auto& s : schema(copy)) {
        std::vector<std::string> header;
        for (const auto& p : s.path)
            header.push_back(toml_key(p));
        out += "\n[" + join(header, ".") + "]\n";
        for (const auto& f : s.fields) {
            out += f.name + " = " + value_text(f.ref);
            if (!f.unit.empty())
                out += " # " + f.unit;
            else if (!f.choices.empty())
                out += " # " + quoted_list(f.choices);
            out += "\n";
        }
    }
    return out;
}

} // namespace mcafrac

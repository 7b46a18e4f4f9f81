#include "io/output.hpp"

#include "io/file.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace mcafrac {

VtuGrid element_grid(const Simulation& sim) {
    const ElementStore& el = sim.el;
    const std::size_t n = el.n;
    VtuGrid g;
    g.x = el.x;
    g.y = el.y;
    VtuArray id{"id", 1, {}, std::vector<std::int32_t>(n), {}};
    VtuArray body{"body", 1, {}, std::vector<std::int32_t>(n), {}};
    VtuArray radius{"radius", 1, std::vector<double>(n, 0.5 * sim.model().d), {}, {}};
    VtuArray disp{"displacement", 3, std::vector<double>(3 * n, 0.0), {}, {}};
    VtuArray vel{"velocity", 3, std::vector<double>(3 * n, 0.0), {}, {}};
    VtuArray rot{"rotation", 1, el.theta, {}, {}};
    VtuArray spin{"angular_velocity", 1, el.omega, {}, {}};
    VtuArray stress{"stress", 6, std::vector<double>(6 * n, 0.0), {}, {}}; // XX YY ZZ XY YZ XZ
    VtuArray vm{"von_mises", 1, std::vector<double>(n), {}, {}};
    VtuArray mean{"mean_stress", 1, std::vector<double>(n), {}, {}};
    for (std::size_t e = 0; e < n; ++e) {
        id.i32[e] = static_cast<std::int32_t>(e);
        body.i32[e] = el.body[e];
        disp.f64[3 * e] = el.x[e] - el.x_ref[e];
        disp.f64[3 * e + 1] = el.y[e] - el.y_ref[e];
        vel.f64[3 * e] = el.vx[e];
        vel.f64[3 * e + 1] = el.vy[e];
        const Stress s{el.sxx[e], el.syy[e], el.sxy[e], el.szz[e]};
        stress.f64[6 * e] = s.xx;
        stress.f64[6 * e + 1] = s.yy;
        stress.f64[6 * e + 2] = s.zz;
        stress.f64[6 * e + 3] = s.xy;
        vm.f64[e] = s.von_mises();
        mean.f64[e] = s.mean();
    }
    g.point_data = {id, body, radius, disp, vel, rot, spin, stress, vm, mean};
    return g;
}

VtuGrid pair_grid(const Simulation& sim) {
    const PairStore& pr = sim.pr;
    VtuGrid g;
    g.x = sim.el.x;
    g.y = sim.el.y;
    g.lines.resize(2 * pr.m);
    VtuArray bonded{"bonded", 1, {}, {}, std::vector<std::uint8_t>(pr.m)};
    VtuArray state{"state", 1, {}, {}, std::vector<std::uint8_t>(pr.m)};
    VtuArray iface{"interface", 1, {}, {}, std::vector<std::uint8_t>(pr.m)};
    VtuArray sigma{"sigma", 1, std::vector<double>(pr.m), {}, {}};
    VtuArray tau{"tau", 1, std::vector<double>(pr.m), {}, {}};
    for (std::size_t p = 0; p < pr.m; ++p) {
        g.lines[2 * p] = pr.i[p];
        g.lines[2 * p + 1] = pr.j[p];
        const bool active = pr.active(p);
        bonded.u8[p] = pr.bonded[p];
        state.u8[p] = pr.bonded[p] ? 0 : (active ? 1 : 2);
        iface.u8[p] = pr.interface[p];
        sigma.f64[p] = active ? pr.sigma[p] : 0.0;
        tau.f64[p] = active ? pr.tau[p] : 0.0;
    }
    // An empty UInt8 array would be mistaken for another type; there is always ≥ 1 pair here.
    g.cell_data = {bonded, state, iface, sigma, tau};
    return g;
}

void write_text_atomic(const std::string& path, const std::string& text) {
    write_file_atomic(path, text);
}

CsvWriter::CsvWriter(const std::string& path, const std::vector<std::string>& columns)
    : path_(path), columns_(columns.size()) {
    file_ = std::fopen(path.c_str(), "w");
    if (!file_)
        throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
    for (std::size_t c = 0; c < columns.size(); ++c)
        count(std::fprintf(file_, "%s%s", c ? "," : "", columns[c].c_str()));
    count(std::fprintf(file_, "\n"));
    std::fflush(file_);
}

CsvWriter::CsvWriter(const std::string& path, std::size_t columns, std::uint64_t bytes,
                     std::uint64_t rows)
    : path_(path), columns_(columns), bytes_(bytes), rows_(rows) {
    std::string kept;
    try {
        kept = read_file(path);
    } catch (const std::runtime_error& e) {
        throw std::runtime_error(std::string(e.what()) + " (needed to resume the run)");
    }
    if (kept.size() < bytes)
        throw std::runtime_error(path + ": has " + std::to_string(kept.size()) +
                                 " bytes, fewer than the " + std::to_string(bytes) +
                                 " the checkpoint recorded");
    kept.resize(bytes);
    const auto lines = static_cast<std::uint64_t>(std::count(kept.begin(), kept.end(), '\n'));
    if (kept.empty() || kept.back() != '\n' || lines != rows + 1)
        throw std::runtime_error(path + ": its first " + std::to_string(bytes) +
                                 " bytes do not hold the header and the " + std::to_string(rows) +
                                 " rows the checkpoint recorded");
    std::error_code ec;
    std::filesystem::resize_file(path, bytes, ec);
    if (ec)
        throw std::runtime_error("cannot write " + path + ": " + ec.message());
    file_ = std::fopen(path.c_str(), "a");
    if (!file_)
        throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
}

CsvWriter::~CsvWriter() {
    if (file_)
        std::fclose(file_);
}

void CsvWriter::count(int printed) {
    if (printed < 0)
        throw std::runtime_error("cannot write " + path_ + ": " + std::strerror(errno));
    bytes_ += static_cast<std::uint64_t>(printed);
}

void CsvWriter::sync() {
    sync_file(file_, path_);
}

void CsvWriter::line(const std::string& text) {
    count(std::fprintf(file_, "%s\n", text.c_str()));
    ++rows_;
    std::fflush(file_);
}

void CsvWriter::row(const std::vector<double>& values) {
    for (std::size_t c = 0; c < values.size() && c < columns_; ++c)
        count(std::fprintf(file_, "%s%.10g", c ? "," : "", values[c] + 0.0)); // + 0.0: no "-0"
    count(std::fprintf(file_, "\n"));
    ++rows_;
    std::fflush(file_);
}

} // namespace mcafrac

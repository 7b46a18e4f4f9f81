// Minimal VTK XML UnstructuredGrid (.vtu) writer with raw appended binary data, and the .pvd
// collection file that turns a set of .vtu files into a time series in ParaView.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mcafrac {

/// One data array attached to points or cells. Exactly one of the value vectors is filled.
struct VtuArray {
    std::string name;
    int components = 1;
    std::vector<double> f64;
    std::vector<std::int32_t> i32;
    std::vector<std::uint8_t> u8;
};

/// A grid of n points (z = 0) and either one vertex cell per point or one line cell per
/// connectivity pair.
struct VtuGrid {
    std::vector<double> x, y;        ///< point coordinates (m)
    std::vector<std::int32_t> lines; ///< 2 point ids per line; empty = vertex cells
    std::vector<VtuArray> point_data;
    std::vector<VtuArray> cell_data;
};

/// Writes `grid` to `path` (binary, little-endian, UInt64 headers). Throws std::runtime_error on
/// I/O failure. The file is written to path + ".tmp" and renamed, so a reader never sees a
/// half-written file.
void write_vtu(const std::string& path, const VtuGrid& grid);

/// A .pvd time series; rewritten completely on each add() so that it is valid at every moment.
class PvdSeries {
public:
    explicit PvdSeries(std::string path) : path_(std::move(path)) {}
    /// Appends (time, file) where `file` is relative to the .pvd's directory.
    void add(double time, const std::string& file);
    /// The (time, file) entries so far.
    const std::vector<std::pair<double, std::string>>& entries() const { return entries_; }
    /// Replaces the entries (a resumed run) and rewrites the file.
    void restore(std::vector<std::pair<double, std::string>> entries);

private:
    void write() const;
    std::string path_;
    std::vector<std::pair<double, std::string>> entries_;
};

} // namespace mcafrac

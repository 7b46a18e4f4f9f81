// Outputs of a run: VTU grids of the elements and pairs, the loading diagram (CSV) and atomic
// text writes. Bookkeeping only; the quantities come from the Simulation.
#pragma once

#include "core/simulation.hpp"
#include "io/vtu.hpp"

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace mcafrac {

/// Element data as a VTU point cloud (one vertex per element): id, body, radius, displacement,
/// velocity, rotation, angular velocity, stress components (Pa), von Mises, mean stress.
VtuGrid element_grid(const Simulation& sim);

/// Pairs as VTU lines between element centres: bonded flag, state (0 bonded, 1 contact,
/// 2 open), interface flag, transmitted face stresses σ and τ (Pa).
VtuGrid pair_grid(const Simulation& sim);

/// Writes `text` to `path` durably and atomically (write_file_atomic, io/file.hpp).
void write_text_atomic(const std::string& path, const std::string& text);

/// A CSV file written row by row and flushed after every row, so a killed run keeps all rows.
class CsvWriter {
public:
    CsvWriter(const std::string& path, const std::vector<std::string>& columns);
    /// Reopens the CSV of a resumed run: keeps its first `bytes` bytes, which must hold the
    /// header and exactly `rows` rows, drops the rest and appends after them. Throws
    /// std::runtime_error naming the file when it is shorter or does not match.
    CsvWriter(const std::string& path, std::size_t columns, std::uint64_t bytes,
              std::uint64_t rows);
    ~CsvWriter();
    CsvWriter(const CsvWriter&) = delete;
    CsvWriter& operator=(const CsvWriter&) = delete;
    void row(const std::vector<double>& values);
    /// A pre-formatted line (without the newline), for rows with text columns.
    void line(const std::string& text);
    /// Bytes written so far (header included) and rows after the header.
    std::uint64_t bytes() const { return bytes_; }
    std::uint64_t rows() const { return rows_; }
    /// fflush + fsync (before a checkpoint records bytes()).
    void sync();

private:
    void count(int printed);
    std::string path_;
    std::FILE* file_ = nullptr;
    std::size_t columns_ = 0;
    std::uint64_t bytes_ = 0, rows_ = 0;
};

} // namespace mcafrac

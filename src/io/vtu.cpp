#include "io/vtu.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace mcafrac {

namespace {

struct Block {
    const void* data;
    std::uint64_t bytes;
};

const char* type_name(const VtuArray& a) {
    if (!a.f64.empty())
        return "Float64";
    if (!a.i32.empty())
        return "Int32";
    return "UInt8";
}

Block block_of(const VtuArray& a) {
    if (!a.f64.empty())
        return {a.f64.data(), a.f64.size() * sizeof(double)};
    if (!a.i32.empty())
        return {a.i32.data(), a.i32.size() * sizeof(std::int32_t)};
    return {a.u8.data(), a.u8.size()};
}

void replace_file(const std::string& tmp, const std::string& path) {
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec)
        throw std::runtime_error("cannot write " + path + ": " + ec.message());
}

} // namespace

void write_vtu(const std::string& path, const VtuGrid& grid) {
    const std::size_t n = grid.x.size();
    const bool lines = !grid.lines.empty();
    const std::size_t cells = lines ? grid.lines.size() / 2 : n;

    std::vector<double> points(3 * n, 0.0);
    for (std::size_t p = 0; p < n; ++p) {
        points[3 * p] = grid.x[p];
        points[3 * p + 1] = grid.y[p];
    }
    std::vector<std::int32_t> connectivity, offsets(cells);
    std::vector<std::uint8_t> types(cells, lines ? 3 : 1); // VTK_LINE = 3, VTK_VERTEX = 1
    if (lines) {
        connectivity = grid.lines;
        for (std::size_t c = 0; c < cells; ++c)
            offsets[c] = static_cast<std::int32_t>(2 * (c + 1));
    } else {
        connectivity.resize(n);
        for (std::size_t p = 0; p < n; ++p) {
            connectivity[p] = static_cast<std::int32_t>(p);
            offsets[p] = static_cast<std::int32_t>(p + 1);
        }
    }

    std::vector<Block> blocks;
    std::ostringstream xml;
    std::uint64_t offset = 0;
    auto declare = [&](const char* type, const std::string& name, int comps, Block b) {
        xml << "        <DataArray type=\"" << type << "\" Name=\"" << name
            << "\" NumberOfComponents=\"" << comps << "\" format=\"appended\" offset=\"" << offset
            << "\"/>\n";
        blocks.push_back(b);
        offset += sizeof(std::uint64_t) + b.bytes;
    };
    xml << "<?xml version=\"1.0\"?>\n"
        << "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" "
           "header_type=\"UInt64\">\n"
        << "  <UnstructuredGrid>\n"
        << "    <Piece NumberOfPoints=\"" << n << "\" NumberOfCells=\"" << cells << "\">\n";
    xml << "      <PointData>\n";
    for (const auto& a : grid.point_data)
        declare(type_name(a), a.name, a.components, block_of(a));
    xml << "      </PointData>\n      <CellData>\n";
    for (const auto& a : grid.cell_data)
        declare(type_name(a), a.name, a.components, block_of(a));
    xml << "      </CellData>\n      <Points>\n";
    declare("Float64", "Points", 3, {points.data(), points.size() * sizeof(double)});
    xml << "      </Points>\n      <Cells>\n";
    declare("Int32", "connectivity", 1,
            {connectivity.data(), connectivity.size() * sizeof(std::int32_t)});
    declare("Int32", "offsets", 1, {offsets.data(), offsets.size() * sizeof(std::int32_t)});
    declare("UInt8", "types", 1, {types.data(), types.size()});
    xml << "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n"
        << "  <AppendedData encoding=\"raw\">\n   _";

    const std::string tmp = path + ".tmp";
    {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        if (!out)
            throw std::runtime_error("cannot write " + path);
        out << xml.str();
        for (const Block& b : blocks) {
            out.write(reinterpret_cast<const char*>(&b.bytes), sizeof b.bytes);
            if (b.bytes > 0)
                out.write(static_cast<const char*>(b.data), static_cast<std::streamsize>(b.bytes));
        }
        out << "\n  </AppendedData>\n</VTKFile>\n";
        if (!out)
            throw std::runtime_error("cannot write " + path);
    }
    replace_file(tmp, path);
}

void PvdSeries::add(double time, const std::string& file) {
    entries_.emplace_back(time, file);
    write();
}

void PvdSeries::restore(std::vector<std::pair<double, std::string>> entries) {
    entries_ = std::move(entries);
    write();
}

void PvdSeries::write() const {
    const std::string tmp = path_ + ".tmp";
    {
        std::ofstream out(tmp, std::ios::trunc);
        if (!out)
            throw std::runtime_error("cannot write " + path_);
        out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n"
            << "  <Collection>\n";
        char buf[32];
        for (const auto& [t, f] : entries_) {
            std::snprintf(buf, sizeof buf, "%.9g", t);
            out << "    <DataSet timestep=\"" << buf << "\" part=\"0\" file=\"" << f << "\"/>\n";
        }
        out << "  </Collection>\n</VTKFile>\n";
        if (!out)
            throw std::runtime_error("cannot write " + path_);
    }
    replace_file(tmp, path_);
}

} // namespace mcafrac

#include "core/geometry.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <unordered_map>

namespace mcafrac {

namespace {

int parity(int j) {
    return ((j % 2) + 2) % 2;
}

std::int64_t site_key(int k, int j) {
    return (static_cast<std::int64_t>(j) << 32) ^ static_cast<std::uint32_t>(k);
}

} // namespace

std::size_t Lattice::count_in_body(int b) const {
    return static_cast<std::size_t>(std::count(body.begin(), body.end(), b));
}

int Lattice::rows_in_body(int b) const {
    int lo = std::numeric_limits<int>::max(), hi = std::numeric_limits<int>::min();
    for (std::size_t e = 0; e < body.size(); ++e)
        if (body[e] == b) {
            lo = std::min(lo, row[e]);
            hi = std::max(hi, row[e]);
        }
    return hi >= lo ? hi - lo + 1 : 0;
}

Lattice build_lattice(const LatticeSpec& spec) {
    const double d = spec.element_size;
    if (!(d > 0))
        throw std::invalid_argument("element size must be positive");
    if (spec.bodies.empty())
        throw std::invalid_argument("a sample needs at least one body");
    const double h = 0.5 * std::sqrt(3.0) * d;
    const double tol = 1e-9 * d;
    const bool px = spec.periodic.x, py = spec.periodic.y;
    if (px && spec.periodic.columns < 3)
        throw std::invalid_argument("periodic x needs at least 3 columns");
    if (py && (spec.periodic.rows < 4 || spec.periodic.rows % 2 != 0))
        throw std::invalid_argument("periodic y needs an even number of rows, at least 4");

    // Range of rows and columns that can hold sites of any body.
    double x_lo = std::numeric_limits<double>::max(), x_hi = -x_lo;
    double y_lo = x_lo, y_hi = -x_lo;
    for (const auto& b : spec.bodies) {
        x_lo = std::min(x_lo, b.rect.x_min);
        x_hi = std::max(x_hi, b.rect.x_max);
        y_lo = std::min(y_lo, b.rect.y_min);
        y_hi = std::max(y_hi, b.rect.y_max);
    }
    const int j0 = static_cast<int>(std::floor((y_lo - spec.origin.y) / h)) - 1;
    const int j1 = static_cast<int>(std::ceil((y_hi - spec.origin.y) / h)) + 1;
    const int k0 = static_cast<int>(std::floor((x_lo - spec.origin.x) / d)) - 2;
    const int k1 = static_cast<int>(std::ceil((x_hi - spec.origin.x) / d)) + 2;

    Lattice lat;
    lat.element_size = d;
    for (const auto& b : spec.bodies) {
        lat.body_names.push_back(b.name);
        lat.body_material.push_back(b.material);
    }
    std::unordered_map<std::int64_t, int> index;
    for (int j = j0; j <= j1; ++j) {
        const double y = spec.origin.y + j * h;
        for (int k = k0; k <= k1; ++k) {
            const double x = spec.origin.x + k * d + 0.5 * d * parity(j);
            int owner = -1;
            for (std::size_t b = 0; b < spec.bodies.size(); ++b) {
                const Rect& r = spec.bodies[b].rect;
                const bool inside = x > r.x_min + tol && x < r.x_max - tol && y >= r.y_min - tol &&
                                    y < r.y_max - tol;
                if (!inside)
                    continue;
                if (owner >= 0)
                    throw std::invalid_argument("bodies '" + spec.bodies[owner].name + "' and '" +
                                                spec.bodies[b].name + "' overlap");
                owner = static_cast<int>(b);
            }
            if (owner < 0)
                continue;
            index[site_key(k, j)] = static_cast<int>(lat.position.size());
            lat.position.push_back({x, y});
            lat.body.push_back(owner);
            lat.row.push_back(j);
            lat.column.push_back(k);
        }
    }
    for (std::size_t b = 0; b < spec.bodies.size(); ++b)
        if (lat.count_in_body(static_cast<int>(b)) == 0)
            throw std::invalid_argument("body '" + spec.bodies[b].name +
                                        "' holds no element: element size too large for it");

    int kmin = std::numeric_limits<int>::max(), jmin = kmin;
    for (std::size_t e = 0; e < lat.elements(); ++e) {
        kmin = std::min(kmin, lat.column[e]);
        jmin = std::min(jmin, lat.row[e]);
    }
    if (px || py) {
        lat.box.periodic_x = px;
        lat.box.periodic_y = py;
        lat.box.length_x = spec.periodic.columns * d;
        lat.box.length_y = spec.periodic.rows * h;
    }
    auto wrap = [&](int& k, int& j) {
        // Periodic images: the lattice occupies columns [kmin, kmin+nx) and rows [jmin, jmin+ny).
        if (px)
            k = kmin + ((k - kmin) % spec.periodic.columns + spec.periodic.columns) %
                           spec.periodic.columns;
        if (py)
            j = jmin + ((j - jmin) % spec.periodic.rows + spec.periodic.rows) % spec.periodic.rows;
    };

    // Nearest neighbours, in (direction, row, column) order: first every element's right
    // neighbour (E), then its upper-left (NW), then its upper-right (NE) one, each direction in
    // row-major element order. Within one row of a body, consecutive pairs of one direction then
    // have consecutive i and consecutive j, so the fast path sees unit-stride runs (fast_path.hpp).
    // A pair found twice (only possible through periodic images) is kept at its first place.
    std::unordered_map<std::int64_t, char> seen;
    for (int dir = 0; dir < 3; ++dir) {
        for (std::size_t e = 0; e < lat.elements(); ++e) {
            const int k = lat.column[e], j = lat.row[e];
            const int up_left = parity(j) == 0 ? k - 1 : k;
            int kk = dir == 0 ? k + 1 : (dir == 1 ? up_left : up_left + 1);
            int jj = dir == 0 ? j : j + 1;
            wrap(kk, jj);
            auto it = index.find(site_key(kk, jj));
            if (it == index.end())
                continue;
            const int a = static_cast<int>(e), b = it->second;
            if (a == b)
                continue;
            const std::array<int, 2> pr{std::min(a, b), std::max(a, b)};
            if ((px || py) && !seen.emplace(site_key(pr[0], pr[1]), 1).second)
                continue;
            lat.pair.push_back(pr);
        }
    }

    // Groups.
    std::vector<int> all(lat.elements());
    for (std::size_t e = 0; e < all.size(); ++e)
        all[e] = static_cast<int>(e);
    lat.groups["all"] = all;
    for (std::size_t b = 0; b < spec.bodies.size(); ++b) {
        const std::string& name = spec.bodies[b].name;
        std::map<int, std::vector<int>> rows;
        for (std::size_t e = 0; e < lat.elements(); ++e)
            if (lat.body[e] == static_cast<int>(b))
                rows[lat.row[e]].push_back(static_cast<int>(e));
        auto& g = lat.groups[name];
        auto& left = lat.groups[name + ".left"];
        auto& right = lat.groups[name + ".right"];
        for (auto& [j, members] : rows) {
            g.insert(g.end(), members.begin(), members.end());
            auto by_x = [&](int a, int c) { return lat.position[a].x < lat.position[c].x; };
            left.push_back(*std::min_element(members.begin(), members.end(), by_x));
            right.push_back(*std::max_element(members.begin(), members.end(), by_x));
        }
        lat.groups[name + ".bottom"] = rows.begin()->second;
        lat.groups[name + ".top"] = rows.rbegin()->second;
    }
    return lat;
}

LatticeSpec punch_sample(double d, double W, double H, double punch_width, double punch_height) {
    LatticeSpec s;
    s.element_size = d;
    // Site columns at x = ±(k + 1/2)d on even rows and x = k·d on odd rows: both the block and
    // the punch are then mirror-symmetric about x = 0. The bottom row touches y = 0.
    s.origin = {0.5 * d, 0.5 * d};
    s.bodies.push_back({"half_space", 0, {-0.5 * W, 0.5 * W, 0.0, H}});
    s.bodies.push_back({"punch", 1, {-0.5 * punch_width, 0.5 * punch_width, H, H + punch_height}});
    return s;
}

LatticeSpec block_sample(double d, double width, double height, const std::string& name) {
    LatticeSpec s;
    s.element_size = d;
    s.origin = {0.5 * d, 0.5 * d};
    s.bodies.push_back({name, 0, {0.0, width, 0.0, height}});
    return s;
}

LatticeSpec periodic_block(double d, int columns, int rows, bool periodic_x, bool periodic_y) {
    LatticeSpec s;
    s.element_size = d;
    s.origin = {0.5 * d, 0.5 * d};
    const double h = 0.5 * std::sqrt(3.0) * d;
    // Half-open rows [0, rows·h) and columns covering exactly `columns` sites per row.
    s.bodies.push_back({"block", 0, {0.25 * d, (columns + 0.25) * d, 0.0, rows * h}});
    s.periodic = {periodic_x, periodic_y, columns, rows};
    return s;
}

} // namespace mcafrac

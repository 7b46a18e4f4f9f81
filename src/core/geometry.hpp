// Hexagonal close packing of equal discs filling named rectangular bodies
// (docs/model.md §1; shared note §2, §13).
#pragma once

#include "core/types.hpp"

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace mcafrac {

/// Axis-aligned rectangle (m). A lattice site belongs to it when its centre satisfies
/// x_min < x < x_max (open: keeps bodies centred on a site column mirror-symmetric) and
/// y_min ≤ y < y_max (half-open: consecutive bodies share no row), both with a tolerance of
/// 1e-9·d so that sites exactly on an edge are classified reproducibly.
struct Rect {
    double x_min = 0, x_max = 0, y_min = 0, y_max = 0;
};

/// A named body: a rectangle filled with elements of one material.
struct BodySpec {
    std::string name;
    int material = 0; ///< index into the material list
    Rect rect;
};

/// Periodic box (for verification cases). Periods must be whole lattice multiples:
/// L_x = n_x·d, L_y = n_y·(√3/2)d with n_y even.
struct Periodicity {
    bool x = false, y = false;
    int columns = 0; ///< n_x (periodic in x)
    int rows = 0;    ///< n_y (periodic in y), even
};

/// Everything needed to lay out a sample.
struct LatticeSpec {
    double element_size = 0; ///< d, disc diameter (m)
    /// Position of lattice site (0, 0); row j, column k sits at
    /// (x0 + k·d + (j odd ? d/2 : 0), y0 + j·(√3/2)d).
    Vec2 origin;
    std::vector<BodySpec> bodies;
    Periodicity periodic;
};

/// Minimum-image displacement in a box that may be periodic in x and/or y.
struct Box {
    bool periodic_x = false, periodic_y = false;
    double length_x = 0, length_y = 0; ///< periods (m), used only when periodic

    /// Vector from a to b (m), wrapped to the nearest image along periodic directions.
    Vec2 delta(Vec2 a, Vec2 b) const {
        Vec2 d{b.x - a.x, b.y - a.y};
        if (periodic_x)
            d.x -= length_x * std::nearbyint(d.x / length_x);
        if (periodic_y)
            d.y -= length_y * std::nearbyint(d.y / length_y);
        return d;
    }
};

/// The laid-out sample: element sites in row-major order, nearest-neighbour pairs (i < j) and
/// named element groups.
struct Lattice {
    double element_size = 0;
    std::vector<Vec2> position;   ///< element centres (m)
    std::vector<int> body;        ///< body index per element
    std::vector<int> row, column; ///< lattice indices (j, k) per element
    /// Nearest-neighbour pairs, i < j, ordered by (direction E, NW, NE; row; column).
    std::vector<std::array<int, 2>> pair;
    std::vector<std::string> body_names;
    std::vector<int> body_material; ///< material index per body
    Box box;
    /// Named groups: "<body>" (all elements of a body), "<body>.top" / ".bottom" (its highest
    /// and lowest row), "<body>.left" / ".right" (first and last element of each of its rows),
    /// and "all".
    std::map<std::string, std::vector<int>> groups;

    std::size_t elements() const { return position.size(); }
    /// Number of elements of body b.
    std::size_t count_in_body(int b) const;
    /// Number of rows occupied by body b.
    int rows_in_body(int b) const;
};

/// Lays out the lattice. Throws std::invalid_argument when a body is empty, bodies overlap
/// (a site falls in two rectangles), or a periodic spec is inconsistent.
Lattice build_lattice(const LatticeSpec& spec);

/// The paper's sample (Fig. 1): a punch of width 2a0 and height h centred on a half-space block
/// W × H whose bottom edge is y = 0; the punch's bottom row lies on the block's top row in close
/// contact. Bodies are named "half_space" (material 0) and "punch" (material 1); the block is
/// centred on x = 0.
LatticeSpec punch_sample(double element_size, double half_space_width, double half_space_height,
                         double punch_width, double punch_height);

/// A single rectangular block [0, width] × [0, height] of material 0 named `name`, with the discs
/// inside the rectangle (first site at (d/2, d/2)).
LatticeSpec block_sample(double element_size, double width, double height,
                         const std::string& name = "block");

/// A block of `columns` × `rows` sites, periodic along the chosen directions (rows even when
/// periodic in y).
LatticeSpec periodic_block(double element_size, int columns, int rows, bool periodic_x,
                           bool periodic_y);

} // namespace mcafrac

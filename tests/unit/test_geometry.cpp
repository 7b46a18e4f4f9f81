// Tests of the hexagonal close packing (src/core/geometry.hpp): pair distances and neighbour
// counts, element/row/pair counts of the paper's punch sample (hand-counted), mirror symmetry,
// the punch/half-space gap, the named groups, invalid specs, and the periodic block with its
// minimum-image Box::delta.
#include "core/geometry.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace mcafrac {
namespace {

const double kSqrt3 = std::sqrt(3.0);

/// Number of pairs each element takes part in.
std::vector<int> pair_counts(const Lattice& lat) {
    std::vector<int> n(lat.elements(), 0);
    for (const auto& p : lat.pair) {
        ++n[p[0]];
        ++n[p[1]];
    }
    return n;
}

std::size_t interface_pairs(const Lattice& lat) {
    return static_cast<std::size_t>(std::count_if(lat.pair.begin(), lat.pair.end(), [&](auto p) {
        return lat.body[p[0]] != lat.body[p[1]];
    }));
}

int body_index(const Lattice& lat, const std::string& name) {
    const auto it = std::find(lat.body_names.begin(), lat.body_names.end(), name);
    return it == lat.body_names.end() ? -1 : static_cast<int>(it - lat.body_names.begin());
}

/// Lowest and highest row of body b.
std::pair<int, int> row_range(const Lattice& lat, int b) {
    int lo = 1 << 30, hi = -(1 << 30);
    for (std::size_t e = 0; e < lat.elements(); ++e)
        if (lat.body[e] == b) {
            lo = std::min(lo, lat.row[e]);
            hi = std::max(hi, lat.row[e]);
        }
    return {lo, hi};
}

std::set<int> as_set(const std::vector<int>& v) {
    return {v.begin(), v.end()};
}

// ---------------------------------------------------------------------------------------------
// Packing
// ---------------------------------------------------------------------------------------------

TEST(Packing, EveryPairAtDistanceD) {
    const double d = 2e-3;
    const Lattice lat = build_lattice(punch_sample(d, 0.1, 0.125, 0.02, 0.03));
    ASSERT_FALSE(lat.pair.empty());
    for (const auto& p : lat.pair) {
        ASSERT_LT(p[0], p[1]);
        const Vec2 dx = lat.box.delta(lat.position[p[0]], lat.position[p[1]]);
        // 1e-12·d: positions are a few lattice multiples of d, rounding is ~1e-16 relative.
        ASSERT_NEAR(norm(dx), d, 1e-12 * d) << "pair " << p[0] << "-" << p[1];
    }
}

TEST(Packing, PairsAreExactlyTheNearestNeighbours) {
    // Brute force on a small block: every two sites closer than 1.01 d form a pair, and no pair
    // is listed twice.
    const double d = 1e-3;
    const Lattice lat = build_lattice(block_sample(d, 12e-3, 10e-3));
    std::set<std::array<int, 2>> listed(lat.pair.begin(), lat.pair.end());
    EXPECT_EQ(listed.size(), lat.pair.size());
    std::size_t close = 0;
    for (std::size_t a = 0; a < lat.elements(); ++a)
        for (std::size_t b = a + 1; b < lat.elements(); ++b) {
            const double r = norm(lat.position[b] - lat.position[a]);
            // The next lattice distance is √3·d, so 1.01 d separates neighbours cleanly; the
            // minimum distance is d (no overlap).
            EXPECT_GT(r, (1 - 1e-12) * d);
            if (r < 1.01 * d) {
                ++close;
                EXPECT_TRUE(listed.count({int(a), int(b)})) << a << "-" << b;
            }
        }
    EXPECT_EQ(close, lat.pair.size());
}

TEST(Packing, InteriorElementsHaveSixNeighbours) {
    const Lattice lat = build_lattice(block_sample(1e-3, 15e-3, 12e-3));
    const auto n = pair_counts(lat);
    std::set<int> edge;
    for (const char* g : {"block.top", "block.bottom", "block.left", "block.right"})
        for (int e : lat.groups.at(g))
            edge.insert(e);
    int interior = 0;
    for (std::size_t e = 0; e < lat.elements(); ++e) {
        EXPECT_LE(n[e], 6);
        EXPECT_GE(n[e], 2);
        if (edge.count(int(e)))
            continue;
        ++interior;
        EXPECT_EQ(n[e], 6) << "element " << e << " row " << lat.row[e] << " col " << lat.column[e];
    }
    EXPECT_GT(interior, 50);
}

// ---------------------------------------------------------------------------------------------
// The paper's punch sample
// ---------------------------------------------------------------------------------------------

TEST(PunchSample, CountsAtTwoMillimetres) {
    const Lattice lat = build_lattice(punch_sample(2e-3, 0.1, 0.125, 0.02, 0.03));
    const int hs = body_index(lat, "half_space"), pu = body_index(lat, "punch");
    ASSERT_EQ(hs, 0);
    ASSERT_EQ(pu, 1);
    EXPECT_EQ(lat.count_in_body(hs), 3564u);
    EXPECT_EQ(lat.rows_in_body(hs), 72);
    EXPECT_EQ(lat.count_in_body(pu), 162u);
    EXPECT_EQ(lat.rows_in_body(pu), 17);
    EXPECT_EQ(lat.elements(), 3726u);
    EXPECT_EQ(lat.pair.size(), 10903u);
    EXPECT_EQ(interface_pairs(lat), 20u);
    EXPECT_EQ(lat.body_material[hs], 0);
    EXPECT_EQ(lat.body_material[pu], 1);
}

TEST(PunchSample, CountsAtOneMillimetreByHand) {
    // d = 1e-3, h = (√3/2)d = 8.660254e-4, rows at y = d/2 + j·h.
    // Half-space (y < 0.125): j < (0.125 − 0.0005)/h = 143.76 → j = 0…143: 144 rows, 72 even
    //   with W/d = 100 elements (x = ±(k+½)d, k = 0…49) and 72 odd with 99 (x = k·d, |k| ≤ 49):
    //   72·199 = 14328 elements.
    // Punch (0.125 ≤ y < 0.155): j = 144 (y = 0.125208) … 178 (y = 0.154650; j = 179 gives
    //   0.155516): 35 rows, 18 even (144, 146, …, 178) with 0.02/d = 20 and 17 odd with 19:
    //   360 + 323 = 683 elements.
    // Pairs of a block whose rows alternate n (even) and n−1 (odd) elements: n−1 in each even
    //   row, n−2 in each odd row, and 2(n−1) between two consecutive rows (each odd-row element
    //   touches two elements below and two above).
    //   Half-space, n = 100, 144 rows: 72·99 + 72·98 + 143·198 = 7128 + 7056 + 28314 = 42498.
    //   Punch, n = 20, 35 rows (18 even, 17 odd): 18·19 + 17·18 + 34·38 = 342 + 306 + 1292 = 1940.
    //   Interface: the punch's bottom row (even, 20 elements) sits on the half-space's top row
    //   (odd, x = k·d): two pairs per punch element, 40.
    //   Total 42498 + 1940 + 40 = 44478.
    // (The same formulas at d = 2e-3 give 3564/72, 162/17, 10450 + 433 + 20 = 10903.)
    const Lattice lat = build_lattice(punch_sample(1e-3, 0.1, 0.125, 0.02, 0.03));
    EXPECT_EQ(lat.count_in_body(0), 14328u);
    EXPECT_EQ(lat.rows_in_body(0), 144);
    EXPECT_EQ(lat.count_in_body(1), 683u);
    EXPECT_EQ(lat.rows_in_body(1), 35);
    EXPECT_EQ(interface_pairs(lat), 40u);
    EXPECT_EQ(lat.pair.size(), 44478u);
    EXPECT_EQ(row_range(lat, 0), std::make_pair(0, 143));
    EXPECT_EQ(row_range(lat, 1), std::make_pair(144, 178));
}

TEST(PunchSample, RowLengthsAlternate) {
    // Even rows hold W/d elements, odd rows W/d − 1 (half-space W/d = 50, punch 10).
    const Lattice lat = build_lattice(punch_sample(2e-3, 0.1, 0.125, 0.02, 0.03));
    std::map<int, int> per_row[2];
    for (std::size_t e = 0; e < lat.elements(); ++e)
        ++per_row[lat.body[e]][lat.row[e]];
    for (int b = 0; b < 2; ++b) {
        const int n = b == 0 ? 50 : 10;
        for (auto [j, count] : per_row[b])
            EXPECT_EQ(count, j % 2 == 0 ? n : n - 1) << "body " << b << " row " << j;
    }
}

TEST(PunchSample, MirrorSymmetricAboutTheAxis) {
    const double d = 2e-3;
    const Lattice lat = build_lattice(punch_sample(d, 0.1, 0.125, 0.02, 0.03));
    // Match by (row, rounded x/d·2): x = ±(k+½)d or k·d, so 2x/d is an integer.
    std::map<std::pair<int, long>, std::size_t> site;
    for (std::size_t e = 0; e < lat.elements(); ++e)
        site[{lat.row[e], std::lround(2 * lat.position[e].x / d)}] = e;
    ASSERT_EQ(site.size(), lat.elements());
    for (std::size_t e = 0; e < lat.elements(); ++e) {
        const auto it = site.find({lat.row[e], -std::lround(2 * lat.position[e].x / d)});
        ASSERT_NE(it, site.end()) << "no mirror image of element " << e;
        const std::size_t m = it->second;
        EXPECT_EQ(lat.body[m], lat.body[e]);
        // 1e-12·d: both are computed from the same lattice formula, rounding only.
        EXPECT_NEAR(lat.position[m].x, -lat.position[e].x, 1e-12 * d);
        EXPECT_NEAR(lat.position[m].y, lat.position[e].y, 1e-12 * d);
    }
}

TEST(PunchSample, PunchSitsOneRowSpacingAboveTheHalfSpace) {
    const double d = 2e-3, h = 0.5 * kSqrt3 * d;
    const Lattice lat = build_lattice(punch_sample(d, 0.1, 0.125, 0.02, 0.03));
    double hs_top = -1e9, pu_bottom = 1e9, hs_bottom = 1e9;
    for (std::size_t e = 0; e < lat.elements(); ++e) {
        const double y = lat.position[e].y;
        if (lat.body[e] == 0) {
            hs_top = std::max(hs_top, y);
            hs_bottom = std::min(hs_bottom, y);
        } else {
            pu_bottom = std::min(pu_bottom, y);
        }
    }
    // 1e-12·d: rounding of j·h for j ≈ 72.
    EXPECT_NEAR(pu_bottom - hs_top, h, 1e-12 * d);
    // The bottom row touches y = 0: its centres are at y = R.
    EXPECT_NEAR(hs_bottom, 0.5 * d, 1e-12 * d);
    // The contact row of the punch is below the block's top edge + h and at or above it.
    EXPECT_GE(pu_bottom, 0.125);
    EXPECT_LT(hs_top, 0.125);
}

TEST(PunchSample, NamedGroups) {
    const Lattice lat = build_lattice(punch_sample(2e-3, 0.1, 0.125, 0.02, 0.03));
    for (const char* g :
         {"all", "punch", "punch.top", "punch.bottom", "punch.left", "punch.right", "half_space",
          "half_space.top", "half_space.bottom", "half_space.left", "half_space.right"})
        EXPECT_TRUE(lat.groups.count(g)) << g;
    EXPECT_EQ(lat.groups.at("all").size(), lat.elements());
    EXPECT_EQ(as_set(lat.groups.at("all")).size(), lat.elements());
    EXPECT_EQ(lat.groups.at("punch").size(), 162u);
    EXPECT_EQ(lat.groups.at("half_space").size(), 3564u);

    // "<body>.top" / ".bottom": exactly the elements of the body's highest / lowest row.
    for (int b = 0; b < 2; ++b) {
        const std::string name = lat.body_names[b];
        const auto [lo, hi] = row_range(lat, b);
        std::set<int> top, bottom;
        for (std::size_t e = 0; e < lat.elements(); ++e) {
            if (lat.body[e] != b)
                continue;
            if (lat.row[e] == hi)
                top.insert(int(e));
            if (lat.row[e] == lo)
                bottom.insert(int(e));
        }
        EXPECT_EQ(as_set(lat.groups.at(name + ".top")), top) << name;
        EXPECT_EQ(as_set(lat.groups.at(name + ".bottom")), bottom) << name;
        // One left and one right element per row: the extreme x of that row.
        const auto& left = lat.groups.at(name + ".left");
        const auto& right = lat.groups.at(name + ".right");
        EXPECT_EQ(int(left.size()), hi - lo + 1);
        EXPECT_EQ(int(right.size()), hi - lo + 1);
        for (int e : left)
            for (std::size_t o = 0; o < lat.elements(); ++o)
                if (lat.body[o] == b && lat.row[o] == lat.row[e]) {
                    EXPECT_LE(lat.position[e].x, lat.position[o].x);
                }
        for (int e : right)
            for (std::size_t o = 0; o < lat.elements(); ++o)
                if (lat.body[o] == b && lat.row[o] == lat.row[e]) {
                    EXPECT_GE(lat.position[e].x, lat.position[o].x);
                }
    }
    EXPECT_EQ(lat.groups.at("punch.top").size(), 10u);         // row 88, even
    EXPECT_EQ(lat.groups.at("punch.bottom").size(), 10u);      // row 72, even
    EXPECT_EQ(lat.groups.at("half_space.bottom").size(), 50u); // row 0, even
    EXPECT_EQ(lat.groups.at("half_space.top").size(), 49u);    // row 71, odd
    // The punch's left column sits at x = −(W_p/2 − d/2) on even rows.
    const double x_left = lat.position[lat.groups.at("punch.bottom").front()].x;
    EXPECT_NEAR(x_left, -9e-3, 1e-15);
}

// ---------------------------------------------------------------------------------------------
// Invalid specs
// ---------------------------------------------------------------------------------------------

TEST(InvalidSpec, BodyTooSmallForElementSizeThrows) {
    // A punch lower than the first row above the block: no site falls in it.
    EXPECT_THROW(build_lattice(punch_sample(2e-3, 0.1, 0.125, 0.02, 5e-4)), std::invalid_argument);
    // A block narrower than one disc.
    EXPECT_THROW(build_lattice(block_sample(2e-3, 1e-3, 0.02)), std::invalid_argument);
    // Non-positive element size.
    EXPECT_THROW(build_lattice(block_sample(0.0, 0.01, 0.01)), std::invalid_argument);
    // A spec with no body.
    LatticeSpec empty;
    empty.element_size = 1e-3;
    EXPECT_THROW(build_lattice(empty), std::invalid_argument);
}

TEST(InvalidSpec, OverlappingBodiesThrow) {
    LatticeSpec s = block_sample(1e-3, 0.01, 0.01, "a");
    s.bodies.push_back({"b", 0, {0.004, 0.02, 0.004, 0.02}});
    EXPECT_THROW(build_lattice(s), std::invalid_argument);
    // Touching but disjoint (half-open in y) is fine.
    LatticeSpec t = block_sample(1e-3, 0.01, 0.01, "a");
    t.bodies.push_back({"b", 0, {0.0, 0.01, 0.01, 0.02}});
    EXPECT_NO_THROW(build_lattice(t));
}

// ---------------------------------------------------------------------------------------------
// Periodic block
// ---------------------------------------------------------------------------------------------

TEST(PeriodicBlock, EveryElementHasSixPairs) {
    const double d = 1e-3;
    const Lattice lat = build_lattice(periodic_block(d, 20, 20, true, true));
    ASSERT_EQ(lat.elements(), 400u);
    EXPECT_EQ(lat.pair.size(), 1200u); // 3 per element
    for (int n : pair_counts(lat))
        EXPECT_EQ(n, 6);
    EXPECT_TRUE(lat.box.periodic_x);
    EXPECT_TRUE(lat.box.periodic_y);
    EXPECT_NEAR(lat.box.length_x, 20 * d, 1e-15);
    EXPECT_NEAR(lat.box.length_y, 20 * 0.5 * kSqrt3 * d, 1e-15);
    std::set<std::array<int, 2>> unique(lat.pair.begin(), lat.pair.end());
    EXPECT_EQ(unique.size(), lat.pair.size());
    for (const auto& p : lat.pair) {
        const Vec2 dx = lat.box.delta(lat.position[p[0]], lat.position[p[1]]);
        // 1e-12·d: wrap subtracts a period ~20 d, rounding ~1e-15 d.
        EXPECT_NEAR(norm(dx), d, 1e-12 * d);
    }
}

TEST(PeriodicBlock, OnlyXPeriodic) {
    // Periodic in x only: every element has 6 pairs except the bottom and top rows, which have 4.
    const Lattice lat = build_lattice(periodic_block(1e-3, 10, 6, true, false));
    const auto n = pair_counts(lat);
    for (std::size_t e = 0; e < lat.elements(); ++e) {
        const bool edge = lat.row[e] == 0 || lat.row[e] == 5;
        EXPECT_EQ(n[e], edge ? 4 : 6) << "element " << e;
    }
}

TEST(PeriodicBlock, BoxDeltaWraps) {
    Box box;
    box.periodic_x = true;
    box.periodic_y = true;
    box.length_x = 10.0;
    box.length_y = 4.0;
    const Vec2 a{0.5, 0.25}, b{9.5, 3.75};
    const Vec2 dx = box.delta(a, b);
    EXPECT_DOUBLE_EQ(dx.x, -1.0);
    EXPECT_DOUBLE_EQ(dx.y, -0.5);
    const Vec2 back = box.delta(b, a);
    EXPECT_DOUBLE_EQ(back.x, 1.0);
    EXPECT_DOUBLE_EQ(back.y, 0.5);
    // Displacement shorter than half a period: unchanged.
    const Vec2 near = box.delta({1.0, 1.0}, {3.0, 2.0});
    EXPECT_DOUBLE_EQ(near.x, 2.0);
    EXPECT_DOUBLE_EQ(near.y, 1.0);
    // Non-periodic directions never wrap.
    Box open;
    const Vec2 far = open.delta(a, b);
    EXPECT_DOUBLE_EQ(far.x, 9.0);
    EXPECT_DOUBLE_EQ(far.y, 3.5);

    // On the lattice: the first and last element of a row are neighbours through the boundary.
    const double d = 1e-3;
    const Lattice lat = build_lattice(periodic_block(d, 20, 20, true, true));
    const auto& row0 = lat.groups.at("block.bottom");
    int first = row0.front(), last = row0.front();
    for (int e : row0) {
        if (lat.position[e].x < lat.position[first].x)
            first = e;
        if (lat.position[e].x > lat.position[last].x)
            last = e;
    }
    const Vec2 w = lat.box.delta(lat.position[last], lat.position[first]);
    EXPECT_NEAR(w.x, d, 1e-12 * d);
    EXPECT_NEAR(w.y, 0.0, 1e-12 * d);
    // (The pair list is in (direction, row, column) order, not sorted: search it linearly.)
    EXPECT_NE(std::find(lat.pair.begin(), lat.pair.end(),
                        std::array<int, 2>{std::min(first, last), std::max(first, last)}),
              lat.pair.end());
}

TEST(PeriodicBlock, OddRowsPeriodicInYThrows) {
    EXPECT_THROW(build_lattice(periodic_block(1e-3, 20, 21, true, true)), std::invalid_argument);
    EXPECT_THROW(build_lattice(periodic_block(1e-3, 20, 21, false, true)), std::invalid_argument);
    // Odd rows are fine when y is not periodic.
    EXPECT_NO_THROW(build_lattice(periodic_block(1e-3, 20, 21, true, false)));
}

} // namespace
} // namespace mcafrac

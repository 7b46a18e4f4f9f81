// Small value types shared by the whole code: 2D vectors and the 3D-completed stress tensor.
#pragma once

#include <cmath>

namespace mcafrac {

/// A 2D vector (m, m/s, N, … depending on use).
struct Vec2 {
    double x = 0.0;
    double y = 0.0;
};

inline Vec2 operator+(Vec2 a, Vec2 b) {
    return {a.x + b.x, a.y + b.y};
}
inline Vec2 operator-(Vec2 a, Vec2 b) {
    return {a.x - b.x, a.y - b.y};
}
inline Vec2 operator*(double s, Vec2 a) {
    return {s * a.x, s * a.y};
}
inline double dot(Vec2 a, Vec2 b) {
    return a.x * b.x + a.y * b.y;
}
/// z-component of the 3D cross product a × b.
inline double cross(Vec2 a, Vec2 b) {
    return a.x * b.y - a.y * b.x;
}
inline double norm(Vec2 a) {
    return std::sqrt(dot(a, a));
}

/// Symmetric stress tensor of a 2D model, completed to 3D with the out-of-plane σzz (Pa).
struct Stress {
    double xx = 0.0;
    double yy = 0.0;
    double xy = 0.0;
    double zz = 0.0;

    /// 3D mean stress (σxx + σyy + σzz)/3 (Pa, tension positive).
    double mean() const { return (xx + yy + zz) / 3.0; }
    /// von Mises equivalent stress, paper Eq. (5) (Pa).
    double von_mises() const {
        const double a = xx - yy, b = yy - zz, c = zz - xx;
        return std::sqrt(0.5 * (a * a + b * b + c * c + 6.0 * xy * xy));
    }
};

} // namespace mcafrac

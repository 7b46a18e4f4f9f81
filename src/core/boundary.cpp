#include "core/boundary.hpp"

#include <algorithm>
#include <numeric>

namespace mcafrac {

double Motion::displacement(double t) const {
    if (t <= 0)
        return 0.0;
    if (ramp_time <= 0 || t >= ramp_time)
        return velocity * (t - 0.5 * ramp_time);
    const double xi = t / ramp_time;
    return velocity * ramp_time * (xi * xi * xi - 0.5 * xi * xi * xi * xi);
}

double Motion::speed(double t) const {
    if (t <= 0)
        return 0.0;
    if (ramp_time <= 0 || t >= ramp_time)
        return velocity;
    const double xi = t / ramp_time;
    return velocity * xi * xi * (3.0 - 2.0 * xi);
}

void Constraints::add(const BoundaryCondition& bc, const std::vector<int>& members,
                      ElementStore& el) {
    for (const int e : members) {
        element_.push_back(e);
        component_.push_back(bc.component);
        motion_.push_back(bc.motion);
        switch (bc.component) {
        case Component::x:
            reference_.push_back(el.x[e]);
            el.prescribed[e] |= dof_x;
            break;
        case Component::y:
            reference_.push_back(el.y[e]);
            el.prescribed[e] |= dof_y;
            break;
        case Component::theta:
            reference_.push_back(el.theta[e]);
            el.prescribed[e] |= dof_theta;
            break;
        }
    }
    by_element_.resize(element_.size());
    std::iota(by_element_.begin(), by_element_.end(), 0);
    std::stable_sort(by_element_.begin(), by_element_.end(),
                     [&](int a, int b) { return element_[a] < element_[b]; });
}

namespace {

/// The position and velocity arrays of each Component.
constexpr std::vector<double> ElementStore::*position_of[3] = {&ElementStore::x, &ElementStore::y,
                                                               &ElementStore::theta};
constexpr std::vector<double> ElementStore::*velocity_of[3] = {&ElementStore::vx, &ElementStore::vy,
                                                               &ElementStore::omega};

} // namespace

void Constraints::impose_position(std::size_t c, double t, ElementStore& el) const {
    const double value = reference_[c] + motion_[c].displacement(t);
    (el.*position_of[static_cast<int>(component_[c])])[element_[c]] = value;
}

void Constraints::impose_positions(double t, ElementStore& el) const {
    for (std::size_t c = 0; c < element_.size(); ++c)
        impose_position(c, t, el);
}

void Constraints::impose_positions(double t, ElementStore& el, int e0, int e1) const {
    auto c = std::lower_bound(by_element_.begin(), by_element_.end(), e0,
                              [&](int k, int e) { return element_[k] < e; });
    for (; c != by_element_.end() && element_[*c] < e1; ++c)
        impose_position(static_cast<std::size_t>(*c), t, el);
}

void Constraints::impose_velocities(double t, ElementStore& el) const {
    for (std::size_t c = 0; c < element_.size(); ++c)
        (el.*velocity_of[static_cast<int>(component_[c])])[element_[c]] = motion_[c].speed(t);
}

} // namespace mcafrac

// Kinematic boundary conditions on element groups (docs/model.md §7): a prescribed velocity
// component with a smooth C¹ start-up ramp, a fixed component (zero velocity), or a fixed rotation.
#pragma once

#include "core/store.hpp"

#include <string>
#include <vector>

namespace mcafrac {

enum class Component { x = 0, y = 1, theta = 2 };

/// Prescribed motion of one component: velocity v0 reached after a C¹ ramp of duration T,
/// v(t) = v0·s(t/T) with s(ξ) = ξ²(3 − 2ξ) for ξ < 1 and 1 after. The displacement is its exact
/// integral, U(t) = v0·T·(ξ³ − ξ⁴/2) for ξ < 1 and v0·(t − T/2) after. v0 = 0 fixes the component.
struct Motion {
    double velocity = 0;  ///< v0 (m/s or rad/s)
    double ramp_time = 0; ///< T (s); 0 = no ramp

    double displacement(double t) const;
    double speed(double t) const;
};

/// One prescribed component of one group.
struct BoundaryCondition {
    std::string group;
    Component component = Component::x;
    Motion motion;
};

/// The resolved constraints: element, component, reference value and motion.
class Constraints {
public:
    /// Adds `bc` for each element of `members`; the reference value is the current position or
    /// angle. Marks the DOF in el.prescribed.
    void add(const BoundaryCondition& bc, const std::vector<int>& members, ElementStore& el);
    /// Imposes positions/angles at time t (after the drift).
    void impose_positions(double t, ElementStore& el) const;
    /// The same for the elements e0 ≤ e < e1 only (the same values, and for one element in the
    /// same order): for a drift done block by block.
    void impose_positions(double t, ElementStore& el, int e0, int e1) const;
    /// Imposes velocities at time t (after the second kick).
    void impose_velocities(double t, ElementStore& el) const;
    std::size_t size() const { return element_.size(); }

private:
    void impose_position(std::size_t c, double t, ElementStore& el) const;
    std::vector<int> by_element_; ///< the constraints stably sorted by element
    std::vector<int> element_;
    std::vector<Component> component_;
    std::vector<double> reference_;
    std::vector<Motion> motion_;
};

} // namespace mcafrac

#include "core/store.hpp"

namespace mcafrac {

void ElementStore::resize(std::size_t count) {
    n = count;
    for (auto* v :
         {&x,  &y,  &vx,     &vy,   &theta,     &theta_old, &omega, &x_ref, &y_ref, &mass, &inertia,
          &fx, &fy, &torque, &dvol, &occupancy, &a,         &vol,   &sxx,   &syy,   &sxy,  &szz})
        v->assign(count, 0.0);
    material.assign(count, 0);
    body.assign(count, 0);
    prescribed.assign(count, 0);
}

void PairStore::resize(std::size_t count) {
    m = count;
    i.assign(count, 0);
    j.assign(count, 0);
    for (auto* v : {&r, &nx, &ny, &qi, &sigma, &tau, &sigma_v, &tau_v, &eta, &dr, &dl, &r_new,
                    &nx_new, &ny_new})
        v->assign(count, 0.0);
    bonded.assign(count, 1);
    interface.assign(count, 0);
}

} // namespace mcafrac

#include "core/simulation.hpp"

#include "core/phases.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string_view>

namespace mcafrac {

Simulation::Simulation(Lattice lattice, Model model, double dt)
    : lattice_(std::move(lattice)), model_(std::move(model)), dt_(dt) {
    const std::size_t n = lattice_.elements();
    el.resize(n);
    for (std::size_t e = 0; e < n; ++e) {
        el.x[e] = el.x_ref[e] = lattice_.position[e].x;
        el.y[e] = el.y_ref[e] = lattice_.position[e].y;
        el.body[e] = lattice_.body[e];
        el.material[e] = lattice_.body_material[lattice_.body[e]];
        el.mass[e] = model_.constants[el.material[e]].rho * model_.V;
        el.inertia[e] = el.mass[e] * model_.d * model_.d / 8.0;
    }
    pr.resize(lattice_.pair.size());
    for (std::size_t p = 0; p < pr.m; ++p) {
        const int i = lattice_.pair[p][0], j = lattice_.pair[p][1];
        pr.i[p] = i;
        pr.j[p] = j;
        const Vec2 dx = lattice_.box.delta(lattice_.position[i], lattice_.position[j]);
        pr.r[p] = norm(dx);
        pr.nx[p] = dx.x / pr.r[p];
        pr.ny[p] = dx.y / pr.r[p];
        pr.qi[p] = 0.5 * pr.r[p];
        pr.interface[p] = lattice_.body[i] != lattice_.body[j];
        pr.eta[p] =
            model_.damping_ratio * model_.critical_viscosity(el.material[i], el.material[j]);
    }
    StepPath path = StepPath::fast;
    if (const char* env = std::getenv("MCAFRAC_STEP_PATH"))
        if (std::string_view(env) == "reference")
            path = StepPath::reference;
    set_step_path(path);
    if (const char* env = std::getenv("MCAFRAC_FUSED"))
        fused_ = std::string_view(env) != "0";
    fast_.build(model_, el, pr);
}

void Simulation::set_step_path(StepPath path) {
    update_fields(); // the reference loops read the committed geometry from the store
    path_ = path;
    for (auto* v : {&pr.r_new, &pr.nx_new, &pr.ny_new}) {
        if (path == StepPath::reference) {
            v->resize(pr.m, 0.0);
        } else {
            v->clear();
            v->shrink_to_fit();
        }
    }
}

void Simulation::refresh_constants() {
    update_fields(); // build() takes the stores as they are
    fast_.build(model_, el, pr);
}

std::size_t Simulation::memory_bytes() const {
    std::size_t b = fast_.memory_bytes();
    for (const auto* v :
         {&el.x,     &el.y,      &el.vx,    &el.vy,        &el.theta,   &el.theta_old,
          &el.omega, &el.x_ref,  &el.y_ref, &el.mass,      &el.inertia, &el.fx,
          &el.fy,    &el.torque, &el.dvol,  &el.occupancy, &el.a,       &el.vol,
          &el.sxx,   &el.syy,    &el.sxy,   &el.szz,       &pr.r,       &pr.nx,
          &pr.ny,    &pr.qi,     &pr.sigma, &pr.tau,       &pr.sigma_v, &pr.tau_v,
          &pr.eta,   &pr.dr,     &pr.dl,    &pr.r_new,     &pr.nx_new,  &pr.ny_new})
        b += v->capacity() * sizeof(double);
    for (const auto* v : {&el.material, &el.body, &pr.i, &pr.j})
        b += v->capacity() * sizeof(int);
    for (const auto* v : {&el.prescribed, &pr.bonded, &pr.interface})
        b += v->capacity();
    return b;
}

void Simulation::restore(double time, long steps, long broken_total, const PhaseTimers& timers) {
    time_ = time;
    steps_ = steps;
    broken_total_ = broken_total;
    timers_ = timers;
    breaks_.clear();
    fast_.build(model_, el, pr); // the stores are the checkpoint's
}

void Simulation::add_boundary(const BoundaryCondition& bc) {
    auto it = lattice_.groups.find(bc.group);
    if (it == lattice_.groups.end())
        throw std::invalid_argument("unknown element group '" + bc.group + "'");
    constraints_.add(bc, it->second, el);
}

void Simulation::clear_boundaries() {
    constraints_ = Constraints{};
    std::fill(el.prescribed.begin(), el.prescribed.end(), 0);
}

void Simulation::compute_forces() {
    compute_forces(false);
}

bool Simulation::compute_forces(bool then_kick, const FastPath::Drift* drift) {
    breaks_.clear();
    bool kicked = false;
    if (path_ == StepPath::reference) {
        timers_.start(Phase::kinematics);
        pair_kinematics(lattice_.box, el, pr);
        timers_.start(Phase::mean_stress);
        mean_stress_predictor(model_, el, pr);
        timers_.start(Phase::pair_update);
        pair_update(model_, dt_, el, pr);
        timers_.start(Phase::tensors);
        element_tensors(model_, el, pr);
        timers_.start(Phase::criteria);
        evaluate_criteria(fracture_, el, pr, breaks_);
        timers_.start(Phase::forces);
        pair_forces(model_, el, pr);
        fast_.mark_fields_fresh();
    } else if (fused_) {
        // Phases kinematics to forces in one sweep, timed together (Phase::fused).
        timers_.start(Phase::fused);
        // The second half kick of a step, block by block right after the block's forces (the
        // forces are final there: criteria and breaks change no force of this step).
        fast_.sweep(lattice_.box, model_, dt_, fracture_, el, pr, then_kick ? mass_damping : -1.0,
                    drift);
        kicked = then_kick;
        timers_.start(Phase::criteria);
        fast_.criteria(fracture_, el, pr, breaks_);
    } else {
        timers_.start(Phase::kinematics);
        fast_.kinematics(lattice_.box, model_, el, pr);
        timers_.start(Phase::mean_stress);
        fast_.mean_stress(model_, el, pr);
        timers_.start(Phase::pair_update);
        fast_.pair_update(model_, dt_, el, pr);
        // One gather computes the element tensors and the forces: its time is under `forces`.
        timers_.start(Phase::forces);
        fast_.tensors_forces(model_, fracture_, el, pr);
        timers_.start(Phase::criteria);
        fast_.criteria(fracture_, el, pr, breaks_);
        timers_.start(Phase::forces);
    }
    // Breaking takes effect from the next step (shared note §12).
    break_pairs(breaks_, pr);
    broken_total_ += static_cast<long>(breaks_.size());
    timers_.stop();
    return kicked;
}

void Simulation::initialize() {
    constraints_.impose_positions(time_, el);
    compute_forces();
    constraints_.impose_velocities(time_, el);
}

void Simulation::step() {
    time_ = static_cast<double>(steps_ + 1) * dt_;
    bool kicked = false;
    if (path_ == StepPath::fast && fused_) {
        // The first half kick, the drift and the imposed positions block by block in the sweep,
        // just ahead of the blocks' kinematics (timed under Phase::fused).
        const FastPath::Drift d{mass_damping, &constraints_, time_};
        kicked = compute_forces(true, &d);
    } else {
        timers_.start(Phase::kick_drift);
        if (path_ == StepPath::reference) {
            half_kick(el, dt_, mass_damping);
            drift(el, dt_);
        } else {
            fast_.kick_drift(el, dt_, mass_damping);
        }
        constraints_.impose_positions(time_, el);
        kicked = compute_forces(true);
    }
    timers_.start(Phase::kick_bc);
    if (path_ == StepPath::reference)
        half_kick(el, dt_, mass_damping);
    else if (!kicked)
        fast_.half_kick(el, dt_, mass_damping);
    constraints_.impose_velocities(time_, el);
    timers_.stop();
    ++steps_;
}

double Simulation::kinetic_energy() const {
    double k = 0;
    for (std::size_t e = 0; e < el.n; ++e)
        k += 0.5 * (el.mass[e] * (el.vx[e] * el.vx[e] + el.vy[e] * el.vy[e]) +
                    el.inertia[e] * el.omega[e] * el.omega[e]);
    return k;
}

void Simulation::update_fields() {
    if (!fast_.fields_stale())
        return;
    // σ̄ of the last step had the faces of the pairs it broke still bonded.
    for (const BreakEvent& b : breaks_)
        pr.bonded[b.pair] = 1;
    fast_.update_fields(el, pr);
    for (const BreakEvent& b : breaks_)
        pr.bonded[b.pair] = 0;
}

double Simulation::elastic_energy() const {
    if (fast_.occupancy_stale())
        throw std::logic_error("Simulation::elastic_energy: el.occupancy is stale "
                               "(set_store_fields(false)); call update_fields() first");
    double w = 0;
    for (std::size_t p = 0; p < pr.m; ++p) {
        if (!pr.active(p))
            continue;
        const int i = pr.i[p], j = pr.j[p];
        const LawConstants& li = model_.law[el.material[i]];
        const LawConstants& lj = model_.law[el.material[j]];
        const double C = li.c + lj.c;
        const double many_body =
            (li.c * li.lambda_eff * el.vol[i] + lj.c * lj.lambda_eff * el.vol[j]) / C;
        const double s = pr.sigma[p] - many_body;
        w += 0.5 * model_.S * C * (s * s + pr.tau[p] * pr.tau[p]);
    }
    for (std::size_t e = 0; e < el.n; ++e) {
        const LawConstants& l = model_.law[el.material[e]];
        const double f_free = std::max(0.0, 2.0 - el.occupancy[e]);
        const double kappa = model_.V * l.lambda_eff * (1.0 + l.lambda_eff * f_free / l.two_g);
        w += 0.5 * kappa * el.vol[e] * el.vol[e];
    }
    return w;
}

Reaction Simulation::reaction(const std::string& group) const {
    auto it = lattice_.groups.find(group);
    if (it == lattice_.groups.end())
        throw std::invalid_argument("unknown element group '" + group + "'");
    Reaction r;
    for (const int e : it->second) {
        r.fx -= el.fx[e];
        r.fy -= el.fy[e];
        r.torque -= el.torque[e];
    }
    return r;
}

double Simulation::residual_force() const {
    double worst = 0;
    for (std::size_t e = 0; e < el.n; ++e) {
        if (!(el.prescribed[e] & dof_x))
            worst = std::max(worst, std::abs(el.fx[e]));
        if (!(el.prescribed[e] & dof_y))
            worst = std::max(worst, std::abs(el.fy[e]));
    }
    return worst;
}

int Simulation::find_blow_up(double speed_limit) const {
    const double lim2 = speed_limit * speed_limit;
    for (std::size_t e = 0; e < el.n; ++e) {
        const double v2 = el.vx[e] * el.vx[e] + el.vy[e] * el.vy[e];
        if (!std::isfinite(el.x[e]) || !std::isfinite(el.y[e]) || !std::isfinite(el.theta[e]) ||
            !std::isfinite(el.omega[e]) || !std::isfinite(v2) || v2 > lim2)
            return static_cast<int>(e);
    }
    return -1;
}

} // namespace mcafrac

#include "crush/dynamics/nsgs.h"

#include "crush/dynamics/sweep_plan.h"
#include "light_body_blocks.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>

#include <Eigen/LU>

namespace crush::dynamics {
namespace {


// Alart-Curnier function Phi(r) and a generalised Jacobian, u = q + W r.
struct AlartCurnier {
  const Mat3& W;
  const Vec3& q;
  double mu;
  double rho_n;
  double rho_t;

  Vec3 value(const Vec3& r, Mat3* jacobian) const {
    const Vec3 u = q + W * r;
    Vec3 phi;
    Mat3 J = Mat3::Zero();
    const double augmented_normal = r.x() - rho_n * u.x();
    const bool normal_active = augmented_normal > 0.0;
    Eigen::RowVector3d d_radius = Eigen::RowVector3d::Zero();  // d(mu max(a_n, 0)) / dr
    if (normal_active) {
      phi.x() = rho_n * u.x();
      J.row(0) = rho_n * W.row(0);
      d_radius = mu * (Eigen::RowVector3d(1.0, 0.0, 0.0) - rho_n * W.row(0));
    } else {
      phi.x() = r.x();
      J(0, 0) = 1.0;
    }
    const double radius = mu * std::max(augmented_normal, 0.0);
    const Eigen::Vector2d tau(r.y() - rho_t * u.y(), r.z() - rho_t * u.z());
    const double tau_norm = tau.norm();
    Eigen::Matrix<double, 2, 3> d_tau;  // d tau / dr
    d_tau.setZero();
    d_tau(0, 1) = 1.0;
    d_tau(1, 2) = 1.0;
    d_tau -= rho_t * W.bottomRows<2>();
    if (tau_norm <= radius) {  // sticking
      phi.y() = rho_t * u.y();
      phi.z() = rho_t * u.z();
      J.bottomRows<2>() = rho_t * W.bottomRows<2>();
    } else {  // sliding: phi_t = r_t - radius tau / |tau|
      const Eigen::Vector2d direction = tau / tau_norm;
      phi.y() = r.y() - radius * direction.x();
      phi.z() = r.z() - radius * direction.y();
      const Eigen::Matrix2d tangent_projector =
          (Eigen::Matrix2d::Identity() - direction * direction.transpose()) / tau_norm;
      Eigen::Matrix<double, 2, 3> dphi;
      dphi.setZero();
      dphi(0, 1) = 1.0;
      dphi(1, 2) = 1.0;
      dphi -= direction * d_radius + radius * tangent_projector * d_tau;
      J.bottomRows<2>() = dphi;
    }
    if (jacobian)
      *jacobian = J;
    return phi;
  }
};

Vec3 de_saxce_projection(const Mat3& W, const Vec3& q, double mu, Vec3 r, double rho) {
  for (int iteration = 0; iteration < 200; ++iteration) {
    const Vec3 u = q + W * r;
    const Vec3 modified(u.x() + mu * std::hypot(u.y(), u.z()), u.y(), u.z());
    const Vec3 next = project_on_cone(r - rho * modified, mu);
    if ((next - r).norm() <= 1e-14 * (next.norm() + 1e-300))
      return next;
    r = next;
  }
  return r;
}

Vec3 solve_normal_only(const Mat3& W, const Vec3& q) {
  return {std::max(0.0, -q.x() / W(0, 0)), 0.0, 0.0};
}

}  // namespace

Vec3 project_on_cone(const Vec3& r, double mu) {
  const double rn = r.x();
  const double rt = std::hypot(r.y(), r.z());
  if (rn >= 0.0 && rt <= mu * rn)
    return r;  // inside (with mu = 0 the cone is the half-line r_t = 0, r_n >= 0)
  if (mu * rt <= -rn)
    return Vec3::Zero();  // inside the polar cone
  const double normal = (rn + mu * rt) / (1.0 + mu * mu);
  const double scale = mu * normal / rt;
  return {normal, r.y() * scale, r.z() * scale};
}

double natural_map_residual(const Mat3& W, const Vec3& u, double mu, const Vec3& r) {
  const double rho = 1.0 / W(0, 0);
  const Vec3 modified(u.x() + mu * std::hypot(u.y(), u.z()), u.y(), u.z());
  return (r - project_on_cone(r - rho * modified, mu)).norm();
}

Vec3 solve_coulomb_contact(const Mat3& W, const Vec3& q, double mu, const Vec3& start,
                           bool* used_fallback) {
  if (used_fallback)
    *used_fallback = false;
  if (q.x() >= 0.0)
    return Vec3::Zero();  // separating: r = 0 satisfies both laws
  const Vec3 stick = -W.inverse() * q;
  if (stick.x() > 0.0 && std::hypot(stick.y(), stick.z()) <= mu * stick.x())
    return stick;

  const AlartCurnier equations{W, q, mu, 1.0 / W(0, 0), 2.0 / (W(1, 1) + W(2, 2))};
  // Start from the warm start if it is in the cone, else from the normal-only solution.
  Vec3 r = start;
  if (!(r.x() > 0.0) || std::hypot(r.y(), r.z()) > mu * r.x() * (1.0 + 1e-12)) {
    r = solve_normal_only(W, q);
  }
  const double scale = equations.rho_n * q.norm() + 1e-300;
  Mat3 J;
  Vec3 phi = equations.value(r, &J);
  double merit = phi.squaredNorm();
  for (int iteration = 0; iteration < 30; ++iteration) {
    if (std::sqrt(merit) <= 1e-12 * scale)
      return r;
    const Eigen::PartialPivLU<Mat3> lu(J);
    const Vec3 step = lu.solve(-phi);
    if (!step.allFinite())
      break;
    double length = 1.0;
    bool accepted = false;
    for (int halving = 0; halving < 20; ++halving, length *= 0.5) {
      const Vec3 trial = r + length * step;
      Mat3 trial_jacobian;
      const Vec3 trial_phi = equations.value(trial, &trial_jacobian);
      const double trial_merit = trial_phi.squaredNorm();
      if (trial_merit <= (1.0 - 1e-4 * length) * merit) {
        r = trial;
        phi = trial_phi;
        J = trial_jacobian;
        merit = trial_merit;
        accepted = true;
        break;
      }
    }
    if (!accepted)
      break;
  }
  if (std::sqrt(merit) <= 1e-9 * scale)
    return r;
  if (used_fallback)
    *used_fallback = true;
  return de_saxce_projection(W, q, mu, project_on_cone(r, mu), equations.rho_n);
}

namespace {

// Gauss-Seidel over order[begin, end): each contact solved exactly for the current velocities of
// the others, then over-relaxed, r <- P_K(r + omega (r_local - r)). False if an impulse became
// non-finite; stats.failed_contact names it.
bool sweep_chunk(ContactProblem& problem, const SweepPlan& plan, int begin, int end,
                 const SolverSettings& settings, bool frictionless, SolverStats& stats) {
  const double omega = settings.relaxation;
  for (int i = begin; i < end; ++i) {
    const int c = plan.order[i];
    SolverContact& contact = problem.contacts[c];
    Vec3 q = local_velocity(problem, contact) - contact.delassus * contact.impulse;
    q.x() += contact.gap_bias;
    if (!q.allFinite()) {  // max(0, NaN) would silently read as "no impulse"
      stats.failed_contact = c;
      return false;
    }
    const bool normal_only = frictionless || contact.friction == 0.0;
    Vec3 next;
    if (normal_only) {
      next = solve_normal_only(contact.delassus, q);
    } else {
      bool fallback = false;
      next = solve_coulomb_contact(contact.delassus, q, contact.friction, contact.impulse,
                                   &fallback);
      ++stats.cone_solves;
      if (fallback)
        ++stats.newton_fallbacks;
    }
    if (omega != 1.0) {
      next = contact.impulse + omega * (next - contact.impulse);
      next = normal_only ? Vec3(std::max(next.x(), 0.0), 0.0, 0.0)
                         : project_on_cone(next, contact.friction);
    }
    if (!next.allFinite()) {
      stats.failed_contact = c;
      return false;
    }
    apply_impulse(problem, contact, next - contact.impulse);
    contact.impulse = next;
  }
  stats.contact_updates += end - begin;
  return true;
}

}  // namespace

double contact_velocity_error(const ContactProblem& problem, const SolverContact& contact,
                              bool frictionless) {
  Vec3 u = local_velocity(problem, contact);
  u.x() += contact.gap_bias;
  const double mu = frictionless ? 0.0 : contact.friction;
  return contact.delassus(0, 0) * natural_map_residual(contact.delassus, u, mu, contact.impulse);
}

namespace {

// The sweeps and the stop rule, over the contacts in the plan's order. Every sum is taken in
// contact order, whatever the team size.
SolverStats sweep_until_converged(ContactProblem& problem, const SweepPlan& plan,
                                  const SolverSettings& settings, bool frictionless,
                                  ThreadTeam* team) {
  SolverStats stats;
  stats.order = plan.kind;
  auto& contacts = problem.contacts;
  const std::size_t n = contacts.size();
  const int members = plan.members;
  const bool accelerated =
      settings.acceleration == SolverAcceleration::kNonsmoothConjugateGradient;
  // Per contact, so that every sum below is taken in contact order whatever the team size.
  std::vector<Vec3> before(n);      // impulses before the sweep
  std::vector<Vec3> direction(n);   // conjugate direction p (accelerated only)
  std::vector<double> per_contact(n);   // squared impulse change of the sweep
  std::vector<double> per_contact_error(n);  // squared velocity error (at checks)
  std::vector<double> per_contact_size(n);   // squared impulse (at checks)
  // Each member counts into its own cache line: the counters change at every contact, and two
  // members writing one line would pass it back and forth between the cores.
  struct alignas(64) MemberStats {
    SolverStats stats;
  };
  std::vector<MemberStats> member_stats(members);
  std::atomic<bool> failed{false};
  // Light bodies between heavy ones (light_body_blocks.h): after each sweep, member 0 solves
  // each one's contacts as one block while the others wait.
  const std::vector<ContactBlock> blocks = light_body_blocks(problem);
  struct Shared {  // written by member 0 between barriers
    bool stop = false;
    double previous_step_norm = 0.0;  // ||g_k-1||^2
    double beta = 0.0;                // this sweep's conjugate-gradient weight (or < 0: restart)
  } shared;

  // Runs body(c) over this member's chunks of every colour, colour after colour, with a barrier
  // between colours: the same contacts for any pass, so passes never race.
  auto for_my_contacts = [&](int member, auto&& body, bool between_colours) {
    for (int k = 0; k < plan.colours; ++k) {
      for (int i = plan.begin(k, member); i < plan.end(k, member); ++i)
        body(plan.order[i]);
      if (between_colours && team)
        team->barrier();
    }
  };
  auto region = [&](int member) {
    SolverStats& mine = member_stats[member].stats;
    for (int sweep = 1; sweep <= settings.max_sweeps; ++sweep) {
      const bool check = sweep % settings.check_interval == 0 || sweep == settings.max_sweeps;
      const bool measured = check || accelerated;  // this sweep's impulse change is needed
      if (measured)
        for_my_contacts(member, [&](int c) { before[c] = contacts[c].impulse; }, false);
      // A member whose impulse became non-finite says so before the colour's barrier, so after
      // the last colour every member knows, whatever the timing.
      bool ok = true;
      for (int k = 0; k < plan.colours; ++k) {
        ok = ok && sweep_chunk(problem, plan, plan.begin(k, member), plan.end(k, member),
                               settings, frictionless, mine);
        if (!ok)
          failed.store(true, std::memory_order_relaxed);
        if (team)
          team->barrier();
      }
      if (failed.load(std::memory_order_relaxed)) {
        mine.sweeps = sweep;
        return;
      }
      if (!blocks.empty()) {
        if (member == 0) {
          for (const ContactBlock& block : blocks)
            mine.block_solves += solve_block(problem, block, frictionless) ? 1 : 0;
        }
        if (team)
          team->barrier();
      }
      // Between checks, plain sweeps need no meeting beyond the colours' barriers: the last
      // sweep is always a check, so the stop rule below sees every run's end.
      if (!measured)
        continue;
      const bool residual_check =
          check && settings.criterion == ConvergenceCriterion::kVelocityResidual;
      for_my_contacts(
          member,
          [&](int c) {
            per_contact[c] = (contacts[c].impulse - before[c]).squaredNorm();
            if (check)
              per_contact_size[c] = contacts[c].impulse.squaredNorm();
            if (residual_check)
              per_contact_error[c] =
                  std::pow(contact_velocity_error(problem, contacts[c], frictionless), 2);
          },
          false);
      if (team)
        team->barrier();
      if (member == 0) {
        double step_norm = 0.0;
        for (double x : per_contact)
          step_norm += x;
        stats.sweeps = sweep;
        if (check) {
          // Member 0 sums what each member measured on its own contacts: reading the others'
          // contacts here would pull their cache lines across while the others wait.
          double magnitude = 0.0;
          for (double x : per_contact_size)
            magnitude += x;
          stats.change = magnitude > 0.0 ? std::sqrt(step_norm / magnitude) : 0.0;
          double measure = stats.change;
          if (residual_check) {
            double sum = 0.0;
            for (double x : per_contact_error)
              sum += x;
            measure = std::sqrt(sum / static_cast<double>(n)) / problem.velocity_scale;
          }
          if (measure <= settings.tolerance) {
            stats.converged = true;
            shared.stop = true;
          }
        }
        if (accelerated) {
          // Nonsmooth nonlinear conjugate gradient (Silcowitz, Niebe & Erleben, The Visual
          // Computer 26 (2010)): the sweep's step g_k = GS(r) - r is the descent direction;
          // p_k = g_k + beta p_k-1 with Fletcher-Reeves beta = ||g_k||^2 / ||g_k-1||^2,
          // restarted from p = g_k when beta > 1 (the sweeps stopped contracting). The extra
          // beta p_k-1 is applied to impulses and velocities; the next sweep's local solves
          // bring every contact back into its cone.
          const double beta =
              shared.previous_step_norm > 0.0 ? step_norm / shared.previous_step_norm : 0.0;
          shared.previous_step_norm = step_norm;
          shared.beta = sweep == 1 || beta > 1.0 ? -1.0 : beta;
        }
        if (sweep == settings.max_sweeps)
          shared.stop = true;
      }
      if (team)
        team->barrier();
      if (shared.stop)
        return;
      if (accelerated) {
        const double beta = shared.beta;
        for_my_contacts(
            member,
            [&](int c) {
              SolverContact& contact = contacts[c];
              if (beta < 0.0) {
                direction[c] = contact.impulse - before[c];
                return;
              }
              const Vec3 extra = beta * direction[c];
              apply_impulse(problem, contact, extra);
              direction[c] = contact.impulse - before[c] + extra;
              contact.impulse += extra;
            },
            true);
      }
    }
  };
  if (team)
    team->run(region);
  else
    region(0);

  for (const auto& [m] : member_stats) {
    stats.contact_updates += m.contact_updates;
    stats.cone_solves += m.cone_solves;
    stats.newton_fallbacks += m.newton_fallbacks;
    stats.block_solves += m.block_solves;
    if (m.failed_contact >= 0 &&
        (stats.failed_contact < 0 || m.failed_contact < stats.failed_contact)) {
      stats.failed_contact = m.failed_contact;
    }
    stats.sweeps = std::max(stats.sweeps, m.sweeps);
  }
  if (stats.failed_contact >= 0)
    return stats;
  double sum = 0.0;
  for (const SolverContact& contact : contacts)
    sum += std::pow(contact_velocity_error(problem, contact, frictionless), 2);
  stats.residual = std::sqrt(sum / static_cast<double>(n)) / problem.velocity_scale;
  return stats;
}

}  // namespace

SolverStats solve_nsgs(ContactProblem& problem, const SolverSettings& settings, bool frictionless,
                       ThreadTeam* team) {
  const std::size_t n = problem.contacts.size();
  if (n == 0) {
    SolverStats stats;
    stats.converged = true;
    return stats;
  }
  if (settings.threads <= 1)
    return sweep_until_converged(problem, sequential_plan(n), settings, frictionless, nullptr);
  if (team && n < static_cast<std::size_t>(settings.contacts_per_thread) *
                      static_cast<std::size_t>(team->size())) {
    team = nullptr;  // too small to share: the same order on the caller alone
  }
  const SweepPlan plan = parallel_plan(problem, team ? team->size() : 1, settings.threads);
  // The members' contacts laid out one after another in memory, in the plan's order, so that
  // no two members write the same cache line (in the problem's own order the slabs interleave
  // and the members would fight over every line), and the bodies likewise, in the order the
  // plan first touches them: a member's bodies then lie together, and only those on a cut
  // between two members' slabs share lines. Both are put back in the problem's order after.
  const std::size_t body_count = problem.bodies.size();
  std::vector<int> new_index(body_count, -1);
  int next = 0;
  for (const int c : plan.order) {
    for (const int b : {problem.contacts[c].body_a, problem.contacts[c].body_b}) {
      if (new_index[b] < 0)
        new_index[b] = next++;
    }
  }
  for (int& index : new_index) {
    if (index < 0)
      index = next++;
  }
  ContactProblem laid_out;
  laid_out.velocity_scale = problem.velocity_scale;
  laid_out.bodies.resize(body_count);
  for (std::size_t b = 0; b < body_count; ++b)
    laid_out.bodies[new_index[b]] = problem.bodies[b];
  laid_out.contacts.reserve(n);
  for (const int c : plan.order) {
    laid_out.contacts.push_back(problem.contacts[c]);
    SolverContact& contact = laid_out.contacts.back();
    contact.body_a = new_index[contact.body_a];
    contact.body_b = new_index[contact.body_b];
  }
  SweepPlan in_memory_order = plan;
  for (std::size_t i = 0; i < n; ++i)
    in_memory_order.order[i] = static_cast<int>(i);
  SolverStats stats =
      sweep_until_converged(laid_out, in_memory_order, settings, frictionless, team);
  for (std::size_t b = 0; b < body_count; ++b)
    problem.bodies[b] = laid_out.bodies[new_index[b]];
  for (std::size_t i = 0; i < n; ++i)
    problem.contacts[plan.order[i]].impulse = laid_out.contacts[i].impulse;
  if (stats.failed_contact >= 0)
    stats.failed_contact = plan.order[stats.failed_contact];
  return stats;
}

}  // namespace crush::dynamics

// Nonlinear Gauss-Seidel (NSGS) over contacts for the contact problem (contact_problem.h).
//
// Each sweep visits the contacts in order; for contact c it removes the contact's own
// contribution from the current relative velocity, u_c = q'_c + W_cc r_c, and solves the
// single-contact problem exactly:
//  - frictionless: r_n = max(0, -(q'_n + b_n) / W_nn), the normal-only fast path;
//  - frictional: Alart-Curnier's augmented-Lagrangian equations (Alart & Curnier, CMAME 92
//    (1991); Jourdan, Alart & Jean, CMAME 155 (1998)) by a semismooth Newton method with
//    rho_n = 1 / W_nn, rho_t = 2 / (W_t1t1 + W_t2t2), an Armijo line search on the residual,
//    after the two closed-form cases (separation r = 0, sticking r = -W^-1 q); if Newton fails
//    it falls back to De Saxce's projection iteration r <- P_K(r - rho (u + mu ||u_t|| n))
//    (De Saxce & Feng 1991).
// The impulse change is applied to both bodies at once, so later contacts in the sweep see it.
// Convergence, checked every `check_interval` sweeps. The default criterion is the velocity
// residual: the natural-map residual of each contact, W_nn ||r - P_K(r - (u + b + mu ||u_t|| n)
// / W_nn)||, is the velocity error the contact still has (how fast it still sinks or slips
// against its law); its quadratic mean over the contacts, divided by the problem's velocity
// scale (contact_problem.h: gravity times h, the plate speed, the bodies' speeds), must fall
// below the tolerance. The older criterion (after LMGC90's "Quad"), the quadratic-mean impulse
// change of one sweep relative to the quadratic-mean impulse, is kept for comparison: it is not
// honest under load. A heavily loaded contact makes the mean impulse large, so a relative change
// of 1e-4 still lets a light grain under it sink at 1e-4 of impulse over mass, a good fraction of
// the plate speed; and where no finite impulse exists (a rigid plate on a locked column) the
// impulses grow without bound, their relative change shrinks, and the jam passes as converged.
// The velocity residual sees both. `stats.residual` is that relative velocity residual after
// the last sweep, `stats.change` the last relative impulse change, whichever criterion stopped.
#pragma once

#include <cstdint>
#include <string>

#include "crush/dynamics/contact_problem.h"
#include "crush/dynamics/thread_team.h"

namespace crush::dynamics {

enum class SolverAcceleration {
  kNone,                        // plain (over-relaxed) Gauss-Seidel
  kNonsmoothConjugateGradient,  // NNCG on top of the sweeps (Silcowitz et al. 2010)
};

enum class ConvergenceCriterion {
  kVelocityResidual,  // rms velocity residual / velocity scale <= tolerance
  kImpulseChange,     // rms impulse change of a sweep / rms impulse <= tolerance
};

struct SolverSettings {
  double tolerance = 1e-4;  // of the convergence criterion (relative, see above); (0, 1)
  int max_sweeps = 1000;    // iteration cap, >= 1
  int check_interval = 5;   // sweeps between convergence checks, >= 1
  double relaxation = 1.0;  // over-relaxation omega of each local update, (0, 2)
  SolverAcceleration acceleration = SolverAcceleration::kNone;
  ConvergenceCriterion criterion = ConvergenceCriterion::kVelocityResidual;
  // Members of the sweep, >= 1. With 1 the contacts are swept in their own order; with more
  // the problem is cut into two slabs per thread, or coloured where it is too short for slabs
  // (see nsgs.cpp, SweepPlan). The result is deterministic for a given thread count, and
  // differs between thread counts.
  int threads = 1;
  // Below this many contacts per thread the barriers cost more than the sweep, and the caller
  // sweeps the same coloured order alone (same result). >= 1; tests lower it to exercise the
  // team on small problems.
  int contacts_per_thread = 512;
};

// How a sweep with threads > 1 was ordered (nsgs.cpp, SweepPlan).
enum class SweepOrder {
  kSequential,  // threads = 1: the contacts' own order
  kSlabs,       // slabs across the longest extent, even slabs then odd ones
  kColoured,    // body-pair groups coloured so that no two of a colour share a body
};

struct SolverStats {
  SweepOrder order = SweepOrder::kSequential;
  int sweeps = 0;
  bool converged = false;
  double change = 0.0;    // last checked relative impulse change
  double residual = 0.0;  // final rms velocity residual over the velocity scale
  std::int64_t contact_updates = 0;
  std::int64_t cone_solves = 0;  // frictional local solves (zero on the frictionless path)
  std::int64_t newton_fallbacks = 0;
  std::int64_t block_solves = 0;  // light bodies' blocks solved (light_body_blocks.h)
  int failed_contact = -1;  // index of the contact whose impulse became non-finite
};

// Solves in place (impulses and body velocities). `frictionless` selects the normal-only local
// solver for every contact (all friction coefficients zero). With settings.threads > 1 the
// sweep is coloured and runs on `team` (its size need not equal settings.threads; without a
// team the coloured sweep runs on the caller alone, with the same result).
SolverStats solve_nsgs(ContactProblem& problem, const SolverSettings& settings, bool frictionless,
                       ThreadTeam* team = nullptr);

// The local solution for one contact (exposed for tests): W the Delassus block, q the local
// velocity without this contact's impulse plus b_n on the normal, mu the friction coefficient,
// start the initial guess. Returns the local impulse.
Vec3 solve_coulomb_contact(const Mat3& W, const Vec3& q, double mu, const Vec3& start,
                           bool* used_fallback = nullptr);

// W_nn times the natural-map residual of one contact for the problem's current velocities and
// impulses: the velocity error the contact still has (the quantity the stop rule averages).
double contact_velocity_error(const ContactProblem& problem, const SolverContact& contact,
                              bool frictionless);

// Projection onto the Coulomb cone K = {r : ||r_t|| <= mu r_n} (local coordinates, n first).
Vec3 project_on_cone(const Vec3& r, double mu);

// ||r - P_K(r - rho (u + mu ||u_t|| n))|| for one contact; u includes the gap bias.
double natural_map_residual(const Mat3& W, const Vec3& u, double mu, const Vec3& r);

}  // namespace crush::dynamics

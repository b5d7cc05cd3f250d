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
// Convergence (after LMGC90's "Quad" criterion): every `check_interval` sweeps, the quadratic
// mean of the impulse change over the last sweep relative to the quadratic mean impulse is
// compared with the tolerance. The reported residual is the normalised natural-map residual
// ||r - P_K(r - rho (u + b + mu ||u_t|| n))|| / ||r|| over all contacts after the last sweep.
#pragma once

#include <cstdint>
#include <string>

#include "crush/dynamics/contact_problem.h"

namespace crush::dynamics {

struct SolverSettings {
  double tolerance = 1e-4;  // relative quadratic-mean impulse change; (0, 1)
  int max_sweeps = 1000;    // iteration cap, >= 1
  int check_interval = 5;   // sweeps between convergence checks, >= 1
};

struct SolverStats {
  int sweeps = 0;
  bool converged = false;
  double change = 0.0;    // last checked relative impulse change
  double residual = 0.0;  // final normalised natural-map residual
  std::int64_t contact_updates = 0;
  std::int64_t cone_solves = 0;  // frictional local solves (zero on the frictionless path)
  std::int64_t newton_fallbacks = 0;
  int failed_contact = -1;  // index of the contact whose impulse became non-finite
};

// Solves in place (impulses and body velocities). `frictionless` selects the normal-only local
// solver for every contact (all friction coefficients zero).
SolverStats solve_nsgs(ContactProblem& problem, const SolverSettings& settings, bool frictionless);

// The local solution for one contact (exposed for tests): W the Delassus block, q the local
// velocity without this contact's impulse plus b_n on the normal, mu the friction coefficient,
// start the initial guess. Returns the local impulse.
Vec3 solve_coulomb_contact(const Mat3& W, const Vec3& q, double mu, const Vec3& start,
                           bool* used_fallback = nullptr);

// ||r - P_K(r - rho (u + mu ||u_t|| n))|| for one contact; u includes the gap bias.
double natural_map_residual(const Mat3& W, const Vec3& u, double mu, const Vec3& r);

}  // namespace crush::dynamics

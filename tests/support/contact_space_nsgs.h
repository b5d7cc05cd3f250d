// Nonlinear Gauss-Seidel on an assembled Delassus matrix W (contact space), for solving a
// Siconos-dumped problem (siconos_problem.h) with crush's solver.
//
// crush's own NSGS (crush/dynamics/nsgs.h) keeps body velocities and applies each impulse change
// to the two bodies; a dumped problem has no bodies, only u = W r + q. This driver keeps crush's
// sweep and everything per contact the same and replaces only the velocity bookkeeping:
//  - sweep in contact order; for contact c, q'_c = q_c + sum_{d != c} W_cd r_d (one block row of
//    W, the current r of earlier contacts of this sweep included: Gauss-Seidel);
//  - crush's local solver solve_coulomb_contact(W_cc, q'_c, mu_c, r_c) (normal-only when
//    mu_c = 0); q'_c needs no gap bias, Siconos' q already contains it;
//  - crush's stopping rule: every `check_interval` sweeps, sqrt(sum ||r - r_prev||^2 /
//    sum ||r||^2) over the last sweep <= tolerance, at most `max_sweeps` sweeps;
//  - or Siconos' relative natural-map error (siconos_residual) <= tolerance, evaluated every
//    `check_interval` sweeps (one W r product per evaluation, timed with the solve);
//  - or Siconos 4.4's default rule for fc3d_nsgs (ERROR_EVALUATION_LIGHT_WITH_FULL_FINAL in
//    numerics/src/FrictionContact/fc3d_nsgs.c): after every sweep the "light" error, crush's
//    impulse change, is compared with a working tolerance (initially the tolerance); only when
//    it is below is the full error computed, and if that is above the tolerance the working
//    tolerance becomes light * tolerance / full and the sweeps go on.
#pragma once

#include <cstdint>
#include <vector>

#include "crush/dynamics/nsgs.h"
#include "siconos_problem.h"

namespace crush::testing {

enum class StopRule {
  kCrushImpulseChange,  // crush's relative quadratic-mean impulse change
  kSiconosResidual,     // Siconos' relative natural-map error
  kSiconosDefault,      // Siconos 4.4's light error with a full final check
};

struct ContactSpaceSettings {
  StopRule stop = StopRule::kCrushImpulseChange;
  dynamics::SolverSettings solver;  // tolerance, sweep cap and check interval of the rule
};

struct ContactSpaceStats {
  int sweeps = 0;
  bool converged = false;
  double change = 0.0;            // crush's criterion over the last sweep (Siconos' light error)
  double siconos_residual = 0.0;  // Siconos' error after the last sweep
  std::int64_t contact_updates = 0;
  std::int64_t newton_fallbacks = 0;
  int failed_contact = -1;  // contact whose local problem or impulse became non-finite
};

// Solves in place: `impulse` holds the warm start (one local (n, t1, t2) vector per contact).
ContactSpaceStats solve_contact_space_nsgs(const SiconosProblem& problem,
                                           std::vector<Vec3>& impulse,
                                           const ContactSpaceSettings& settings);

}  // namespace crush::testing

#include "contact_space_nsgs.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace crush::testing {

ContactSpaceStats solve_contact_space_nsgs(const SiconosProblem& problem,
                                           std::vector<Vec3>& impulse,
                                           const ContactSpaceSettings& settings) {
  assert(static_cast<int>(impulse.size()) == problem.contact_count);
  const dynamics::SolverSettings& rule = settings.solver;
  double light_tolerance = rule.tolerance;  // Siconos' default rule lowers it as it goes
  ContactSpaceStats stats;
  for (int sweep = 1; sweep <= rule.max_sweeps; ++sweep) {
    double change = 0.0, magnitude = 0.0;  // sum ||r - r_before||^2 and sum ||r||^2
    for (int c = 0; c < problem.contact_count; ++c) {
      Vec3 q = problem.q[c];
      for (int k = problem.row_start[c]; k < problem.row_start[c + 1]; ++k) {
        if (k != problem.diagonal_block[c])
          q += problem.blocks[k] * impulse[problem.block_column[k]];
      }
      if (!q.allFinite()) {  // max(0, NaN) would silently read as "no impulse"
        stats.failed_contact = c;
        stats.sweeps = sweep;
        return stats;
      }
      const Mat3& W = problem.blocks[problem.diagonal_block[c]];
      const double mu = problem.friction[c];
      Vec3 next;
      if (mu == 0.0) {
        next = Vec3(std::max(0.0, -q.x() / W(0, 0)), 0.0, 0.0);
      } else {
        bool fallback = false;
        next = dynamics::solve_coulomb_contact(W, q, mu, impulse[c], &fallback);
        stats.newton_fallbacks += fallback;
      }
      if (!next.allFinite()) {
        stats.failed_contact = c;
        stats.sweeps = sweep;
        return stats;
      }
      change += (next - impulse[c]).squaredNorm();
      magnitude += next.squaredNorm();
      impulse[c] = next;
    }
    stats.contact_updates += problem.contact_count;
    stats.sweeps = sweep;
    stats.change = magnitude > 0.0 ? std::sqrt(change / magnitude) : 0.0;
    if (sweep % rule.check_interval != 0)
      continue;
    if (settings.stop == StopRule::kCrushImpulseChange) {
      stats.converged = stats.change <= rule.tolerance;
    } else if (settings.stop == StopRule::kSiconosResidual) {
      stats.converged = siconos_residual(problem, impulse) <= rule.tolerance;
    } else if (stats.change < light_tolerance) {  // kSiconosDefault
      const double residual = siconos_residual(problem, impulse);
      stats.converged = residual <= rule.tolerance;
      if (!stats.converged)
        light_tolerance = stats.change / residual * rule.tolerance;
    }
    if (stats.converged)
      break;
  }
  stats.siconos_residual = siconos_residual(problem, impulse);
  return stats;
}

}  // namespace crush::testing

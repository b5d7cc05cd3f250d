#include "contact_space_nsgs.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace crush::testing {
namespace {

double relative_change(const std::vector<Vec3>& impulse, const std::vector<Vec3>& previous) {
  double change = 0.0, magnitude = 0.0;
  for (std::size_t c = 0; c < impulse.size(); ++c) {
    change += (impulse[c] - previous[c]).squaredNorm();
    magnitude += impulse[c].squaredNorm();
  }
  return magnitude > 0.0 ? std::sqrt(change / magnitude) : 0.0;
}

}  // namespace

ContactSpaceStats solve_contact_space_nsgs(const SiconosProblem& problem,
                                           std::vector<Vec3>& impulse,
                                           const ContactSpaceSettings& settings) {
  assert(static_cast<int>(impulse.size()) == problem.contact_count);
  const dynamics::SolverSettings& rule = settings.solver;
  ContactSpaceStats stats;
  std::vector<Vec3> previous(impulse.size());
  for (int sweep = 1; sweep <= rule.max_sweeps; ++sweep) {
    const bool check = sweep % rule.check_interval == 0 || sweep == rule.max_sweeps;
    // crush's change is always reported for the last sweep, so keep the sweep's start then.
    if (check || settings.stop == StopRule::kSiconosResidual)
      previous = impulse;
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
      impulse[c] = next;
    }
    stats.contact_updates += problem.contact_count;
    stats.sweeps = sweep;
    if (!check)
      continue;
    if (settings.stop == StopRule::kCrushImpulseChange) {
      stats.change = relative_change(impulse, previous);
      if (stats.change <= rule.tolerance) {
        stats.converged = true;
        break;
      }
    } else {
      stats.siconos_residual = siconos_residual(problem, impulse);
      if (stats.siconos_residual <= rule.tolerance) {
        stats.converged = true;
        break;
      }
    }
  }
  // Both criteria at the end, whichever one stopped the solve.
  stats.change = relative_change(impulse, previous);
  stats.siconos_residual = siconos_residual(problem, impulse);
  return stats;
}

}  // namespace crush::testing

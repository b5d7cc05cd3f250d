#include "crush/dynamics/sweep_plan.h"

#include <algorithm>
#include <cstdint>
#include <limits>

namespace crush::dynamics {

SweepPlan sequential_plan(std::size_t contacts) {
  SweepPlan plan;
  plan.order.resize(contacts);
  for (std::size_t c = 0; c < contacts; ++c)
    plan.order[c] = static_cast<int>(c);
  plan.bounds = {0, static_cast<int>(contacts)};
  return plan;
}

namespace {

// The slab plan above, or nothing if the moving bodies are too short for two slabs a thread.
// There are two slabs per thread, so that each phase gives every thread one slab, and the cuts
// are placed so that the slabs hold equal numbers of contacts; a cut is moved up where that
// would leave a slab narrower than two lever arms.
std::optional<SweepPlan> slab_plan(const ContactProblem& problem, int members, int threads) {
  Vec3 low = Vec3::Constant(std::numeric_limits<double>::infinity());
  Vec3 high = -low;
  for (const SolverBody& body : problem.bodies) {
    if (!moves(body))
      continue;
    low = low.cwiseMin(body.position);
    high = high.cwiseMax(body.position);
  }
  double reach = 0.0;  // the largest lever arm: no body reaches farther to a contact
  for (const SolverContact& contact : problem.contacts)
    reach = std::max({reach, contact.lever_a.norm(), contact.lever_b.norm()});
  int axis = 0;
  const double extent = (high - low).maxCoeff(&axis);
  const int slabs = 2 * threads;
  const double min_width = 2.0 * reach;
  if (!std::isfinite(extent) || !(reach > 0.0) || extent < slabs * min_width)
    return std::nullopt;
  auto coordinate = [&](int b) { return problem.bodies[b].position[axis]; };
  // A contact goes to the slab of its lower moving body: cut at the quantiles of that height.
  std::vector<double> keys;
  keys.reserve(problem.contacts.size());
  for (const SolverContact& contact : problem.contacts) {
    const bool a_moves = moves(problem.bodies[contact.body_a]);
    const bool b_moves = moves(problem.bodies[contact.body_b]);
    if (a_moves && b_moves)
      keys.push_back(std::min(coordinate(contact.body_a), coordinate(contact.body_b)));
    else if (a_moves || b_moves)
      keys.push_back(coordinate(a_moves ? contact.body_a : contact.body_b));
  }
  std::sort(keys.begin(), keys.end());
  std::vector<double> cuts(slabs - 1);  // slab k holds [cuts[k-1], cuts[k])
  double previous = low[axis];
  for (int k = 0; k < slabs - 1; ++k) {
    const std::size_t at = keys.size() * static_cast<std::size_t>(k + 1) / slabs;
    const double quantile = keys.empty() ? low[axis] : keys[std::min(at, keys.size() - 1)];
    cuts[k] = std::max(quantile, previous + min_width);
    previous = cuts[k];
  }
  if (high[axis] - cuts.back() < min_width)  // the top slab too would be too narrow
    return std::nullopt;
  auto slab_of = [&](int b) {
    return static_cast<int>(std::upper_bound(cuts.begin(), cuts.end(), coordinate(b)) -
                            cuts.begin());
  };
  std::vector<std::vector<int>> in_slab(slabs);
  std::vector<int> far_apart;
  for (std::size_t c = 0; c < problem.contacts.size(); ++c) {
    const SolverContact& contact = problem.contacts[c];
    const bool a_moves = moves(problem.bodies[contact.body_a]);
    const bool b_moves = moves(problem.bodies[contact.body_b]);
    if (!a_moves && !b_moves) {
      far_apart.push_back(static_cast<int>(c));
      continue;
    }
    const int sa = a_moves ? slab_of(contact.body_a) : slab_of(contact.body_b);
    const int sb = b_moves ? slab_of(contact.body_b) : sa;
    if (std::abs(sa - sb) <= 1)
      in_slab[std::min(sa, sb)].push_back(static_cast<int>(c));
    else
      far_apart.push_back(static_cast<int>(c));
  }
  SweepPlan plan;
  plan.members = members;
  plan.kind = SweepOrder::kSlabs;
  plan.colours = 3;
  for (int parity = 0; parity < 2; ++parity) {
    std::vector<std::vector<int>> units;
    for (int slab = parity; slab < slabs; slab += 2)
      units.push_back(std::move(in_slab[slab]));
    plan.add_colour(units);
  }
  plan.add_colour({far_apart});  // one unit: member 0 alone
  return plan;
}

SweepPlan coloured_plan(const ContactProblem& problem, int members) {
  const auto& contacts = problem.contacts;
  // Groups: runs of consecutive contacts between the same two bodies.
  std::vector<int> group_start;
  for (std::size_t c = 0; c < contacts.size(); ++c) {
    if (c == 0 || contacts[c].body_a != contacts[c - 1].body_a ||
        contacts[c].body_b != contacts[c - 1].body_b) {
      group_start.push_back(static_cast<int>(c));
    }
  }
  group_start.push_back(static_cast<int>(contacts.size()));
  const std::size_t groups = group_start.size() - 1;
  // Greedy colouring: the lowest colour free at both moving bodies, as 64-bit masks per body.
  std::vector<std::vector<std::uint64_t>> used(problem.bodies.size());
  std::vector<int> colour_of(groups);
  int colours = 0;
  for (std::size_t g = 0; g < groups; ++g) {
    const SolverContact& first = contacts[group_start[g]];
    std::vector<std::uint64_t>* masks[2] = {nullptr, nullptr};
    if (moves(problem.bodies[first.body_a]))
      masks[0] = &used[first.body_a];
    if (moves(problem.bodies[first.body_b]))
      masks[1] = &used[first.body_b];
    int colour = 0;
    for (;; ++colour) {
      const std::size_t word = static_cast<std::size_t>(colour) / 64;
      const std::uint64_t bit = std::uint64_t{1} << (colour % 64);
      bool taken = false;
      for (const auto* m : masks)
        taken = taken || (m && word < m->size() && ((*m)[word] & bit));
      if (!taken)
        break;
    }
    for (auto* m : masks) {
      if (!m)
        continue;
      const std::size_t word = static_cast<std::size_t>(colour) / 64;
      if (m->size() <= word)
        m->resize(word + 1, 0);
      (*m)[word] |= std::uint64_t{1} << (colour % 64);
    }
    colour_of[g] = colour;
    colours = std::max(colours, colour + 1);
  }
  // Each colour's groups in their original order, one unit per group.
  std::vector<std::vector<std::vector<int>>> by_colour(colours);
  for (std::size_t g = 0; g < groups; ++g) {
    std::vector<int> unit;
    for (int c = group_start[g]; c < group_start[g + 1]; ++c)
      unit.push_back(c);
    by_colour[colour_of[g]].push_back(std::move(unit));
  }
  SweepPlan plan;
  plan.members = members;
  plan.kind = SweepOrder::kColoured;
  plan.colours = std::max(colours, 1);
  for (const auto& units : by_colour)
    plan.add_colour(units);
  if (colours == 0)
    plan.bounds.assign(static_cast<std::size_t>(members) + 1, 0);
  return plan;
}

}  // namespace

// The plan for `threads` threads, cut into chunks for `members` (the team, or 1 when the
// problem is too small to share: the same order either way).
SweepPlan parallel_plan(const ContactProblem& problem, int members, int threads) {
  if (std::optional<SweepPlan> slabs = slab_plan(problem, members, threads))
    return std::move(*slabs);
  return coloured_plan(problem, members);
}


}  // namespace crush::dynamics

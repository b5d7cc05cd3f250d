// Dynamics module: the order of the solver's sweeps over the contacts (nsgs.cpp), sequential
// or split into phases for a team of threads. Internal to the solver; tests reach it through
// solve_nsgs and StepReport::solver.order.
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "crush/dynamics/contact_problem.h"
#include "crush/dynamics/nsgs.h"

namespace crush::dynamics {

// The order of one sweep. Sequentially it is the contacts' own order, as one chunk. In
// parallel the contacts are split into phases ("colours"): within a phase the members sweep
// chunks that move disjoint sets of bodies, at the same time, and meet at a barrier before the
// next phase. Chunks are cut only between indivisible units (below), balanced by contact count.
// Within a phase the units are independent, so the result does not depend on how the units
// are shared among the members, only on the units, which depend on the problem and the thread
// count (the slabs) or on the problem alone (the colours). Bodies that never move (zero inverse
// mass: the plates under displacement control, the bottom, the side wall) constrain nothing.
// Two ways to make the units:
//  - Slabs (the usual case for a bed or a column). The moving bodies are cut across their
//    longest extent into two slabs per thread, each at least as wide as two of the largest
//    lever arms, so two bodies in contact lie in the same slab or in neighbouring ones, and
//    with equal numbers of contacts, so every member has the same work. A contact belongs to
//    the lower slab of its bodies and so moves bodies of slabs i and i + 1 only: the even slabs
//    are independent of each other, and so are the odd ones. Phases: even slabs, odd slabs,
//    then the few contacts whose bodies are farther apart (the plate's contacts when the cut is
//    not along z) on member 0. Three barriers a sweep.
//  - Colours, where the problem is too short for the slabs: body-pair groups (the points of one
//    manifold stay together) coloured greedily so that no two groups of a colour move the same
//    body. A bed has some fifty colours, and so fifty barriers a sweep.
struct SweepPlan {
  std::vector<int> order;      // contact indices, colour after colour
  std::vector<int> bounds;     // chunk c of member m in colour k: order[bounds[i] .. bounds[i+1])
  int colours = 1;             // with i = k * members + m
  int members = 1;
  SweepOrder kind = SweepOrder::kSequential;

  int begin(int colour, int member) const { return bounds[colour * members + member]; }
  int end(int colour, int member) const { return bounds[colour * members + member + 1]; }

  // Appends one colour made of indivisible units (lists of contacts), cut into one chunk per
  // member at unit boundaries: a member's chunk ends before the unit whose middle would take it
  // past its share of the colour's contacts.
  void add_colour(const std::vector<std::vector<int>>& units) {
    if (bounds.empty())
      bounds.push_back(0);
    const std::size_t shares = static_cast<std::size_t>(members);
    std::size_t total = 0;
    for (const auto& unit : units)
      total += unit.size();
    std::size_t member = 0, done = 0;
    for (const auto& unit : units) {
      while (member + 1 < shares && (2 * done + unit.size()) * shares > 2 * total * (member + 1)) {
        bounds.push_back(static_cast<int>(order.size()));
        ++member;
      }
      order.insert(order.end(), unit.begin(), unit.end());
      done += unit.size();
    }
    for (; member < shares; ++member)
      bounds.push_back(static_cast<int>(order.size()));
  }
};

// The contacts' own order, as one chunk.
SweepPlan sequential_plan(std::size_t contacts);

// The plan for `threads` threads, cut into chunks for `members` (the team, or 1 when the
// problem is too small to share: the same order either way): slabs, or colours where the
// moving bodies are too short for slabs.
SweepPlan parallel_plan(const ContactProblem& problem, int members, int threads);

}  // namespace crush::dynamics

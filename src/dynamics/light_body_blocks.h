// Dynamics module, internal to the solver (nsgs.cpp): the contacts of a light body solved
// together, as one block.
//
// Gauss-Seidel moves momentum through a light body between heavy ones (a fragment under the
// loading platen, a small grain under a large one) by a factor of about m / M a sweep: each
// local solve of one of its contacts mostly changes the light body's velocity, not the heavy
// one's. With m / M = 1e-3 the sweeps need thousands of passes to stop the heavy body, and a
// capped iterate is not an energy-decreasing state (docs/contact_dynamics.md, "Light bodies
// between heavy ones"). Solving every contact of the light body at once, with the exact
// coupling W_cd between them (through the light body and through each neighbour), moves that
// momentum in one go.
//
// The block problem is the contacts' Signorini-Coulomb law in Alart-Curnier's form, as for one
// contact (nsgs.h), solved by a semismooth Newton method. A light body's contacts are usually
// hyperstatic (four points on a face), so the Newton matrix is singular on the sticking ones.
// Each step is therefore the minimum-norm least-squares solution of J s = -phi (complete
// orthogonal decomposition): it changes the impulses as little as it can, and adds no
// self-equilibrated impulses to the warm start, which the grain stress would read.
#pragma once

#include <vector>

#include "crush/dynamics/contact_problem.h"

namespace crush::dynamics {

// A moving body is light when its inverse mass is at least this many times that of a moving
// body it touches, a heavy one, unless the heavy one is carried by many light ones together:
// when its light neighbours weigh at least kCarriedFraction of it, Gauss-Seidel passes that
// fraction of its momentum to them in every sweep (an e-fold in 20 sweeps), and their blocks
// cost more than they bring. That is a force-driven plate on a bed: the paper's 10 kg plate
// on 9 grains of 63 g (a fraction of 0.057) spent 85% of the unbroken bed's time in their
// blocks, and its steps ended at the same residual without them (docs/benchmarks.md, "The
// plate's blocks"). One light body under a heavy one, or a few fragments jammed under the
// plate, weigh far less and keep their blocks.
inline constexpr double kLightBodyRatio = 100.0;
inline constexpr double kCarriedFraction = 0.05;
// Larger blocks are left to the sweeps (the block's dense solve grows as its cube).
inline constexpr int kMaxBlockContacts = 24;

// The contacts of one light body and their Delassus matrix, which does not change while a step
// is solved.
struct ContactBlock {
  std::vector<int> contacts;
  Eigen::MatrixXd delassus;  // 3k x 3k, local frames, contact after contact
};

// The blocks of every light body, in body order; empty when every moving body is within
// kLightBodyRatio of its moving neighbours.
std::vector<ContactBlock> light_body_blocks(const ContactProblem& problem);

// Solves the block's contacts together for the current velocities of every other contact and
// applies the change to the bodies. Returns false, and changes nothing, where the Newton steps
// did not lower the block's residual or produced a non-finite impulse.
bool solve_block(ContactProblem& problem, const ContactBlock& block, bool frictionless);

}  // namespace crush::dynamics

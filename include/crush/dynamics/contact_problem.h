// Dynamics module: rigid convex grains between plates in a cylinder, by non-smooth contact
// dynamics (Moreau 1988/1993, Jean 1999).
//
// The contact problem of one time step. Every contact point c couples two bodies A and B
// through a local frame F_c (rows: normal n from A to B, tangents t1, t2). With the bodies'
// free velocities (external forces and gyroscopic terms only) the local relative velocity is
//   u_c = q_c + sum_d W_cd r_d,   W_cd = F_c H_c^T M^-1 H_d F_d^T,
// where r_d are the local impulses. Each contact obeys Signorini at velocity level with gap
// anticipation, r_n >= 0 _|_ u_n + b_n >= 0 with b_n = max(g*, 0) / (theta h) and g* the gap
// predicted to the start of the implicit part (g + (1 - theta) h u_n), and the exact Coulomb law
// (||r_t|| <= mu r_n, sliding opposite to u_t). A penetrated contact (g* < 0) only asks for
// u_n >= 0: penetration is never corrected by injecting velocity, which would create kinetic
// energy.
//
// The problem is assembled once per step (solver bodies, contacts with their 3x3 diagonal
// Delassus blocks W_cc and free local velocities) and then consumed by a solver (nsgs.h), so
// solvers can be compared on the same problem (after Chrono's ChSystemDescriptor).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace crush::dynamics {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// What the solver needs of a body: its position, its velocity (updated in place while solving),
// its inverse mass (a diagonal, so a plate moving along z only has (0, 0, 1/M)) and inverse world
// inertia.
struct SolverBody {
  Vec3 position = Vec3::Zero();  // centre of mass; the parallel sweep cuts the problem by it
  Vec3 velocity = Vec3::Zero();
  Vec3 angular_velocity = Vec3::Zero();
  Vec3 inverse_mass = Vec3::Zero();
  Mat3 inverse_inertia = Mat3::Zero();  // world frame
};

struct SolverContact {
  int body_a = 0;
  int body_b = 0;
  Mat3 frame = Mat3::Identity();  // rows n, t1, t2 (world)
  Vec3 lever_a = Vec3::Zero();    // contact point minus body A's centre of mass
  Vec3 lever_b = Vec3::Zero();
  Mat3 delassus = Mat3::Identity();  // W_cc, local
  double friction = 0.0;             // mu of this contact
  double gap_bias = 0.0;             // b_n = max(g*, 0) / (theta h), velocity units
  Vec3 impulse = Vec3::Zero();       // local (n, t1, t2); warm start in, solution out
};

struct ContactProblem {
  std::vector<SolverBody> bodies;
  std::vector<SolverContact> contacts;
  // The speed against which velocity errors are judged (velocity; > 0): the largest of the
  // speed gravity adds in one step, the top plate's speed and the bodies' rms speed.
  double velocity_scale = 1.0;
};

// Whether impulses change the body's velocity (false for the walls and fixed bodies).
inline bool moves(const SolverBody& body) {
  return body.inverse_mass != Vec3::Zero() || body.inverse_inertia != Mat3::Zero();
}

// Local relative velocity of contact c for the current body velocities.
Vec3 local_velocity(const ContactProblem& problem, const SolverContact& contact);

// The velocity change at lever arm `to` of a body per unit impulse at lever arm `from` (world
// frame): M^-1 - [to]x I^-1 [from]x. With to = from it is the point's compliance K below; the
// solver's light-body blocks couple two contacts of one body through it.
Mat3 lever_compliance(const SolverBody& body, const Vec3& to, const Vec3& from);

// Fills lever arms' Delassus block W_cc = F (K_a + K_b) F^T,
// K = M^-1 - [l]x I^-1 [l]x, for the bodies already in the problem.
void compute_delassus(const ContactProblem& problem, SolverContact& contact);

// Applies the change of a local impulse to the velocities of both bodies.
void apply_impulse(ContactProblem& problem, const SolverContact& contact, const Vec3& local_change);

}  // namespace crush::dynamics

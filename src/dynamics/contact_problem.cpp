#include "crush/dynamics/contact_problem.h"

namespace crush::dynamics {
namespace {

Mat3 skew(const Vec3& v) {
  Mat3 m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

}  // namespace

Mat3 lever_compliance(const SolverBody& body, const Vec3& to, const Vec3& from) {
  Mat3 k = -skew(to) * body.inverse_inertia * skew(from);
  k.diagonal() += body.inverse_mass;
  return k;
}

Vec3 local_velocity(const ContactProblem& problem, const SolverContact& contact) {
  const SolverBody& a = problem.bodies[contact.body_a];
  const SolverBody& b = problem.bodies[contact.body_b];
  const Vec3 relative = (b.velocity + b.angular_velocity.cross(contact.lever_b)) -
                        (a.velocity + a.angular_velocity.cross(contact.lever_a));
  return contact.frame * relative;
}

void compute_delassus(const ContactProblem& problem, SolverContact& contact) {
  const SolverBody& a = problem.bodies[contact.body_a];
  const SolverBody& b = problem.bodies[contact.body_b];
  const Mat3 k = lever_compliance(a, contact.lever_a, contact.lever_a) +
                 lever_compliance(b, contact.lever_b, contact.lever_b);
  contact.delassus = contact.frame * k * contact.frame.transpose();
  contact.delassus = 0.5 * (contact.delassus + contact.delassus.transpose()).eval();
}

void apply_impulse(ContactProblem& problem, const SolverContact& contact,
                   const Vec3& local_change) {
  const Vec3 world = contact.frame.transpose() * local_change;
  SolverBody& a = problem.bodies[contact.body_a];
  SolverBody& b = problem.bodies[contact.body_b];
  // A body that cannot move is not written at all: the walls take contacts from every part of
  // a parallel sweep, and writes of zero to them would still pass their cache line between
  // the cores (and race).
  if (moves(b)) {
    b.velocity += b.inverse_mass.cwiseProduct(world);
    b.angular_velocity += b.inverse_inertia * contact.lever_b.cross(world);
  }
  if (moves(a)) {
    a.velocity -= a.inverse_mass.cwiseProduct(world);
    a.angular_velocity -= a.inverse_inertia * contact.lever_a.cross(world);
  }
}

}  // namespace crush::dynamics

#include "crush/dynamics/nsgs.h"

#include <algorithm>
#include <cmath>

#include <Eigen/LU>

namespace crush::dynamics {
namespace {

// Projection onto the Coulomb cone K = {r : ||r_t|| <= mu r_n} (local coordinates).
Vec3 project_on_cone(const Vec3& r, double mu) {
  const double rn = r.x();
  const double rt = std::hypot(r.y(), r.z());
  if (rt <= mu * rn)
    return r;  // inside
  if (mu * rt <= -rn)
    return Vec3::Zero();  // inside the polar cone
  const double normal = (rn + mu * rt) / (1.0 + mu * mu);
  const double scale = mu * normal / rt;
  return {normal, r.y() * scale, r.z() * scale};
}

// Alart-Curnier function Phi(r) and a generalised Jacobian, u = q + W r.
struct AlartCurnier {
  const Mat3& W;
  const Vec3& q;
  double mu;
  double rho_n;
  double rho_t;

  Vec3 value(const Vec3& r, Mat3* jacobian) const {
    const Vec3 u = q + W * r;
    Vec3 phi;
    Mat3 J = Mat3::Zero();
    const double augmented_normal = r.x() - rho_n * u.x();
    const bool normal_active = augmented_normal > 0.0;
    Eigen::RowVector3d d_radius = Eigen::RowVector3d::Zero();  // d(mu max(a_n, 0)) / dr
    if (normal_active) {
      phi.x() = rho_n * u.x();
      J.row(0) = rho_n * W.row(0);
      d_radius = mu * (Eigen::RowVector3d(1.0, 0.0, 0.0) - rho_n * W.row(0));
    } else {
      phi.x() = r.x();
      J(0, 0) = 1.0;
    }
    const double radius = mu * std::max(augmented_normal, 0.0);
    const Eigen::Vector2d tau(r.y() - rho_t * u.y(), r.z() - rho_t * u.z());
    const double tau_norm = tau.norm();
    Eigen::Matrix<double, 2, 3> d_tau;  // d tau / dr
    d_tau.setZero();
    d_tau(0, 1) = 1.0;
    d_tau(1, 2) = 1.0;
    d_tau -= rho_t * W.bottomRows<2>();
    if (tau_norm <= radius) {  // sticking
      phi.y() = rho_t * u.y();
      phi.z() = rho_t * u.z();
      J.bottomRows<2>() = rho_t * W.bottomRows<2>();
    } else {  // sliding: phi_t = r_t - radius tau / |tau|
      const Eigen::Vector2d direction = tau / tau_norm;
      phi.y() = r.y() - radius * direction.x();
      phi.z() = r.z() - radius * direction.y();
      const Eigen::Matrix2d tangent_projector =
          (Eigen::Matrix2d::Identity() - direction * direction.transpose()) / tau_norm;
      Eigen::Matrix<double, 2, 3> dphi;
      dphi.setZero();
      dphi(0, 1) = 1.0;
      dphi(1, 2) = 1.0;
      dphi -= direction * d_radius + radius * tangent_projector * d_tau;
      J.bottomRows<2>() = dphi;
    }
    if (jacobian)
      *jacobian = J;
    return phi;
  }
};

Vec3 de_saxce_projection(const Mat3& W, const Vec3& q, double mu, Vec3 r, double rho) {
  for (int iteration = 0; iteration < 200; ++iteration) {
    const Vec3 u = q + W * r;
    const Vec3 modified(u.x() + mu * std::hypot(u.y(), u.z()), u.y(), u.z());
    const Vec3 next = project_on_cone(r - rho * modified, mu);
    if ((next - r).norm() <= 1e-14 * (next.norm() + 1e-300))
      return next;
    r = next;
  }
  return r;
}

Vec3 solve_normal_only(const Mat3& W, const Vec3& q) {
  return {std::max(0.0, -q.x() / W(0, 0)), 0.0, 0.0};
}

}  // namespace

double natural_map_residual(const Mat3& W, const Vec3& u, double mu, const Vec3& r) {
  const double rho = 1.0 / W(0, 0);
  const Vec3 modified(u.x() + mu * std::hypot(u.y(), u.z()), u.y(), u.z());
  return (r - project_on_cone(r - rho * modified, mu)).norm();
}

Vec3 solve_coulomb_contact(const Mat3& W, const Vec3& q, double mu, const Vec3& start,
                           bool* used_fallback) {
  if (used_fallback)
    *used_fallback = false;
  if (q.x() >= 0.0)
    return Vec3::Zero();  // separating: r = 0 satisfies both laws
  const Vec3 stick = -W.inverse() * q;
  if (stick.x() > 0.0 && std::hypot(stick.y(), stick.z()) <= mu * stick.x())
    return stick;

  const AlartCurnier equations{W, q, mu, 1.0 / W(0, 0), 2.0 / (W(1, 1) + W(2, 2))};
  // Start from the warm start if it is in the cone, else from the normal-only solution.
  Vec3 r = start;
  if (!(r.x() > 0.0) || std::hypot(r.y(), r.z()) > mu * r.x() * (1.0 + 1e-12)) {
    r = solve_normal_only(W, q);
  }
  const double scale = equations.rho_n * q.norm() + 1e-300;
  Mat3 J;
  Vec3 phi = equations.value(r, &J);
  double merit = phi.squaredNorm();
  for (int iteration = 0; iteration < 30; ++iteration) {
    if (std::sqrt(merit) <= 1e-12 * scale)
      return r;
    const Eigen::PartialPivLU<Mat3> lu(J);
    const Vec3 step = lu.solve(-phi);
    if (!step.allFinite())
      break;
    double length = 1.0;
    bool accepted = false;
    for (int halving = 0; halving < 20; ++halving, length *= 0.5) {
      const Vec3 trial = r + length * step;
      Mat3 trial_jacobian;
      const Vec3 trial_phi = equations.value(trial, &trial_jacobian);
      const double trial_merit = trial_phi.squaredNorm();
      if (trial_merit <= (1.0 - 1e-4 * length) * merit) {
        r = trial;
        phi = trial_phi;
        J = trial_jacobian;
        merit = trial_merit;
        accepted = true;
        break;
      }
    }
    if (!accepted)
      break;
  }
  if (std::sqrt(merit) <= 1e-9 * scale)
    return r;
  if (used_fallback)
    *used_fallback = true;
  return de_saxce_projection(W, q, mu, project_on_cone(r, mu), equations.rho_n);
}

SolverStats solve_nsgs(ContactProblem& problem, const SolverSettings& settings, bool frictionless) {
  SolverStats stats;
  auto& contacts = problem.contacts;
  if (contacts.empty()) {
    stats.converged = true;
    return stats;
  }
  std::vector<Vec3> previous(contacts.size());
  for (int sweep = 1; sweep <= settings.max_sweeps; ++sweep) {
    const bool check = sweep % settings.check_interval == 0 || sweep == settings.max_sweeps;
    if (check) {
      for (std::size_t c = 0; c < contacts.size(); ++c)
        previous[c] = contacts[c].impulse;
    }
    for (std::size_t c = 0; c < contacts.size(); ++c) {
      SolverContact& contact = contacts[c];
      Vec3 q = local_velocity(problem, contact) - contact.delassus * contact.impulse;
      q.x() += contact.gap_bias;
      if (!q.allFinite()) {  // max(0, NaN) would silently read as "no impulse"
        stats.failed_contact = static_cast<int>(c);
        stats.sweeps = sweep;
        return stats;
      }
      Vec3 next;
      if (frictionless || contact.friction == 0.0) {
        next = solve_normal_only(contact.delassus, q);
      } else {
        bool fallback = false;
        next = solve_coulomb_contact(contact.delassus, q, contact.friction, contact.impulse,
                                     &fallback);
        ++stats.cone_solves;
        if (fallback)
          ++stats.newton_fallbacks;
      }
      if (!next.allFinite()) {
        stats.failed_contact = static_cast<int>(c);
        stats.sweeps = sweep;
        return stats;
      }
      apply_impulse(problem, contact, next - contact.impulse);
      contact.impulse = next;
    }
    stats.contact_updates += static_cast<std::int64_t>(contacts.size());
    stats.sweeps = sweep;
    if (check) {
      double change = 0.0;
      double magnitude = 0.0;
      for (std::size_t c = 0; c < contacts.size(); ++c) {
        change += (contacts[c].impulse - previous[c]).squaredNorm();
        magnitude += contacts[c].impulse.squaredNorm();
      }
      stats.change = magnitude > 0.0 ? std::sqrt(change / magnitude) : 0.0;
      if (stats.change <= settings.tolerance) {
        stats.converged = true;
        break;
      }
    }
  }
  double residual = 0.0;
  double magnitude = 0.0;
  for (const SolverContact& contact : contacts) {
    Vec3 u = local_velocity(problem, contact);
    u.x() += contact.gap_bias;
    const double mu = frictionless ? 0.0 : contact.friction;
    residual += std::pow(natural_map_residual(contact.delassus, u, mu, contact.impulse), 2);
    magnitude += contact.impulse.squaredNorm();
  }
  stats.residual = magnitude > 0.0 ? std::sqrt(residual / magnitude) : std::sqrt(residual);
  return stats;
}

}  // namespace crush::dynamics

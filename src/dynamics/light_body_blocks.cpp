#include "light_body_blocks.h"

#include "crush/dynamics/nsgs.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include <Eigen/Dense>

namespace crush::dynamics {
namespace {

using Matrix = Eigen::MatrixXd;
using Vector = Eigen::VectorXd;

double inverse_mass_of(const SolverBody& body) { return body.inverse_mass.maxCoeff(); }

// The block's Delassus matrix: W_cd = sum over the bodies X that c and d share of
// s_cX s_dX F_c K_X(l_cX, l_dX) F_d^T, with s = +1 for body B, -1 for body A.
Matrix block_delassus(const ContactProblem& problem, const std::vector<int>& block) {
  const int k = static_cast<int>(block.size());
  Matrix W = Matrix::Zero(3 * k, 3 * k);
  for (int i = 0; i < k; ++i) {
    const SolverContact& c = problem.contacts[block[i]];
    for (int j = 0; j < k; ++j) {
      const SolverContact& d = problem.contacts[block[j]];
      Mat3 sum = Mat3::Zero();
      const int c_bodies[2] = {c.body_a, c.body_b};
      const Vec3* c_levers[2] = {&c.lever_a, &c.lever_b};
      const int d_bodies[2] = {d.body_a, d.body_b};
      const Vec3* d_levers[2] = {&d.lever_a, &d.lever_b};
      for (int x = 0; x < 2; ++x) {
        for (int y = 0; y < 2; ++y) {
          if (c_bodies[x] != d_bodies[y])
            continue;
          const SolverBody& body = problem.bodies[c_bodies[x]];
          if (!moves(body))
            continue;
          const double sign = (x == y) ? 1.0 : -1.0;  // s_cX s_dX
          sum += sign * lever_compliance(body, *c_levers[x], *d_levers[y]);
        }
      }
      W.block<3, 3>(3 * i, 3 * j) = c.frame * sum * d.frame.transpose();
    }
  }
  return 0.5 * (W + W.transpose());
}

// Alart-Curnier's function of the whole block and a generalised Jacobian (the one-contact
// form of nsgs.cpp with the contact's row of W replaced by the block's rows).
struct BlockEquations {
  const Matrix& W;
  const Vector& q;
  std::vector<double> mu, rho_n, rho_t;

  // phi(r), and with J its generalised Jacobian (a line search's trials need phi only).
  Vector value(const Vector& r, Matrix* J = nullptr) const {
    const Eigen::Index size = r.size();
    const Vector u = q + W * r;
    Vector phi(size);
    if (J)
      J->setZero(size, size);
    Eigen::RowVectorXd d_radius;
    for (Eigen::Index i = 0; i < size; i += 3) {
      const std::size_t c = static_cast<std::size_t>(i / 3);
      const double augmented_normal = r(i) - rho_n[c] * u(i);
      const bool pressed = augmented_normal > 0.0;
      if (pressed) {
        phi(i) = rho_n[c] * u(i);
        if (J)
          J->row(i) = rho_n[c] * W.row(i);
      } else {
        phi(i) = r(i);
        if (J)
          (*J)(i, i) = 1.0;
      }
      const double radius = mu[c] * std::max(augmented_normal, 0.0);
      const Eigen::Vector2d tau(r(i + 1) - rho_t[c] * u(i + 1), r(i + 2) - rho_t[c] * u(i + 2));
      const double tau_norm = tau.norm();
      if (mu[c] == 0.0) {  // frictionless: r_t = 0
        phi(i + 1) = r(i + 1);
        phi(i + 2) = r(i + 2);
        if (J) {
          (*J)(i + 1, i + 1) = 1.0;
          (*J)(i + 2, i + 2) = 1.0;
        }
      } else if (tau_norm <= radius) {  // sticking
        phi(i + 1) = rho_t[c] * u(i + 1);
        phi(i + 2) = rho_t[c] * u(i + 2);
        if (J)
          J->middleRows(i + 1, 2) = rho_t[c] * W.middleRows(i + 1, 2);
      } else {  // sliding: phi_t = r_t - radius tau / |tau|
        const Eigen::Vector2d direction = tau / tau_norm;
        phi(i + 1) = r(i + 1) - radius * direction.x();
        phi(i + 2) = r(i + 2) - radius * direction.y();
        if (!J)
          continue;
        if (pressed) {
          d_radius = -mu[c] * rho_n[c] * W.row(i);
          d_radius(i) += mu[c];
        } else {
          d_radius.setZero(size);
        }
        // rows = -direction d_radius - radius P d_tau, d_tau = e_t - rho_t W_t, P the tangent
        // projector over |tau|.
        const Eigen::Matrix2d projector =
            (Eigen::Matrix2d::Identity() - direction * direction.transpose()) / tau_norm;
        auto rows = J->middleRows(i + 1, 2);
        rows.noalias() = -direction * d_radius;
        rows.noalias() += (radius * rho_t[c]) * projector * W.middleRows(i + 1, 2);
        rows.block<2, 2>(0, i + 1) += Eigen::Matrix2d::Identity() - radius * projector;
      }
    }
    return phi;
  }
  double merit(const Vector& r) const { return value(r).squaredNorm(); }
};

// Semismooth Newton on the block's equations from r, each step the minimum-norm least-squares
// solution of J s = -phi, with an Armijo search on ||phi||^2; stops below `tolerance` or where
// no step lowers the merit. r is left at the last accepted iterate.
void newton(const BlockEquations& equations, Vector& r, double tolerance) {
  Matrix J;
  Vector phi = equations.value(r, &J);
  double merit = phi.squaredNorm();
  for (int iteration = 0; iteration < 30 && std::sqrt(merit) > tolerance; ++iteration) {
    const Vector step = J.completeOrthogonalDecomposition().solve(-phi);
    if (!step.allFinite())
      return;
    bool accepted = false;
    double length = 1.0;
    for (int halving = 0; halving < 20; ++halving, length *= 0.5) {
      const Vector trial = r + length * step;
      const double trial_merit = equations.merit(trial);
      if (trial_merit <= (1.0 - 1e-4 * length) * merit) {
        r = trial;
        phi = equations.value(r, &J);
        merit = trial_merit;
        accepted = true;
        break;
      }
    }
    if (!accepted)
      return;
  }
}

}  // namespace

std::vector<ContactBlock> light_body_blocks(const ContactProblem& problem) {
  const std::size_t bodies = problem.bodies.size();
  // Each touching pair of moving bodies once, as (light, heavy) where one is kLightBodyRatio
  // lighter (a pair has up to four contact points).
  std::vector<std::pair<int, int>> light_heavy;
  for (const SolverContact& contact : problem.contacts) {
    const SolverBody& a = problem.bodies[contact.body_a];
    const SolverBody& b = problem.bodies[contact.body_b];
    if (!moves(a) || !moves(b))
      continue;
    const double ia = inverse_mass_of(a), ib = inverse_mass_of(b);
    if (ia >= kLightBodyRatio * ib)
      light_heavy.emplace_back(contact.body_a, contact.body_b);
    if (ib >= kLightBodyRatio * ia)
      light_heavy.emplace_back(contact.body_b, contact.body_a);
  }
  if (light_heavy.empty())
    return {};  // the usual case: nothing more to allocate on every step
  std::sort(light_heavy.begin(), light_heavy.end());
  light_heavy.erase(std::unique(light_heavy.begin(), light_heavy.end()), light_heavy.end());
  // The mass of each heavy body's light neighbours, over its own.
  std::vector<double> carried(bodies, 0.0);
  for (const auto& [l, h] : light_heavy)
    carried[h] += inverse_mass_of(problem.bodies[h]) / inverse_mass_of(problem.bodies[l]);
  std::vector<char> light(bodies, 0);
  for (const auto& [l, h] : light_heavy) {
    if (carried[h] < kCarriedFraction)
      light[l] = 1;
  }
  if (std::find(light.begin(), light.end(), 1) == light.end())
    return {};  // every heavy body is carried by its light ones together
  std::vector<std::vector<int>> by_body(bodies);
  for (std::size_t c = 0; c < problem.contacts.size(); ++c) {
    const SolverContact& contact = problem.contacts[c];
    if (light[contact.body_a])
      by_body[contact.body_a].push_back(static_cast<int>(c));
    if (light[contact.body_b] && contact.body_b != contact.body_a)
      by_body[contact.body_b].push_back(static_cast<int>(c));
  }
  std::vector<ContactBlock> blocks;
  for (auto& contacts : by_body) {
    if (contacts.size() < 2 || contacts.size() > static_cast<std::size_t>(kMaxBlockContacts))
      continue;
    Matrix W = block_delassus(problem, contacts);
    blocks.push_back({std::move(contacts), std::move(W)});
  }
  return blocks;
}

bool solve_block(ContactProblem& problem, const ContactBlock& contact_block, bool frictionless) {
  const std::vector<int>& block = contact_block.contacts;
  const int k = static_cast<int>(block.size());
  const Matrix& W = contact_block.delassus;
  Vector start(3 * k), q(3 * k);
  BlockEquations equations{W, q, {}, {}, {}};
  for (int i = 0; i < k; ++i) {
    const SolverContact& contact = problem.contacts[block[i]];
    start.segment<3>(3 * i) = contact.impulse;
    Vec3 u = local_velocity(problem, contact);
    u.x() += contact.gap_bias;
    q.segment<3>(3 * i) = u;
    equations.mu.push_back(frictionless ? 0.0 : contact.friction);
    equations.rho_n.push_back(1.0 / W(3 * i, 3 * i));
    equations.rho_t.push_back(2.0 / (W(3 * i + 1, 3 * i + 1) + W(3 * i + 2, 3 * i + 2)));
  }
  q -= W * start;  // the velocities without the block's own impulses
  if (!q.allFinite())
    return false;

  double scale = 1e-300;  // of the block's residual: rho_n |q| over its contacts
  for (int i = 0; i < k; ++i)
    scale += equations.rho_n[static_cast<std::size_t>(i)] * q.segment<3>(3 * i).norm();
  const double tolerance = 1e-12 * scale;
  Vector r = start;
  const double first_merit = equations.merit(r);
  double merit = first_merit;
  // Semismooth Newton can stall at a local minimum of ||phi|| that is not a solution (a
  // five-contact block of MassRatio stopped at 0.146 from 0.164, on a scale of 45.7, and the
  // sweeps and the block then undid each other every sweep). The equations' zeros do not
  // depend on rho, their merit landscape does: a stalled start is tried again with rho scaled.
  for (const double factor : {1.0, 0.1, 10.0}) {
    if (std::sqrt(merit) <= tolerance)
      break;
    BlockEquations scaled = equations;
    for (std::size_t c = 0; c < scaled.mu.size(); ++c) {
      scaled.rho_n[c] *= factor;
      scaled.rho_t[c] *= factor;
    }
    Vector trial = r;
    newton(scaled, trial, tolerance * std::max(1.0, factor));
    const double trial_merit = equations.merit(trial);
    if (trial.allFinite() && trial_merit < merit) {
      r = trial;
      merit = trial_merit;
    }
  }
  if (!(merit < first_merit) || !r.allFinite())
    return false;
  for (int i = 0; i < k; ++i) {
    SolverContact& contact = problem.contacts[block[i]];
    // Newton may end a hair outside the cone.
    const Vec3 next = project_on_cone(r.segment<3>(3 * i), equations.mu[static_cast<std::size_t>(i)]);
    apply_impulse(problem, contact, next - contact.impulse);
    contact.impulse = next;
  }
  return true;
}

}  // namespace crush::dynamics

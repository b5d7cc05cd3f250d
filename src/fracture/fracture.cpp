#include "crush/fracture/fracture.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

#include "crush/common/archive.h"
#include "crush/geometry/plane_split.h"

namespace crush::fracture {
namespace {

// Largest component positive: a deterministic sign for eigenvectors.
Vec3 canonical_sign(const Vec3& v) {
  Eigen::Index largest = 0;
  v.cwiseAbs().maxCoeff(&largest);
  return v[largest] < 0.0 ? Vec3(-v) : v;
}

}  // namespace

Status validate(const FractureSettings& s) {
  auto positive = [](double x) { return std::isfinite(x) && x > 0.0; };
  if (!positive(s.compressive_strength)) {
    return Error::invalid_argument("compressive_strength: must be finite and > 0");
  }
  if (!positive(s.tensile_strength)) {
    return Error::invalid_argument("tensile_strength: must be finite and > 0");
  }
  if (!(s.shear_strength >= 0.0) || !std::isfinite(s.shear_strength)) {
    return Error::invalid_argument("shear_strength: must be finite and >= 0 (0: sigma_T)");
  }
  if (!(s.failure_probability > 0.0 && s.failure_probability < 1.0)) {
    return Error::invalid_argument("failure_probability: must be in (0, 1)");
  }
  if (!positive(s.reference_diameter)) {
    return Error::invalid_argument("reference_diameter: must be finite and > 0");
  }
  if (!positive(s.weibull_modulus)) {
    return Error::invalid_argument("weibull_modulus: must be finite and > 0");
  }
  if (!(s.beta >= 0.0) || !std::isfinite(s.beta)) {
    return Error::invalid_argument("beta: must be finite and >= 0");
  }
  if (s.generation_limit < 0)
    return Error::invalid_argument("generation_limit: must be >= 0");
  if (!(s.min_diameter >= 0.0) || !std::isfinite(s.min_diameter)) {
    return Error::invalid_argument("min_diameter: must be finite and >= 0");
  }
  if (s.branch_vector != BranchVector::kCentreToCentre &&
      s.branch_vector != BranchVector::kCentroidToContact) {
    return Error::invalid_argument(
        "branch_vector: must be centre-to-centre or centroid-to-contact");
  }
  return Status::Ok();
}

double weibull_strength(double s0, double diameter, double reference_diameter, double modulus,
                        double failure_probability) {
  const double size_ratio = reference_diameter / diameter;
  return s0 * std::pow(-size_ratio * size_ratio * size_ratio * std::log1p(-failure_probability),
                       1.0 / modulus);
}

Strengths strengths(const FractureSettings& s, double diameter, double failure_probability) {
  auto scaled = [&](double s0) {
    return weibull_strength(s0, diameter, s.reference_diameter, s.weibull_modulus,
                            failure_probability);
  };
  const double shear = s.shear_strength > 0.0 ? s.shear_strength : s.tensile_strength;
  return {scaled(s.compressive_strength), scaled(s.tensile_strength), scaled(shear)};
}

PrincipalStresses principal_stresses(const Mat3& stress) {
  const Mat3 symmetric = 0.5 * (stress + stress.transpose());
  const Eigen::SelfAdjointEigenSolver<Mat3> solver(symmetric);  // ascending eigenvalues
  PrincipalStresses result;
  for (int k = 0; k < 3; ++k) {
    result.values[k] = solver.eigenvalues()[2 - k];
    result.axes.col(k) = canonical_sign(solver.eigenvectors().col(2 - k));
  }
  return result;
}

const char* to_string(FailureMode mode) {
  switch (mode) {
    case FailureMode::kNone:
      return "none";
    case FailureMode::kCompression:
      return "compression";
    case FailureMode::kTension:
      return "tension";
    case FailureMode::kShear:
      return "shear";
  }
  return "unknown";
}

FailureMode failure_mode(const Vec3& s, const Strengths& strength) {
  const double s1 = s[0];
  const double s3 = s[2];
  if (s1 < 0.0 && s3 < -strength.compressive)
    return FailureMode::kCompression;
  if (s3 > 0.0 && s1 > strength.tensile)
    return FailureMode::kTension;
  const double slope = strength.tensile / strength.compressive;
  if (std::abs(s1 - slope * s3) > strength.shear)
    return FailureMode::kShear;
  return FailureMode::kNone;
}

double failure_ratio(const Vec3& s, const Strengths& strength) {
  const double s1 = s[0];
  const double s3 = s[2];
  const double slope = strength.tensile / strength.compressive;
  double ratio = std::abs(s1 - slope * s3) / strength.shear;
  if (s1 < 0.0)
    ratio = std::max(ratio, -s3 / strength.compressive);
  if (s3 > 0.0)
    ratio = std::max(ratio, s1 / strength.tensile);
  return ratio;
}

Vec3 split_normal(const Vec3& n1, const Vec3& n3, const Vec3& least_inertia_axis, double lambda,
                  double beta) {
  const Vec3 n_sigma = 0.5 * (n1 + n3);
  Vec3 n_inertia = least_inertia_axis.normalized();
  if (n_sigma.dot(n_inertia) < 0.0)
    n_inertia = -n_inertia;
  const double weight = std::pow(lambda, beta);
  const Vec3 blend = weight * n_sigma + (1.0 - weight) * n_inertia;
  if (!(blend.norm() > 1e-9))
    return n_inertia;
  return blend.normalized();
}

const char* to_string(BranchVector convention) {
  switch (convention) {
    case BranchVector::kCentreToCentre:
      return "centre-to-centre";
    case BranchVector::kCentroidToContact:
      return "centroid-to-contact";
  }
  return "unknown";
}

std::vector<Mat3> grain_stresses(const dynamics::World& world, BranchVector convention) {
  const auto& bodies = world.bodies();
  std::vector<Mat3> stress(bodies.size(), Mat3::Zero());
  const double inverse_step = 1.0 / world.settings().time_step;
  const bool centre_to_centre = convention == BranchVector::kCentreToCentre;
  for (const dynamics::ContactRecord& c : world.contacts()) {
    const Vec3 force = c.impulse * inverse_step;  // on B; -force on A
    const Vec3& centre_b = bodies[c.body_b].position;
    if (c.body_a < 0) {  // a wall: its side of the branch is B's mirror image
      const Vec3 to_contact = c.point - centre_b;
      const Vec3 lever =
          centre_to_centre ? Vec3(2.0 * c.normal.dot(to_contact) * c.normal) : to_contact;
      stress[c.body_b] += lever * force.transpose();
      continue;
    }
    const Vec3& centre_a = bodies[c.body_a].position;
    if (centre_to_centre) {  // l_B = x_A - x_B with force F; l_A = x_B - x_A with -F
      const Mat3 moment = (centre_a - centre_b) * force.transpose();
      stress[c.body_b] += moment;
      stress[c.body_a] += moment;
    } else {
      stress[c.body_b] += (c.point - centre_b) * force.transpose();
      stress[c.body_a] -= (c.point - centre_a) * force.transpose();
    }
  }
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    stress[i] = 0.5 * (stress[i] + stress[i].transpose()) / bodies[i].shape->volume;
  }
  return stress;
}

const char* to_string(DeathReason reason) {
  switch (reason) {
    case DeathReason::kAlive:
      return "alive";
    case DeathReason::kSplit:
      return "split";
    case DeathReason::kGenerationLimit:
      return "generation limit";
    case DeathReason::kSizeCutoff:
      return "size cut-off";
  }
  return "unknown";
}

Fracture::Fracture(FractureSettings settings, const dynamics::World& world)
    : settings_(std::move(settings)), rng_(settings_.seed) {
  assert(validate(settings_).ok());
  for (const dynamics::Body& body : world.bodies())
    register_grain(body, 0, 0, LoadState{});
}

void Fracture::register_grain(const dynamics::Body& body, std::uint64_t parent, int generation,
                              const LoadState& load) {
  FragmentRecord record;
  record.id = body.id;
  record.parent = parent;
  record.generation = generation;
  record.birth = load;
  record.volume = body.shape->volume;
  record.diameter = body.shape->diameter;
  record.failure_probability = settings_.draw_failure_probability ? rng_.uniform(1e-12, 1.0 - 1e-12)
                                                                  : settings_.failure_probability;
  record_index_[body.id] = records_.size();
  records_.push_back(record);
}

const FragmentRecord& Fracture::record_of(std::uint64_t body_id) const {
  return records_[record_index_.at(body_id)];
}

PassSummary Fracture::apply(dynamics::World& world, const LoadState& load) {
  PassSummary summary;
  const std::vector<Mat3> stress = grain_stresses(world, settings_.branch_vector);
  struct Candidate {
    int index;
    FailureMode mode;
    PrincipalStresses principal;
    Strengths strength;
  };
  std::vector<Candidate> failing;
  for (int i = 0; i < static_cast<int>(world.bodies().size()); ++i) {
    const dynamics::Body& body = world.bodies()[i];
    if (body.kind != dynamics::BodyKind::kDynamic)
      continue;
    const PrincipalStresses principal = principal_stresses(stress[i]);
    const Strengths strength =
        strengths(settings_, body.shape->diameter, record_of(body.id).failure_probability);
    const FailureMode mode = failure_mode(principal.values, strength);
    if (mode != FailureMode::kNone)
      failing.push_back({i, mode, principal, strength});
  }

  struct Leaving {
    int index;
    DeathReason reason;
  };
  std::vector<Leaving> leaving;
  for (const Candidate& candidate : failing) {
    const dynamics::Body parent = world.bodies()[candidate.index];
    const dynamics::GrainShape& shape = *parent.shape;
    // Principal extents in the body (principal) frame: lambda = shortest / longest.
    Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
    for (const Vec3& v : shape.polyhedron.vertices()) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
    const Vec3 extents = hi - lo;
    const double lambda = extents.minCoeff() / extents.maxCoeff();
    const Vec3 least_inertia_axis = parent.orientation * Vec3::UnitX();
    const Vec3 normal =
        split_normal(candidate.principal.axes.col(0), candidate.principal.axes.col(2),
                     least_inertia_axis, lambda, settings_.beta);
    const geometry::ConvexPolyhedron world_shape = shape.polyhedron.transformed(parent.pose());
    Result<geometry::SplitResult> parts =
        geometry::split(world_shape, geometry::Plane::through(parent.position, normal));
    if (!parts) {
      ++refusals_[parts.error().message];
      ++summary.refused;
      continue;
    }
    const double density = parent.mass / shape.volume;
    const int generation = record_of(parent.id).generation + 1;
    int child_index[2] = {candidate.index, -1};
    const geometry::ConvexPolyhedron* halves[2] = {&parts->behind, &parts->front};
    for (int k = 0; k < 2; ++k) {
      Result<dynamics::Body> child = dynamics::make_grain(*halves[k], density);
      assert(child.ok());
      child->kind = parent.kind;
      child->velocity =
          parent.velocity + parent.angular_velocity.cross(child->position - parent.position);
      child->angular_velocity = parent.angular_velocity;
      child->applied_force = Vec3::Zero();
      if (k == 0) {
        world.replace_body(candidate.index, std::move(child).value());
      } else {
        child_index[1] = world.add_body(std::move(child).value());
      }
      const dynamics::Body& placed = world.bodies()[child_index[k]];
      register_grain(placed, parent.id, generation, load);
      if (generation > settings_.generation_limit) {
        leaving.push_back({child_index[k], DeathReason::kGenerationLimit});
      } else if (placed.shape->diameter < settings_.min_diameter) {
        leaving.push_back({child_index[k], DeathReason::kSizeCutoff});
      }
    }
    FragmentRecord& parent_record = records_[record_index_.at(parent.id)];
    parent_record.death = DeathReason::kSplit;
    parent_record.death_step = load.step;
    fracture_area_ += parts->cut_area;
    events_.push_back({load.step, parent.id, candidate.mode, candidate.principal.values,
                       shape.diameter, candidate.strength, normal, parts->cut_area});
    ++summary.splits;
  }

  std::sort(leaving.begin(), leaving.end(),
            [](const Leaving& a, const Leaving& b) { return a.index > b.index; });
  for (const Leaving& gone : leaving) {
    FragmentRecord& record = records_[record_index_.at(world.bodies()[gone.index].id)];
    record.death = gone.reason;
    record.death_step = load.step;
    world.remove_body(gone.index);
    ++summary.removed;
  }
  return summary;
}

}  // namespace crush::fracture

namespace crush::fracture {

template <typename Archive, typename Self>
void Fracture::checkpoint_fields(Archive& ar, Self& fracture) {
  std::array<std::uint64_t, 4> rng_state = fracture.rng_.state();
  ar(rng_state);
  ar(fracture.fracture_area_);
  ar(fracture.records_);
  ar(fracture.events_);
  ar(fracture.refusals_);
  if constexpr (Archive::kLoading) {
    fracture.rng_.set_state(rng_state);
    fracture.record_index_.clear();
    for (std::size_t i = 0; i < fracture.records_.size(); ++i)
      fracture.record_index_[fracture.records_[i].id] = i;
  }
}

void Fracture::save(ByteWriter& out) const {
  Saver ar(out);
  checkpoint_fields(ar, *this);
}

Status Fracture::restore(ByteReader& in) {
  return restore_in_place(in, 0, "fracture state ",
                          [&](auto& ar) { checkpoint_fields(ar, *this); });
}

}  // namespace crush::fracture

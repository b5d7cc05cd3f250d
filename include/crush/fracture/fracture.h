// Fracture module: Mohr-Coulomb-Weibull breakage of grains by splitting through the centroid
// (the paper's sec. 2.2, after Gladkyy & Kuna 2017 and Bai & Wierzbicki 2009).
//
// After each solved step (dynamics never includes fracture):
//  1. grain stress   sigma = (1/V) sum_c l_c (x) F_c, F_c = impulse / h, wall contacts
//                    included, l_c the branch vector (BranchVector: by default the paper's
//                    centre-to-centre reading, a wall's side being the mirror image of the
//                    grain's centroid); symmetrised; principal stresses s1 >= s2 >= s3
//                    (tension positive) with axes n1, n2, n3;
//  2. strength       s*(d) = s0 (-(d0/d)^3 ln(1 - Pf))^(1/m) for s0 = sigma_C, sigma_T, sigma_S;
//  3. criterion      compression (s1 < 0 and s3 < -sigma_C*), tension (s3 > 0 and
//                    s1 > sigma_T*), shear (|s1 - (sigma_T / sigma_C) s3| > sigma_S*);
//  4. split plane    through the centroid with normal n_p = lambda^beta n_sigma +
//                    (1 - lambda^beta) n_I, n_sigma = (n1 + n3) / 2, n_I the axis of least
//                    inertia, lambda = shortest / longest principal extent;
//  5. split          two children (geometry kernel), mass properties recomputed, the parent's
//                    rigid velocity field (v + w x r, w), generation + 1, cut area added to the
//                    fracture area A; children past the generation limit or below the size
//                    cut-off leave the simulation but stay in the fragment record.
// Splits are applied between steps, one per grain per pass. A split whose child would be
// degenerate is refused and counted with its reason; the grain stays whole.
//
// Invariants: a split conserves volume and mass (to round-off) and linear momentum; A is the
// sum of the cut areas; every grain that ever existed has one FragmentRecord.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

#include "crush/common/byte_stream.h"
#include "crush/common/random.h"
#include "crush/common/result.h"
#include "crush/dynamics/world.h"

namespace crush::fracture {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// The lever l_c of contact c in the grain stress sigma = (1/V) sum_c l_c (x) F_c.
//
// The paper's Eq. (2) calls l "the branch vector of the two particles forming the contact". For
// two equal spheres the centre-to-centre vector is twice the centroid-to-contact one, so the
// centre-to-centre reading measures twice Love-Weber's mean stress and a grain breaks at half
// the load. Only that reading gives both of the paper's single-grain lines, sigma^c = 98/d MPa
// and F^c = 2.0 d kN (docs/validation.md, "Critical strength against size"); it is the default.
enum class BranchVector {
  // l = x_other - x: to the centroid of the other body; for a wall contact to the mirror image
  // of the grain's centroid x across the wall's tangent plane at the contact point x_c,
  // l = 2 n n^T (x_c - x) with n the contact normal.
  kCentreToCentre,
  // l = x_c - x: Love-Weber's mean stress of the grain (static equilibrium inside it).
  kCentroidToContact,
};
inline constexpr BranchVector kDefaultBranchVector = BranchVector::kCentreToCentre;
const char* to_string(BranchVector convention);

// Material and fracture settings. Stresses and lengths in the caller's consistent units.
struct FractureSettings {
  double compressive_strength = 32653.0;  // sigma_C (paper: 20 MPa = 32 653 rho_c a_c l_c), > 0
  double tensile_strength = 16327.0;      // sigma_T (paper: 10 MPa), > 0
  double shear_strength = 0.0;            // sigma_S; 0 means "same as sigma_T", >= 0
  double failure_probability = 0.6;       // Pf, in (0, 1) (paper: 0.6)
  bool draw_failure_probability = false;  // draw Pf uniformly in (0, 1) per grain instead
  double reference_diameter = 2.0;        // d0 (paper: 0.05 m = 2 l_c), > 0
  double weibull_modulus = 3.0;           // m (paper: 3), > 0
  double beta = 1.0;                      // exponent of lambda in the split plane, >= 0
  int generation_limit = 1000;            // children beyond it leave (paper bed: 10), >= 0
  double min_diameter = 0.0;              // children smaller leave (length), >= 0
  std::uint64_t seed = 0;                 // for drawn Pf
  BranchVector branch_vector = kDefaultBranchVector;  // l_c in the grain stress
};

Status validate(const FractureSettings& settings);

struct Strengths {
  double compressive = 0.0;
  double tensile = 0.0;
  double shear = 0.0;
};

// s0 (-(d0 / d)^3 ln(1 - Pf))^(1/m).
double weibull_strength(double s0, double diameter, double reference_diameter, double modulus,
                        double failure_probability);
Strengths strengths(const FractureSettings& settings, double diameter, double failure_probability);

struct PrincipalStresses {
  Vec3 values = Vec3::Zero();    // s1 >= s2 >= s3, tension positive
  Mat3 axes = Mat3::Identity();  // columns n1, n2, n3
};

PrincipalStresses principal_stresses(const Mat3& stress);

enum class FailureMode { kNone, kCompression, kTension, kShear };
const char* to_string(FailureMode mode);

// The first branch that fires, in the order compression, tension, shear.
FailureMode failure_mode(const Vec3& principal_values, const Strengths& strengths);

// How far the stress is along the criterion: the largest effective stress over its strength
// among the branches that apply (compression if s1 < 0, tension if s3 > 0, shear always).
// failure_mode() fires exactly when it exceeds 1. Every strength scales with the same Weibull
// factor, so a grain at ratio r breaks once its strengths are r times smaller: with Pf drawn
// uniformly, with probability 1 - exp(-(d/d0)^3 (r s*/s0)^m) = 1 - (1 - Pf)^(r^m) for the
// ratio r measured at strengths s* of probability Pf.
double failure_ratio(const Vec3& principal_values, const Strengths& strengths);

// n_p = lambda^beta n_sigma + (1 - lambda^beta) n_I with n_sigma = (n1 + n3) / 2; the sign of
// n_I is aligned with n_sigma before blending; falls back to n_I if the blend vanishes.
Vec3 split_normal(const Vec3& n1, const Vec3& n3, const Vec3& least_inertia_axis, double lambda,
                  double beta);

// Mean stress of every grain from the last step's contacts of `world` (index as bodies()).
std::vector<Mat3> grain_stresses(const dynamics::World& world,
                                 BranchVector convention = kDefaultBranchVector);

enum class DeathReason { kAlive, kSplit, kGenerationLimit, kSizeCutoff };
const char* to_string(DeathReason reason);

// Where the loading was when something happened (supplied by the run loop).
struct LoadState {
  std::int64_t step = 0;
  double plate_displacement = 0.0;  // u_z (length)
  double plate_load = 0.0;          // the run's load (Simulation::load(): the applied F(t)
                                    // under force control, the plate's contact force under
                                    // displacement control)
};

struct FragmentRecord {
  std::uint64_t id = 0;      // body id in the world
  std::uint64_t parent = 0;  // 0 for an initial grain
  int generation = 0;
  LoadState birth;
  double volume = 0.0;
  double diameter = 0.0;
  double failure_probability = 0.0;
  std::int64_t death_step = -1;
  DeathReason death = DeathReason::kAlive;
};

struct FractureEvent {
  std::int64_t step = 0;
  std::uint64_t grain = 0;
  FailureMode mode = FailureMode::kNone;
  Vec3 principal_values = Vec3::Zero();
  double diameter = 0.0;
  Strengths strengths;
  Vec3 plane_normal = Vec3::UnitZ();
  double cut_area = 0.0;
};

struct PassSummary {
  int splits = 0;
  int refused = 0;
  int removed = 0;
};

class Fracture {
 public:
  // Registers every body of `world` as an initial grain (generation 0).
  Fracture(FractureSettings settings, const dynamics::World& world);

  // One fracture pass after a solved step: stresses, criterion, splits applied to `world`.
  PassSummary apply(dynamics::World& world, const LoadState& load);

  double fracture_area() const { return fracture_area_; }
  const std::vector<FragmentRecord>& records() const { return records_; }
  const std::vector<FractureEvent>& events() const { return events_; }
  const std::map<std::string, int>& refusals() const { return refusals_; }
  const FragmentRecord& record_of(std::uint64_t body_id) const;
  // Diameters and volumes of the grains in the simulation and of those that left it, enough to
  // rebuild the PSD at any moment of the run.
  const FractureSettings& settings() const { return settings_; }

  // Checkpoint of records, events, refusals, area and the Pf generator (settings are the
  // scene's); restore into a Fracture made with the same settings.
  void save(ByteWriter& out) const;
  Status restore(ByteReader& in);

 private:
  void register_grain(const dynamics::Body& body, std::uint64_t parent, int generation,
                      const LoadState& load);
  double failure_probability_of(std::uint64_t body_id) const;
  // The checkpoint's one field list (fracture.cpp), for a Saver or a Loader (common/archive.h);
  // Self is Fracture or const Fracture.
  template <typename Archive, typename Self>
  static void checkpoint_fields(Archive& ar, Self& fracture);

  FractureSettings settings_;
  Rng rng_;
  double fracture_area_ = 0.0;
  std::vector<FragmentRecord> records_;
  std::unordered_map<std::uint64_t, std::size_t> record_index_;
  std::vector<FractureEvent> events_;
  std::map<std::string, int> refusals_;
};

}  // namespace crush::fracture

// Quasi-static uniaxial compression of one grain between plates until it breaks, for tests and
// the critical-strength study. Units: the paper's non-dimensional ones (l_c, rho_c, a_c).
#pragma once

#include <cstdint>

#include "crush/fracture/fracture.h"
#include "crush/geometry/grain_generator.h"
#include "grain_lattice.h"

namespace crush::testing {

struct FirstBreak {
  bool broke = false;
  double diameter = 0.0;            // of the grain (l_c)
  double sigma_zz = 0.0;            // its mean sigma_zz at the breaking step (rho_c a_c l_c)
  double plate_force = 0.0;         // on the top plate then (F_c)
  double compressive_strength = 0;  // its Weibull-scaled sigma_C*
  fracture::FailureMode mode = fracture::FailureMode::kNone;
  int loading_steps = 0;
};

// The grain (random orientation from `seed`) settles on the bottom plate; a light top plate
// then presses it with a force ramp chosen to reach the expected breaking force in about
// `ramp_steps` steps; runs until the first split or 3 ramp lengths.
FirstBreak compress_until_first_break(const geometry::EllipsoidGrainSpec& grain, std::uint64_t seed,
                                      const fracture::FractureSettings& fracture_settings,
                                      int ramp_steps = 2000,
                                      double time_step = kPaperTimeStep);

}  // namespace crush::testing

// The paper's non-dimensional units (its Table 1): l_c = 0.025 m, rho_c = 2500 kg/m^3,
// a_c = 9.8 m/s^2; t_c = sqrt(l_c / a_c) = 0.0505 s, F_c = rho_c l_c^3 a_c = 0.383 N,
// stress unit rho_c a_c l_c = 612.5 Pa. Scenes and outputs are SI; the engine runs in these.
#pragma once

#include <cmath>

namespace crush::scene::units {

inline constexpr double kLength = 0.025;                                 // m
inline constexpr double kDensity = 2500.0;                               // kg/m^3
inline constexpr double kAcceleration = 9.8;                             // m/s^2
inline const double kTime = std::sqrt(kLength / kAcceleration);          // s
inline constexpr double kMass = kDensity * kLength * kLength * kLength;  // kg
inline constexpr double kForce = kMass * kAcceleration;                  // N
inline constexpr double kStress = kDensity * kAcceleration * kLength;    // Pa
inline constexpr double kEnergy = kForce * kLength;                      // J
inline const double kVelocity = kLength / kTime;                         // m/s
inline const double kForceRate = kForce / kTime;                         // N/s
inline constexpr double kStiffness = kForce / kLength;                   // N/m

}  // namespace crush::scene::units

// Frictional contact problems dumped by Siconos (numerics' FrictionContactProblem text format)
// and numpy .npy vectors, for a solver-alone comparison with Siconos (shared/peers/siconos/).
// Test and benchmark support only: the engine never reads these files.
//
// The problem is Siconos' "local" 3D form: find r, u in R^{3 nc} with u = W r + q and, for each
// contact c (local rows n, t1, t2), (u_c + mu_c ||u_cT|| e_n, r_c) complementary over the Coulomb
// cone K_c = {||r_T|| <= mu_c r_n} and its dual. q already holds every free-velocity term (gap
// anticipation included), so no bias is added to it.
//
// Text format, as written by frictionContact_printInFile -> NM_write_in_file -> SBM_write_in_file
// (siconos/numerics/src/FrictionContact/FrictionContactProblem.c, linalg/SparseBlockMatrix.c),
// whitespace-separated tokens:
//   dimension (3), nc,
//   storage type (1: sparse block), size0, size1 (3 nc each),
//   nbblocks, blocknumber0, blocknumber1 (nc each),
//   blocksize0[blocknumber0], blocksize1[blocknumber1] (cumulative: 3, 6, ..., 3 nc),
//   filled1 (nc + 1), filled2 (nbblocks),
//   index1_data[filled1] (CSR row starts), index2_data[filled2] (block columns),
//   for each block in CSR order: its number, then its 3x3 values column-major;
//   q[3 nc], mu[nc].
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "crush/common/result.h"
#include "crush/dynamics/contact_problem.h"

namespace crush::testing {

using dynamics::Mat3;
using dynamics::Vec3;

struct SiconosProblem {
  int contact_count = 0;
  // W in block-CSR: the blocks of block row c are row_start[c] .. row_start[c + 1] - 1.
  std::vector<int> row_start;
  std::vector<int> block_column;
  std::vector<Mat3> blocks;
  std::vector<int> diagonal_block;  // index into `blocks` of W_cc
  std::vector<Vec3> q;              // local (n, t1, t2) per contact
  std::vector<double> friction;     // mu per contact

  // u = W r + q.
  std::vector<Vec3> velocity(const std::vector<Vec3>& impulse) const;
};

// Reads a problem in the text format above; errors name the token that is wrong.
Result<SiconosProblem> read_siconos_problem(const std::string& path);

struct NpyArray {
  std::vector<std::size_t> shape;  // 1 or 2 dimensions
  std::vector<double> values;      // C order
};

// Strict .npy reader: format version 1.0, 2.0 or 3.0, descr '<f8' (little-endian float64),
// fortran_order False, a 1-D or 2-D shape, and exactly the data the shape calls for.
Result<NpyArray> read_npy(const std::string& path);

// A per-contact impulse vector from an .npy of 3 nc values (shape (3 nc,) or (nc, 3)).
Result<std::vector<Vec3>> read_impulses_npy(const std::string& path, int contact_count);

// Siconos' relative natural-map error (fc3d_compute_error):
//   sqrt(sum_c ||r_c - P_K(r_c - (u_c + mu ||u_cT|| e_n))||^2) / max(||q||, ||r||, ||u||)
// with u = W r + q (not divided when the scale is below machine epsilon).
double siconos_residual(const SiconosProblem& problem, const std::vector<Vec3>& impulse);

// Projection onto the Coulomb cone {||r_t|| <= mu r_n} in local (n, t1, t2) coordinates.
Vec3 project_on_coulomb_cone(const Vec3& r, double mu);

}  // namespace crush::testing

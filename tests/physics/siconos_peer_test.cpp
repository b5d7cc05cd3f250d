// The Siconos dumps of shared/peers/siconos/ read back as a consistent Coulomb problem, and
// crush's local solver in a contact-space Gauss-Seidel solves them to Siconos' own tolerance.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <string>

#include <gtest/gtest.h>

#include "contact_space_nsgs.h"
#include "siconos_problem.h"

namespace crush::testing {
namespace {

const std::string kDir = CRUSH_SICONOS_PROBLEM_DIR;

std::string dump(const char* name) {
  return kDir + "/" + name;
}

// Skips the test when the shared dumps are not beside the repository.
#define REQUIRE_DUMP(path)                                                               \
  if (!std::filesystem::exists(path))                                                    \
  GTEST_SKIP() << "Siconos dump " << (path) << " not found; copy shared/peers/siconos/ " \
               << "beside the repository (or set CRUSH_SICONOS_PROBLEM_DIR)"

struct Dump {
  const char* file;
  int contacts;
  int siconos_sweeps;  // Siconos' NSGS from the warm start (README)
};

// Names the parameter in test listings (ctest), instead of its bytes.
void PrintTo(const Dump& dump_case, std::ostream* out) {
  *out << dump_case.file;
}

class SiconosDump : public ::testing::TestWithParam<Dump> {};

TEST_P(SiconosDump, ReadsASymmetricDelassusMatrixAndSiconosSolutionSatisfiesCoulomb) {
  const std::string path = dump(GetParam().file);
  REQUIRE_DUMP(path);
  const Result<SiconosProblem> problem = read_siconos_problem(path);
  ASSERT_TRUE(problem.ok()) << problem.error().message;
  ASSERT_EQ(problem->contact_count, GetParam().contacts);

  // W is a Delassus matrix H M^-1 H^T: symmetric, with positive definite diagonal blocks.
  double asymmetry = 0.0, largest = 0.0;
  for (int c = 0; c < problem->contact_count; ++c) {
    for (int k = problem->row_start[c]; k < problem->row_start[c + 1]; ++k) {
      const int d = problem->block_column[k];
      const Mat3* transposed = nullptr;
      for (int j = problem->row_start[d]; j < problem->row_start[d + 1]; ++j) {
        if (problem->block_column[j] == c)
          transposed = &problem->blocks[j];
      }
      ASSERT_NE(transposed, nullptr) << "W_" << c << d << " has no W_" << d << c;
      asymmetry = std::max(asymmetry, (problem->blocks[k] - transposed->transpose()).norm());
      largest = std::max(largest, problem->blocks[k].norm());
    }
    const Mat3& diagonal = problem->blocks[problem->diagonal_block[c]];
    EXPECT_GT(diagonal.determinant(), 0.0) << "contact " << c;
    EXPECT_GT(diagonal(0, 0), 0.0) << "contact " << c;
    // mu_p = 0.4 between grains, mu_w = 0 on the plates and the cylinder.
    EXPECT_TRUE(problem->friction[c] == 0.4 || problem->friction[c] == 0.0) << "contact " << c;
  }
  // Symmetric to the round-off of Siconos' assembly (1.3e-6 of the largest block norm).
  EXPECT_LE(asymmetry, 1e-5 * largest);

  const auto warm_start = read_impulses_npy(path + ".z0.npy", problem->contact_count);
  ASSERT_TRUE(warm_start.ok()) << warm_start.error().message;
  const auto solution = read_impulses_npy(path + ".z.npy", problem->contact_count);
  ASSERT_TRUE(solution.ok()) << solution.error().message;

  // u = W z + q of Siconos' solution: every contact is in the cone, and the natural map
  // vanishes to Siconos' tolerance (1e-4: 5.7e-5 for N50, 9.8e-5 for N200), so the reader put
  // every block and vector where Siconos had it (transposed blocks would give 0.06 and 0.12).
  // The warm start is not a solution.
  const std::vector<Vec3> u = problem->velocity(*solution);
  int closed = 0;
  for (int c = 0; c < problem->contact_count; ++c) {
    const Vec3& r = (*solution)[c];
    EXPECT_GE(r.x(), 0.0) << "contact " << c;
    EXPECT_LE(std::hypot(r.y(), r.z()), 0.4 * r.x() * (1 + 1e-9) + 1e-300) << "contact " << c;
    closed += r.x() > 0.0;
  }
  EXPECT_GT(closed, problem->contact_count / 2);
  const double residual = siconos_residual(*problem, *solution);
  EXPECT_LE(residual, 1e-4);
  EXPECT_GT(siconos_residual(*problem, *warm_start), 10 * residual);
}

// Siconos' NSGS and this driver sweep the contacts in the same order and both solve each local
// problem exactly, so at Siconos' default stopping rule they take the same sweeps to the same
// impulses: Siconos reports 176 sweeps for N50 and 668 for N200 from these warm starts (README,
// nsn_gp_hybrid). The driver lands 4.5e-10 (N50) from Siconos' stored solution.
TEST_P(SiconosDump, RetracesSiconosSweepsToItsSolution) {
  const std::string path = dump(GetParam().file);
  REQUIRE_DUMP(path);
  const Result<SiconosProblem> problem = read_siconos_problem(path);
  ASSERT_TRUE(problem.ok()) << problem.error().message;
  auto impulse = read_impulses_npy(path + ".z0.npy", problem->contact_count);
  ASSERT_TRUE(impulse.ok()) << impulse.error().message;
  const auto siconos = read_impulses_npy(path + ".z.npy", problem->contact_count);
  ASSERT_TRUE(siconos.ok()) << siconos.error().message;
  ContactSpaceSettings settings;
  settings.stop = StopRule::kSiconosDefault;
  settings.solver.check_interval = 1;
  const ContactSpaceStats stats = solve_contact_space_nsgs(*problem, *impulse, settings);
  EXPECT_TRUE(stats.converged);
  EXPECT_EQ(stats.failed_contact, -1);
  EXPECT_EQ(stats.sweeps, GetParam().siconos_sweeps);
  EXPECT_LE(stats.siconos_residual, 1e-4);
  EXPECT_EQ(stats.contact_updates, std::int64_t{stats.sweeps} * problem->contact_count);
  double difference = 0.0, size = 0.0;
  for (int c = 0; c < problem->contact_count; ++c) {
    difference += ((*impulse)[c] - (*siconos)[c]).squaredNorm();
    size += (*siconos)[c].squaredNorm();
  }
  EXPECT_LE(std::sqrt(difference / size), 1e-7);
}

INSTANTIATE_TEST_SUITE_P(Pile, SiconosDump,
                         ::testing::Values(Dump{"fc_pile_N50.dat", 173, 176},
                                           Dump{"fc_pile_N200.dat", 652, 668}),
                         [](const ::testing::TestParamInfo<Dump>& dump_info) {
                           return std::to_string(dump_info.param.contacts);
                         });

TEST(ContactSpaceNsgs, ReachesSiconosResidualOnTheFiftyGrainPileWhenCheckingItEverySweep) {
  const std::string path = dump("fc_pile_N50.dat");
  REQUIRE_DUMP(path);
  const Result<SiconosProblem> problem = read_siconos_problem(path);
  ASSERT_TRUE(problem.ok()) << problem.error().message;
  auto impulse = read_impulses_npy(path + ".z0.npy", problem->contact_count);
  ASSERT_TRUE(impulse.ok()) << impulse.error().message;
  ContactSpaceSettings settings;
  settings.stop = StopRule::kSiconosResidual;
  settings.solver.check_interval = 1;
  const ContactSpaceStats stats = solve_contact_space_nsgs(*problem, *impulse, settings);
  EXPECT_TRUE(stats.converged);
  EXPECT_LE(stats.siconos_residual, 1e-4);
  EXPECT_LT(stats.sweeps, 176);  // the residual falls below 1e-4 before the light error does
}

// A file in the temporary directory with the given bytes.
std::string write_temporary(const std::string& name, const std::string& bytes) {
  const std::string path = (std::filesystem::temp_directory_path() / name).string();
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

std::string npy(const std::string& header_dict, std::size_t data_bytes) {
  std::string header = header_dict;
  while ((10 + header.size() + 1) % 64 != 0)
    header += ' ';
  header += '\n';
  std::string bytes = "\x93NUMPY\x01";
  bytes += '\0';
  bytes += static_cast<char>(header.size() & 0xff);
  bytes += static_cast<char>(header.size() >> 8);
  return bytes + header + std::string(data_bytes, '\0');
}

TEST(NpyReader, ReadsLittleEndianFloat64AndRejectsEverythingElseByName) {
  const auto good = read_npy(write_temporary(
      "crush_good.npy", npy("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }", 48)));
  ASSERT_TRUE(good.ok()) << good.error().message;
  EXPECT_EQ(good->shape, (std::vector<std::size_t>{2, 3}));
  EXPECT_EQ(good->values.size(), 6u);

  struct Bad {
    std::string bytes, message;
  };
  for (const Bad& bad : {
           Bad{npy("{'descr': '>f8', 'fortran_order': False, 'shape': (3,), }", 24), "descr"},
           Bad{npy("{'descr': '<f4', 'fortran_order': False, 'shape': (3,), }", 12), "descr"},
           Bad{npy("{'descr': '<f8', 'fortran_order': True, 'shape': (3,), }", 24),
               "fortran_order"},
           Bad{npy("{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }", 16), "data bytes"},
           Bad{npy("{'descr': '<f8', 'fortran_order': False, 'shape': (1, 1, 3), }", 24), "2-D"},
           Bad{"not numpy at all", "magic"},
       }) {
    const auto result = read_npy(write_temporary("crush_bad.npy", bad.bytes));
    ASSERT_FALSE(result.ok()) << bad.message;
    EXPECT_NE(result.error().message.find(bad.message), std::string::npos)
        << result.error().message;
  }
}

TEST(SiconosReader, NamesTheTokenWhereATruncatedDumpEnds) {
  const std::string path = dump("fc_pile_N50.dat");
  REQUIRE_DUMP(path);
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto truncated =
      read_siconos_problem(write_temporary("crush_truncated.dat", text.substr(0, text.size() / 2)));
  ASSERT_FALSE(truncated.ok());
  EXPECT_NE(truncated.error().message.find("W block value"), std::string::npos)
      << truncated.error().message;
  const auto wrong_storage = read_siconos_problem(write_temporary("crush_dense.dat", "3\n2\n0\n"));
  ASSERT_FALSE(wrong_storage.ok());
  EXPECT_NE(wrong_storage.error().message.find("storage type"), std::string::npos)
      << wrong_storage.error().message;
}

}  // namespace
}  // namespace crush::testing

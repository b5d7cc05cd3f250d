#include "siconos_problem.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>

namespace crush::testing {
namespace {

// Whitespace-separated tokens of a text file, with the path and token number in every error.
class TokenReader {
 public:
  TokenReader(std::string path, std::string text)
      : path_(std::move(path)), text_(std::move(text)) {}

  Result<long long> integer(const char* what) {
    const Result<std::string> token = next(what);
    if (!token)
      return token.error();
    char* end = nullptr;
    errno = 0;
    const long long value = std::strtoll(token->c_str(), &end, 10);
    if (errno != 0 || end != token->c_str() + token->size())
      return failure(what, "an integer", *token);
    return value;
  }

  Result<double> real(const char* what) {
    const Result<std::string> token = next(what);
    if (!token)
      return token.error();
    char* end = nullptr;
    const double value = std::strtod(token->c_str(), &end);
    if (end != token->c_str() + token->size() || !std::isfinite(value))
      return failure(what, "a finite number", *token);
    return value;
  }

  // The integer token `what` must equal `expected`.
  Status expect(const char* what, long long expected) {
    const Result<long long> value = integer(what);
    if (!value)
      return value.error();
    if (*value != expected)
      return failure(what, std::to_string(expected).c_str(), std::to_string(*value));
    return Status::Ok();
  }

  bool at_end() {
    skip_space();
    return position_ == text_.size();
  }

  Error failure(const char* what, const char* expected, const std::string& found) const {
    return Error::invalid_argument(path_ + ": token " + std::to_string(count_) + " (" + what +
                                   "): expected " + expected + ", found '" + found + "'");
  }

 private:
  void skip_space() {
    while (position_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[position_])))
      ++position_;
  }

  Result<std::string> next(const char* what) {
    skip_space();
    ++count_;
    if (position_ == text_.size())
      return failure(what, "a value", "end of file");
    const std::size_t begin = position_;
    while (position_ < text_.size() && !std::isspace(static_cast<unsigned char>(text_[position_])))
      ++position_;
    return text_.substr(begin, position_ - begin);
  }

  std::string path_;
  std::string text_;
  std::size_t position_ = 0;
  long long count_ = 0;
};

Result<std::string> read_whole_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    return Error{ErrorCode::kNotFound, path + ": cannot open"};
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

#define PEER_TRY(var, expr) \
  auto var = (expr);        \
  if (!var)                 \
  return var.error()

#define PEER_CHECK(expr)                  \
  if (const Status s_ = (expr); !s_.ok()) \
  return s_.error()

}  // namespace

std::vector<Vec3> SiconosProblem::velocity(const std::vector<Vec3>& impulse) const {
  std::vector<Vec3> u = q;
  for (int c = 0; c < contact_count; ++c) {
    for (int k = row_start[c]; k < row_start[c + 1]; ++k)
      u[c] += blocks[k] * impulse[block_column[k]];
  }
  return u;
}

Result<SiconosProblem> read_siconos_problem(const std::string& path) {
  PEER_TRY(text, read_whole_file(path));
  TokenReader in(path, std::move(*text));
  PEER_CHECK(in.expect("dimension", 3));
  PEER_TRY(contacts, in.integer("number of contacts"));
  if (*contacts < 1 || *contacts > 10'000'000)
    return in.failure("number of contacts", "a count in [1, 1e7]", std::to_string(*contacts));
  const int nc = static_cast<int>(*contacts);
  PEER_CHECK(in.expect("W storage type (1: sparse block)", 1));
  PEER_CHECK(in.expect("W size0", 3LL * nc));
  PEER_CHECK(in.expect("W size1", 3LL * nc));
  PEER_TRY(block_count, in.integer("W nbblocks"));
  if (*block_count < nc || *block_count > static_cast<long long>(nc) * nc)
    return in.failure("W nbblocks", "a count in [nc, nc^2]", std::to_string(*block_count));
  PEER_CHECK(in.expect("W blocknumber0", nc));
  PEER_CHECK(in.expect("W blocknumber1", nc));
  for (const char* what : {"W blocksize0 (cumulative)", "W blocksize1 (cumulative)"}) {
    for (int c = 0; c < nc; ++c)
      PEER_CHECK(in.expect(what, 3LL * (c + 1)));
  }
  PEER_CHECK(in.expect("W filled1", nc + 1LL));
  PEER_CHECK(in.expect("W filled2", *block_count));

  SiconosProblem problem;
  problem.contact_count = nc;
  problem.row_start.resize(nc + 1);
  for (int c = 0; c <= nc; ++c) {
    PEER_TRY(start, in.integer("W index1_data"));
    const long long low = c == 0 ? 0 : problem.row_start[c - 1];
    const long long high = c == 0 ? 0 : *block_count;
    if (*start < low || *start > high || (c == nc && *start != *block_count))
      return in.failure("W index1_data", "non-decreasing row starts from 0 to nbblocks",
                        std::to_string(*start));
    problem.row_start[c] = static_cast<int>(*start);
  }
  problem.block_column.resize(*block_count);
  for (auto& column : problem.block_column) {
    PEER_TRY(value, in.integer("W index2_data"));
    if (*value < 0 || *value >= nc)
      return in.failure("W index2_data", "a block column in [0, nc)", std::to_string(*value));
    column = static_cast<int>(*value);
  }
  problem.blocks.resize(*block_count);
  problem.diagonal_block.assign(nc, -1);
  for (int c = 0; c < nc; ++c) {
    for (int k = problem.row_start[c]; k < problem.row_start[c + 1]; ++k) {
      PEER_CHECK(in.expect("W block number", k));
      for (int column = 0; column < 3; ++column) {  // Siconos' dense blocks are column-major
        for (int row = 0; row < 3; ++row) {
          PEER_TRY(value, in.real("W block value"));
          problem.blocks[k](row, column) = *value;
        }
      }
      if (problem.block_column[k] == c)
        problem.diagonal_block[c] = k;
    }
    if (problem.diagonal_block[c] < 0) {
      return Error::invalid_argument(path + ": W has no diagonal block for contact " +
                                     std::to_string(c));
    }
  }
  problem.q.resize(nc);
  for (Vec3& q : problem.q) {
    for (int i = 0; i < 3; ++i) {
      PEER_TRY(value, in.real("q"));
      q[i] = *value;
    }
  }
  problem.friction.resize(nc);
  for (double& mu : problem.friction) {
    PEER_TRY(value, in.real("mu"));
    if (*value < 0.0)
      return in.failure("mu", "a friction coefficient >= 0", std::to_string(*value));
    mu = *value;
  }
  if (!in.at_end())
    return Error::invalid_argument(path + ": unexpected data after mu");
  return problem;
}

Result<NpyArray> read_npy(const std::string& path) {
  static_assert(std::endian::native == std::endian::little, "the .npy reader assumes '<f8'");
  PEER_TRY(bytes, read_whole_file(path));
  const std::string& data = *bytes;
  auto fail = [&](const std::string& why) { return Error::invalid_argument(path + ": " + why); };
  if (data.size() < 10 || data.compare(0, 6, "\x93NUMPY") != 0)
    return fail("not an .npy file (no \\x93NUMPY magic)");
  const int major = static_cast<unsigned char>(data[6]);
  std::size_t header_length = 0;
  std::size_t header_start = 0;
  if (major == 1) {
    header_length = static_cast<unsigned char>(data[8]) |
                    (static_cast<std::size_t>(static_cast<unsigned char>(data[9])) << 8);
    header_start = 10;
  } else if (major == 2 || major == 3) {
    if (data.size() < 12)
      return fail("truncated header");
    for (int i = 3; i >= 0; --i)
      header_length = (header_length << 8) | static_cast<unsigned char>(data[8 + i]);
    header_start = 12;
  } else {
    return fail("unsupported .npy format version " + std::to_string(major));
  }
  if (header_start + header_length > data.size())
    return fail("truncated header");
  const std::string header = data.substr(header_start, header_length);

  // The header is a Python dict literal; read the three keys numpy always writes.
  auto value_of = [&](const std::string& key) -> std::string {
    const std::size_t at = header.find("'" + key + "'");
    if (at == std::string::npos)
      return {};
    std::size_t colon = header.find(':', at);
    if (colon == std::string::npos)
      return {};
    ++colon;
    while (colon < header.size() && header[colon] == ' ')
      ++colon;
    const char open = header[colon];
    const char close = open == '\'' ? '\'' : open == '(' ? ')' : ',';
    const std::size_t end = header.find(close, colon + 1);
    if (end == std::string::npos)
      return {};
    return header.substr(colon, end - colon + (close == ',' ? 0 : 1));
  };
  if (value_of("descr") != "'<f8'")
    return fail("descr must be '<f8' (little-endian float64), found " + value_of("descr"));
  if (value_of("fortran_order") != "False")
    return fail("fortran_order must be False (C order), found " + value_of("fortran_order"));
  const std::string shape_text = value_of("shape");
  if (shape_text.size() < 2 || shape_text.front() != '(')
    return fail("no shape tuple in the header");
  NpyArray array;
  std::stringstream shape(shape_text.substr(1, shape_text.size() - 2));
  std::string item;
  while (std::getline(shape, item, ',')) {
    item.erase(std::remove(item.begin(), item.end(), ' '), item.end());
    if (item.empty())
      continue;
    if (!std::all_of(item.begin(), item.end(), [](char ch) { return ch >= '0' && ch <= '9'; }))
      return fail("shape entry '" + item + "' is not a size");
    array.shape.push_back(std::stoull(item));
  }
  if (array.shape.empty() || array.shape.size() > 2)
    return fail("shape " + shape_text + ": only 1-D and 2-D arrays are supported");
  std::size_t count = 1;
  for (std::size_t extent : array.shape)
    count *= extent;
  const std::size_t offset = header_start + header_length;
  if (data.size() - offset != count * sizeof(double)) {
    return fail("shape " + shape_text + " calls for " + std::to_string(count * sizeof(double)) +
                " data bytes, the file has " + std::to_string(data.size() - offset));
  }
  array.values.resize(count);
  std::memcpy(array.values.data(), data.data() + offset, count * sizeof(double));
  return array;
}

Result<std::vector<Vec3>> read_impulses_npy(const std::string& path, int contact_count) {
  PEER_TRY(array, read_npy(path));
  const bool flat = array->shape.size() == 1 && array->shape[0] == 3u * contact_count;
  const bool rows = array->shape.size() == 2 && array->shape[0] == std::size_t(contact_count) &&
                    array->shape[1] == 3u;
  if (!flat && !rows) {
    return Error::invalid_argument(path + ": expected shape (" + std::to_string(3 * contact_count) +
                                   ",) or (" + std::to_string(contact_count) + ", 3)");
  }
  std::vector<Vec3> impulse(contact_count);
  for (int c = 0; c < contact_count; ++c) {
    impulse[c] = Vec3(array->values[3 * c], array->values[3 * c + 1], array->values[3 * c + 2]);
    if (!impulse[c].allFinite())
      return Error::invalid_argument(path + ": non-finite value at contact " + std::to_string(c));
  }
  return impulse;
}

Vec3 project_on_coulomb_cone(const Vec3& r, double mu) {
  const double normal = r.x();
  const double tangent = std::hypot(r.y(), r.z());
  if (tangent <= mu * normal)
    return r;  // inside K
  if (mu * tangent <= -normal)
    return Vec3::Zero();  // inside the polar cone -K*
  const double projected_normal = (normal + mu * tangent) / (1.0 + mu * mu);
  const double scale = mu * projected_normal / tangent;
  return {projected_normal, r.y() * scale, r.z() * scale};
}

double siconos_residual(const SiconosProblem& problem, const std::vector<Vec3>& impulse) {
  const std::vector<Vec3> u = problem.velocity(impulse);
  double error = 0.0, norm_q = 0.0, norm_r = 0.0, norm_u = 0.0;
  for (int c = 0; c < problem.contact_count; ++c) {
    const Vec3& r = impulse[c];
    const Vec3 modified(u[c].x() + problem.friction[c] * std::hypot(u[c].y(), u[c].z()), u[c].y(),
                        u[c].z());
    error += (r - project_on_coulomb_cone(r - modified, problem.friction[c])).squaredNorm();
    norm_q += problem.q[c].squaredNorm();
    norm_r += r.squaredNorm();
    norm_u += u[c].squaredNorm();
  }
  const double scale = std::sqrt(std::max({norm_q, norm_r, norm_u}));
  return scale > DBL_EPSILON ? std::sqrt(error) / scale : std::sqrt(error);
}

}  // namespace crush::testing

#include "access/access.h"

#include <algorithm>
#include <cctype>

namespace crush::access {
namespace {

bool equals_ignoring_case(std::string_view a, std::string_view b) {
  if (a.size() != b.size())
    return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) !=
        std::tolower(static_cast<unsigned char>(b[i]))) {
      return false;
    }
  }
  return true;
}

}  // namespace

bool is_loopback_address(const std::string& host_port) {
  std::string host = host_port;
  if (!host.empty() && host.front() == '[') {  // [::1]:port
    host = host.substr(1, host.find(']') == std::string::npos ? host.npos : host.find(']') - 1);
  } else if (std::count(host.begin(), host.end(), ':') == 1) {
    host = host.substr(0, host.find(':'));
  }
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

std::optional<std::string> normalized_token(std::string_view raw) {
  const auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (!raw.empty() && space(raw.front()))
    raw.remove_prefix(1);
  while (!raw.empty() && space(raw.back()))
    raw.remove_suffix(1);
  if (raw.empty())
    return std::nullopt;
  for (char c : raw) {
    if (c < 0x21 || c > 0x7e)
      return std::nullopt;
  }
  return std::string(raw);
}

std::optional<std::string> bearer_refusal(std::optional<std::string_view> header,
                                          const std::string& token) {
  if (!header)
    return "missing authorization: Bearer <token>";
  const std::string_view value = *header;
  const std::size_t space = value.find(' ');
  if (space == std::string_view::npos || !equals_ignoring_case(value.substr(0, space), "bearer")) {
    return "authorization: must be Bearer <token>";
  }
  std::string_view presented = value.substr(space);
  while (!presented.empty() && presented.front() == ' ')
    presented.remove_prefix(1);
  if (presented != token)
    return "invalid bearer token";
  return std::nullopt;
}

}  // namespace crush::access

// Helpers the CLI's formatting files share (format.cpp, format_distributions.cpp); not part of
// format.h's interface.
#pragma once

#include <cstdint>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

namespace crush::client::detail {

std::string integer(std::int64_t value);
// "key  value" lines with the values aligned.
void write_key_values(const std::vector<std::pair<std::string, std::string>>& lines,
                      std::ostream& out);

}  // namespace crush::client::detail

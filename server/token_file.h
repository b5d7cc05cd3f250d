// The bearer token as crushd serve and crushd work read it: the first line of a file.
#pragma once

#include <optional>
#include <ostream>
#include <string>

namespace crush::server {

// The token in `path` (trimmed, access::normalized_token), or nullopt after a message on `err`
// that names `command`'s --token-file and never shows the token.
std::optional<std::string> read_token_file(const std::string& path, const std::string& command,
                                           std::ostream& err);

}  // namespace crush::server

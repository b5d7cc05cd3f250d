#include "token_file.h"

#include <fstream>

#include "access/access.h"

namespace crush::server {

std::optional<std::string> read_token_file(const std::string& path, const std::string& command,
                                           std::ostream& err) {
  std::ifstream file(path);
  std::string line;
  if (!file || !std::getline(file, line)) {
    err << command << ": --token-file: cannot read a token from " << path << '\n';
    return std::nullopt;
  }
  std::optional<std::string> token = access::normalized_token(line);  // "tok\r" from a CRLF file
  if (!token) {
    err << command << ": --token-file: " << path
        << ": the first line must hold the token, printable ASCII without spaces (not shown)\n";
  }
  return token;
}

}  // namespace crush::server

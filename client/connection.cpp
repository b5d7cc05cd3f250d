#include "client/connection.h"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string_view>

#include <grpcpp/create_channel.h>
#include <grpcpp/security/credentials.h>

namespace crush::client {
namespace {

std::optional<std::string> environment_variable(const char* name) {
  const char* value = std::getenv(name);
  if (value == nullptr || *value == '\0')
    return std::nullopt;
  return std::string(value);
}

std::optional<std::string> non_empty(const std::optional<std::string>& value) {
  if (value && value->empty())
    return std::nullopt;
  return value;
}

// Surrounding whitespace goes ($(cat token.txt) on a CRLF file leaves "\r").
std::string trimmed(std::string_view raw) {
  const auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (!raw.empty() && space(raw.front()))
    raw.remove_prefix(1);
  while (!raw.empty() && space(raw.back()))
    raw.remove_suffix(1);
  return std::string(raw);
}

}  // namespace

Environment Environment::from_process() {
  return {environment_variable("CRUSH_SERVER"), environment_variable("CRUSH_TOKEN")};
}

ConnectionSettings resolve_connection(const GlobalFlags& flags, const Environment& environment) {
  ConnectionSettings settings;
  if (flags.server && !flags.server->empty()) {
    settings.server = *flags.server;
  } else if (auto server = non_empty(environment.server)) {
    settings.server = *server;
  }
  if (flags.token) {
    settings.token = trimmed(*flags.token);
  } else if (auto token = non_empty(environment.token)) {
    settings.token = trimmed(*token);
  }
  settings.tls_ca_path = flags.tls_ca_path;
  settings.timeout = std::chrono::milliseconds(static_cast<long>(flags.timeout_seconds * 1000.0));
  return settings;
}

grpc::Status make_channel(const ConnectionSettings& settings,
                          std::shared_ptr<grpc::Channel>* channel) {
  // A header value with a control byte makes gRPC abort the process: refuse it here, and
  // never echo the token.
  for (char c : settings.token) {
    if (c < 0x21 || c > 0x7e) {
      return {grpc::StatusCode::INVALID_ARGUMENT,
              "token (--token or CRUSH_TOKEN): must be printable ASCII without spaces; the "
              "token is not shown"};
    }
  }
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (settings.tls_ca_path.empty()) {
    credentials = grpc::InsecureChannelCredentials();
  } else {
    std::ifstream file(settings.tls_ca_path, std::ios::binary);
    std::ostringstream pem;
    if (file.is_open())
      pem << file.rdbuf();
    if (!file.is_open() || pem.str().empty()) {
      return {grpc::StatusCode::INVALID_ARGUMENT,
              "cannot read the TLS root certificate " + settings.tls_ca_path};
    }
    grpc::SslCredentialsOptions options;
    options.pem_root_certs = pem.str();
    credentials = grpc::SslCredentials(options);
  }
  *channel = grpc::CreateChannel(settings.server, credentials);
  return grpc::Status::OK;
}

}  // namespace crush::client

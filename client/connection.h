// Where and how `crush` reaches crushd: the address, the bearer token and the channel
// credentials, resolved from the global flags, then the environment, then the defaults.
#pragma once

#include <chrono>
#include <memory>
#include <optional>
#include <string>

#include <grpcpp/channel.h>
#include <grpcpp/support/status.h>

namespace crush::client {

constexpr const char* kDefaultServer = "127.0.0.1:50051";
constexpr double kDefaultTimeoutSeconds = 30.0;

// The global flags as given; an absent flag falls back to the environment.
struct GlobalFlags {
  std::optional<std::string> server;                // --server ADDRESS
  std::optional<std::string> token;                 // --token TOKEN
  std::string tls_ca_path;                          // --tls-ca FILE; empty: insecure channel
  double timeout_seconds = kDefaultTimeoutSeconds;  // --timeout, s, for unary calls
};

// The variables `crush` reads; unset and empty are the same.
struct Environment {
  std::optional<std::string> server;  // CRUSH_SERVER
  std::optional<std::string> token;   // CRUSH_TOKEN

  static Environment from_process();
};

struct ConnectionSettings {
  std::string server = kDefaultServer;
  std::string token;        // empty: no authorization metadata
  std::string tls_ca_path;  // empty: insecure channel
  std::chrono::milliseconds timeout{static_cast<long>(kDefaultTimeoutSeconds * 1000)};
};

// Flag, else environment, else default. A flag given empty (--token "") wins over the
// environment.
ConnectionSettings resolve_connection(const GlobalFlags& flags, const Environment& environment);

// SSL credentials with the root certificate of tls_ca_path, or an insecure channel.
// INVALID_ARGUMENT when the certificate file cannot be read.
grpc::Status make_channel(const ConnectionSettings& settings,
                          std::shared_ptr<grpc::Channel>* channel);

}  // namespace crush::client

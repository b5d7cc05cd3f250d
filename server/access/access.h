// Who may use crushd's ports, in one place for the gRPC port (rpc/) and the HTTP gateway
// (http/): loopback addresses, the bearer token as a file gives it, and the check of an
// "authorization: Bearer <token>" header. No gRPC and no HTTP library here: plain strings.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace crush::access {

// True for 127.0.0.0/8, ::1 and localhost (with or without a port).
bool is_loopback_address(const std::string& host_port);

// A bearer token as a header value allows: printable ASCII without spaces (RFC 6750's
// b64token and more), at least one character. Trims surrounding whitespace (a token file or
// $(cat file) on a CRLF file ends in "\r\n"); nullopt when what remains is not a valid token.
std::optional<std::string> normalized_token(std::string_view raw);

// Checks an authorization header value (nullopt: the header is absent) against the token:
// "Bearer" in any case (RFC 7235), spaces, then the token. Returns nullopt when it matches,
// otherwise the reason to send back, which never contains the token.
std::optional<std::string> bearer_refusal(std::optional<std::string_view> header,
                                          const std::string& token);

}  // namespace crush::access

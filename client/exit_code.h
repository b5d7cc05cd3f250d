// Exit codes of `crush`, the contract scripts rely on (also printed by `crush --help`):
//   0  ok (watch: the study or job SUCCEEDED)
//   1  a watched job or study FAILED
//   2  usage error or invalid argument: bad flags, INVALID_ARGUMENT, local file errors
//   3  a watched job or study was CANCELLED
//   4  not found (NOT_FOUND)
//   5  server unavailable (UNAVAILABLE, DEADLINE_EXCEEDED)
//   6  any other error (UNAUTHENTICATED, PERMISSION_DENIED, FAILED_PRECONDITION,
//      RESOURCE_EXHAUSTED, INTERNAL, ...)
// Local failures (a missing scene file, an unknown --set path, gnuplot missing) are reported as
// grpc::Status too, so that one mapping decides every exit code.
#pragma once

#include <iosfwd>

#include <grpcpp/support/status.h>

namespace crush::client {

enum ExitCode : int {
  kExitOk = 0,
  kExitFailed = 1,
  kExitUsage = 2,
  kExitCancelled = 3,
  kExitNotFound = 4,
  kExitUnavailable = 5,
  kExitOther = 6,
};

// The text of the exit-code table for --help.
const char* exit_code_help();

ExitCode exit_code_for(grpc::StatusCode code);

// Prints `crush: <message>` (the status message verbatim, or the code's name when it is empty)
// on one line and returns exit_code_for(status.error_code()). Returns kExitOk for an OK status
// and prints nothing.
int report(const grpc::Status& status, std::ostream& err);

const char* status_code_name(grpc::StatusCode code);

}  // namespace crush::client

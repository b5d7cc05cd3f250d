#include "client/exit_code.h"

#include <ostream>
#include <string>

namespace crush::client {

const char* exit_code_help() {
  return "Exit codes:\n"
         "  0  ok (watch: the study or job succeeded)\n"
         "  1  a watched job or study failed\n"
         "  2  usage error or invalid argument (INVALID_ARGUMENT, local file errors)\n"
         "  3  a watched job or study was cancelled\n"
         "  4  not found (NOT_FOUND)\n"
         "  5  server unavailable (UNAVAILABLE, DEADLINE_EXCEEDED)\n"
         "  6  other errors (UNAUTHENTICATED, PERMISSION_DENIED, FAILED_PRECONDITION,\n"
         "     RESOURCE_EXHAUSTED, ...)";
}

ExitCode exit_code_for(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK:
      return kExitOk;
    case grpc::StatusCode::INVALID_ARGUMENT:
      return kExitUsage;
    case grpc::StatusCode::NOT_FOUND:
      return kExitNotFound;
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return kExitUnavailable;
    default:
      return kExitOther;
  }
}

const char* status_code_name(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK:
      return "OK";
    case grpc::StatusCode::CANCELLED:
      return "CANCELLED";
    case grpc::StatusCode::UNKNOWN:
      return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT:
      return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND:
      return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS:
      return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED:
      return "PERMISSION_DENIED";
    case grpc::StatusCode::UNAUTHENTICATED:
      return "UNAUTHENTICATED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION:
      return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED:
      return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE:
      return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED:
      return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL:
      return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE:
      return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS:
      return "DATA_LOSS";
    default:
      return "UNKNOWN";
  }
}

int report(const grpc::Status& status, std::ostream& err) {
  if (status.ok())
    return kExitOk;
  const std::string& message = status.error_message();
  err << "crush: " << (message.empty() ? status_code_name(status.error_code()) : message) << '\n';
  return exit_code_for(status.error_code());
}

}  // namespace crush::client

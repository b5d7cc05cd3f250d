// run_cli: the whole `crush` command line (main() only calls it), callable in-process by tests.
// The exit codes are listed in client/exit_code.h and by `crush --help`.
#pragma once

#include <iosfwd>

namespace crush::client {

// Parses argv, connects to crushd and runs one command. Output goes to out, errors (and, when
// err is std::cerr on a terminal, the watch progress line) to err.
int run_cli(int argc, char** argv, std::ostream& out, std::ostream& err);

}  // namespace crush::client

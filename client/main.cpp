// crush: the command-line client of crushd (see client/cli.h; exit codes in client/exit_code.h).
#include <iostream>

#include "client/cli.h"

int main(int argc, char** argv) {
  return crush::client::run_cli(argc, argv, std::cout, std::cerr);
}

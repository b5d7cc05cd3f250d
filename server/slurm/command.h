// Running a command-line tool (sbatch, squeue, scancel) and reading what it printed.
#pragma once

#include <string>
#include <vector>

#include "crush/common/result.h"

namespace crush::slurm {

struct CommandOutput {
  int exit_code = 0;  // 128 + signal when a signal ended it
  std::string out;    // stdout
  std::string err;    // stderr
};

// Runs argv[0] (a path, or a name looked up in $PATH) with the arguments, without a shell.
// Killed after timeout_seconds (an error saying so); an error too when it cannot be started.
Result<CommandOutput> run_command(const std::vector<std::string>& argv, double timeout_seconds);

}  // namespace crush::slurm

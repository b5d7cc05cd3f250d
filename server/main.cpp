// crushd: composition root of the crush service.
#include <iostream>

#include <CLI/CLI.hpp>

#include "demo.h"

int main(int argc, char** argv) {
  CLI::App app{"crushd: crushing simulations of breakable convex polyhedral grains"};
  app.require_subcommand(1);

  crush::server::DemoSettings demo;
  CLI::App* demo_command =
      app.add_subcommand("demo", "generate grains, split them through the centroid, print sizes");
  demo_command->add_option("--grains", demo.grains, "grains to generate")
      ->check(CLI::Range(1, 1000));
  demo_command->add_option("--generations", demo.generations, "split generations")
      ->check(CLI::Range(0, 14));
  demo_command->add_option("--vertices", demo.vertex_count, "points per grain")
      ->check(CLI::Range(4, 1000));
  demo_command->add_option("--radius", demo.radius, "largest half-axis a in metres")
      ->check(CLI::Range(1e-6, 10.0));
  demo_command->add_option("--seed", demo.seed, "random seed");

  CLI11_PARSE(app, argc, argv);
  if (demo_command->parsed())
    return crush::server::run_demo(demo, std::cout, std::cerr);
  return 0;
}

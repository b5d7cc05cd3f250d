cmake_minimum_required(VERSION 3.25)
project(crush VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Crushing of breakable convex polyhedral grains by non-smooth contact dynamics")

# Modules follow one direction (docs/architecture.md):
#   common -> geometry -> collision -> dynamics -> fracture -> analysis -> scene -> server/client
# The engine (common .. scene) depends on Eigen, CGAL and the standard library only.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(CRUSH_BUILD_TESTS "Build the GoogleTest suites" ON)
option(CRUSH_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(CRUSH_WARNINGS_AS_ERRORS
       "Treat warnings on crush targets as errors (the dev, debug and sanitizer presets; not a plain build, whose compiler we do not choose)"
       OFF)
option(CRUSH_BUILD_SERVICE "Build crushd and the crush CLI (gRPC, SQLite)" ON)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(CrushTarget)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CGAL REQUIRED)
find_package(Threads REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3.11 CONFIG REQUIRED)
find_package(spdlog 1.10 CONFIG REQUIRED)
if(CRUSH_BUILD_SERVICE)
  find_package(prometheus-cpp CONFIG REQUIRED)
  find_package(OpenSSL REQUIRED)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
endif()

add_subdirectory(proto)
add_subdirectory(src)
if(CRUSH_BUILD_SERVICE)
  add_subdirectory(server)
  add_subdirectory(client)
  add_subdirectory(client/python)
endif()

if(CRUSH_BUILD_TESTS OR CRUSH_BUILD_BENCH)
  add_subdirectory(tests/support)
endif()

if(CRUSH_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()

if(CRUSH_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

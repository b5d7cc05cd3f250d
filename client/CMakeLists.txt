# The `crush` CLI: talks to crushd through the generated gRPC stubs only; it never links the
# engine's physics. It reads scene files with the one strict scene parser, crush::scene_json.
# crush_client holds everything but main(), so tests and end-to-end runs can call run_cli()
# in-process.
add_library(crush_client
  cli.cpp client.cpp commands.cpp connection.cpp exit_code.cpp format.cpp format_distributions.cpp plot.cpp
  scene_overrides.cpp watch.cpp)
target_include_directories(crush_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(crush_client PUBLIC crush::proto PRIVATE crush::scene_json CLI11::CLI11)
target_compile_definitions(crush_client PRIVATE CRUSH_VERSION="${PROJECT_VERSION}")
crush_target_warnings(crush_client)

add_executable(crush main.cpp)
target_link_libraries(crush PRIVATE crush_client)
crush_target_warnings(crush)

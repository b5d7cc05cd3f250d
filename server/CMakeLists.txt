# crushd: the composition root. Today it offers the geometry demo; the job service, its RPC layer
# (rpc/, the only grpcpp includes) and its storage (storage/, the only sqlite3 includes) join it.
add_executable(crushd main.cpp demo.cpp run_command.cpp run_outputs.cpp)
target_link_libraries(crushd PRIVATE crush::scene_io CLI11::CLI11)
crush_target_warnings(crushd)

# Benchmarks: Google Benchmark kernels with JSON output (docs/benchmarks.md has the commands).
add_executable(geometry_bench geometry_bench.cpp)
target_link_libraries(geometry_bench PRIVATE crush::geometry benchmark::benchmark)
crush_target_warnings(geometry_bench)

add_executable(collision_bench collision_bench.cpp)
target_link_libraries(collision_bench PRIVATE crush::collision benchmark::benchmark)
crush_target_warnings(collision_bench)

add_executable(dynamics_bench dynamics_bench.cpp)
target_link_libraries(dynamics_bench PRIVATE crush::dynamics crush_test_support benchmark::benchmark)
crush_target_warnings(dynamics_bench)

# Solver alone against Siconos on its dumped pile problems (shared/peers/siconos/).
add_executable(siconos_bench siconos_bench.cpp)
target_link_libraries(siconos_bench PRIVATE crush_peer_problems benchmark::benchmark)
crush_target_warnings(siconos_bench)

# Studies: longer programs that reproduce the paper's figures (docs/validation.md).
add_executable(critical_strength_study critical_strength_study.cpp)
target_link_libraries(critical_strength_study PRIVATE crush_test_support)
crush_target_warnings(critical_strength_study)

add_executable(scene_study scene_study.cpp)
target_link_libraries(scene_study PRIVATE crush::scene_io crush::analysis)
crush_target_warnings(scene_study)

add_executable(accuracy_study accuracy_study.cpp)
target_link_libraries(accuracy_study PRIVATE crush_test_support)
crush_target_warnings(accuracy_study)

add_executable(solver_study solver_study.cpp)
target_link_libraries(solver_study PRIVATE crush_test_support)
crush_target_warnings(solver_study)

add_executable(scene_bench scene_bench.cpp)
target_link_libraries(scene_bench PRIVATE crush::scene_io)
crush_target_warnings(scene_bench)

# The cost of each effect of the stage plan, on and off (docs/benchmarks.md).
add_executable(effect_bench effect_bench.cpp)
target_link_libraries(effect_bench PRIVATE crush::scene_io)
crush_target_warnings(effect_bench)

# The worker protocol's throughput: jobs/s leased and recorded, events/s stored (docs/cluster.md).
if(CRUSH_BUILD_SERVICE)
  add_executable(lease_bench lease_bench.cpp)
  target_link_libraries(lease_bench PRIVATE crush_rpc crush_worker_client)
  crush_target_warnings(lease_bench)
endif()

add_executable(strength_margin strength_margin.cpp)
target_link_libraries(strength_margin PRIVATE crush::scene_io)
crush_target_warnings(strength_margin)

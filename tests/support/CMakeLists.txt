# Fixtures shared by tests and benchmarks (built when either is).
add_library(crush_test_support grain_lattice.cpp uniaxial_compression.cpp)
target_include_directories(crush_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(crush_test_support PUBLIC crush::fracture)
crush_target_warnings(crush_test_support)

# Siconos' dumped frictional contact problems (shared/peers/siconos/) and a contact-space NSGS
# driver on crush's local solver, for the solver-alone comparison (peer_tests, siconos_bench).
# Never linked into the engine.
add_library(crush_peer_problems siconos_problem.cpp contact_space_nsgs.cpp)
target_include_directories(crush_peer_problems PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(crush_peer_problems PUBLIC crush::dynamics)
crush_target_warnings(crush_peer_problems)
# Where the dumps live: shared/ beside the repository (as in CI's clean clone).
set(CRUSH_SICONOS_PROBLEM_DIR "${PROJECT_SOURCE_DIR}/../shared/peers/siconos"
    CACHE PATH "Directory of the Siconos frictional contact dumps (fc_pile_N*.dat)")
target_compile_definitions(crush_peer_problems
  PUBLIC CRUSH_SICONOS_PROBLEM_DIR="${CRUSH_SICONOS_PROBLEM_DIR}")

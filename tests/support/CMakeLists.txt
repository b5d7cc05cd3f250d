# Fixtures shared by tests and benchmarks (built when either is).
add_library(crush_test_support grain_lattice.cpp uniaxial_compression.cpp)
target_include_directories(crush_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(crush_test_support PUBLIC crush::fracture)
crush_target_warnings(crush_test_support)

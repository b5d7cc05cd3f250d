include(GoogleTest)

# One test executable per module suite; ctest sees every GoogleTest case.
function(crush_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  crush_target_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

crush_test(geometry_tests
  SOURCES unit/geometry/convex_polyhedron_test.cpp unit/geometry/mass_properties_test.cpp
          unit/geometry/plane_split_test.cpp unit/geometry/grain_generator_test.cpp
          unit/common/random_test.cpp
  DEPS crush::geometry)

crush_test(collision_tests
  SOURCES unit/collision/wall_contact_test.cpp unit/collision/polyhedron_contact_test.cpp
          unit/collision/broad_phase_test.cpp
  DEPS crush::collision)

crush_test(dynamics_tests
  SOURCES unit/dynamics/nsgs_test.cpp physics/contact_dynamics_test.cpp physics/packing_test.cpp
          physics/solver_variants_test.cpp
  DEPS crush::dynamics crush_test_support)

crush_test(stability_tests
  SOURCES stability/stability_test.cpp
  DEPS crush::dynamics crush_test_support)

# Siconos' dumped contact problems (shared/peers/siconos/, skipped when absent).
crush_test(peer_tests
  SOURCES physics/siconos_peer_test.cpp
  DEPS crush_peer_problems)

crush_test(fracture_tests
  SOURCES unit/fracture/criterion_test.cpp physics/fracture_test.cpp
  DEPS crush::fracture crush_test_support)

crush_test(analysis_tests
  SOURCES unit/analysis/psd_test.cpp unit/analysis/fits_test.cpp
          unit/analysis/contact_statistics_test.cpp unit/analysis/averages_test.cpp
          unit/analysis/psd_recipe_test.cpp unit/analysis/network_recipe_test.cpp
          unit/analysis/collapse_recipe_test.cpp
  DEPS crush::analysis crush_test_support)

crush_test(scene_tests
  SOURCES unit/scene/scene_file_test.cpp unit/scene/scene_limits_test.cpp
          unit/scene/scene_fuzz_test.cpp physics/scene_run_test.cpp
          physics/stage_plan_test.cpp
  DEPS crush::scene_io crush::analysis)
target_compile_definitions(scene_tests PRIVATE CRUSH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The service's suites need crushd's libraries.
if(CRUSH_BUILD_SERVICE)
  crush_test(client_tests
    SOURCES service/client_test.cpp
    DEPS crush_client)
  target_compile_definitions(client_tests PRIVATE CRUSH_TEST_VERSION="${PROJECT_VERSION}")

  crush_test(storage_tests
    SOURCES service/storage_test.cpp
    DEPS crush_storage)

  # The store's reader views: names for numbers and PSD arrays as rows, checked with plain SQL.
  crush_test(reader_views_tests
    SOURCES service/reader_views_test.cpp
    DEPS crush_storage crush::proto)

  add_subdirectory(service/proto)

  crush_test(service_tests
    SOURCES service/service_test.cpp
    DEPS crush_rpc crush_client crush_health_proto crush_local_run)

  # GetDistribution over a store filled by hand: which snapshot answers, and what it says.
  crush_test(distribution_tests
    SOURCES service/distribution_test.cpp
    DEPS crush_jobs crush_api_convert)

  # crushd run's files: summary.json, plots and their log, the warnings.
  crush_test(local_run_tests
    SOURCES service/local_run_test.cpp
    DEPS crush_local_run)
  target_compile_definitions(local_run_tests PRIVATE CRUSH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                   CRUSHD_PATH="$<TARGET_FILE:crushd>"
                                                   CRUSH_TEST_VERSION="${PROJECT_VERSION}")
  add_dependencies(local_run_tests crushd)

  crush_test(http_gateway_tests
    SOURCES service/http_gateway_test.cpp
    DEPS crush_http crush_api_convert PkgConfig::HTTPLIB OpenSSL::SSL)

  # ParaView snapshots of `crushd run`, read back with VTK's reader (Debian's python3-vtk9).
  add_test(NAME VtkSnapshots.ReadBackWithVtksReader
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/output/vtk_snapshot_test.py
                   $<TARGET_FILE:crushd> ${CMAKE_CURRENT_BINARY_DIR}/vtk_snapshot_test)
  set_tests_properties(VtkSnapshots.ReadBackWithVtksReader PROPERTIES TIMEOUT 300)

  # The live page in a headless Chromium (Debian's chromium, chromium-driver, python3-selenium);
  # skipped, with the reason, only when those are not installed. Screenshots stay in the build
  # tree: tests/live_page_test/live_page_{list,running,final}.png.
  add_test(NAME LivePage.FollowsAStudyInHeadlessChromium
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/web/live_page_test.py
                   $<TARGET_FILE:crushd> $<TARGET_FILE:crush>
                   ${PROJECT_SOURCE_DIR}/scenes/quick/single_grain.json
                   ${CMAKE_CURRENT_BINARY_DIR}/live_page_test)
  set_tests_properties(LivePage.FollowsAStudyInHeadlessChromium PROPERTIES
                       TIMEOUT 150 SKIP_RETURN_CODE 77)

  # The Python client (client/python) against a real crushd, checked against the CLI.
  add_test(NAME PythonClient.AgainstARealCrushd
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/python_client_test.py
                   $<TARGET_FILE:crushd> $<TARGET_FILE:crush>
                   ${PROJECT_SOURCE_DIR}/scenes/quick/single_grain.json
                   ${CMAKE_CURRENT_BINARY_DIR}/python_client_test)
  set_tests_properties(PythonClient.AgainstARealCrushd PROPERTIES
                       TIMEOUT 120 ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python")

  # crushd work: leased jobs end as local runs do; a killed worker's job is resumed by another.
  crush_test(worker_tests
    SOURCES service/worker_test.cpp
    DEPS crush_rpc crush_worker_client)
  target_compile_definitions(worker_tests PRIVATE CRUSHD_PATH="$<TARGET_FILE:crushd>")
  add_dependencies(worker_tests crushd)

  # crushd serve --executor slurm against stand-in sbatch, squeue and scancel scripts.
  crush_test(slurm_executor_tests
    SOURCES service/slurm_executor_test.cpp
    DEPS crush_slurm)

  # crushd serve --executor slurm on a real one-node Slurm (deploy/slurm/): 6 realizations,
  # one array task scancelled mid-job, results equal to a local run. Needs root and Debian's
  # slurm-wlm and munge (deploy/bootstrap.sh); skipped, with the reason, without them.
  add_test(NAME Slurm.AStudyRunsInArrayTasksAndAScancelledTaskChangesNoResult
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/slurm/slurm_integration_test.py
                   $<TARGET_FILE:crushd> $<TARGET_FILE:crush>
                   ${PROJECT_SOURCE_DIR}/scenes/quick/single_grain.json
                   ${CMAKE_CURRENT_BINARY_DIR}/slurm_integration_test
                   ${PROJECT_SOURCE_DIR}/deploy/slurm)
  set_tests_properties(Slurm.AStudyRunsInArrayTasksAndAScancelledTaskChangesNoResult PROPERTIES
                       TIMEOUT 170 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)

  crush_test(restart_tests
    SOURCES service/restart_test.cpp
    DEPS crush::scene_io crush::proto PkgConfig::HTTPLIB OpenSSL::SSL)
  target_compile_definitions(restart_tests PRIVATE CRUSHD_PATH="$<TARGET_FILE:crushd>"
                                                   CRUSH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(restart_tests crushd)
endif()

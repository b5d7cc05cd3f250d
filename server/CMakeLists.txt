# crushd: the composition root (main.cpp) over these layers:
#   storage/  the only sqlite3 code (crush_storage)
#   jobs/     studies, jobs, workers, events; no gRPC, no SQL (crush_jobs)
#   api_convert/  the API's protobuf messages to and from the job service's types, for rpc/
#             and http/ (crush_api_convert)
#   access/   loopback and bearer-token rules shared by both ports (crush_access)
#   rpc/      the only grpcpp code (crush_rpc)
#   http/     the only cpp-httplib and prometheus-cpp code: metrics, JSON, SSE (crush_http)
add_subdirectory(storage)

add_library(crush_access access/access.cpp)
target_include_directories(crush_access PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
crush_target_warnings(crush_access)

add_library(crush_jobs jobs/job_service.cpp jobs/job_run.cpp jobs/job_publish.cpp
                       jobs/remote_jobs.cpp jobs/job_queries.cpp jobs/study_scene.cpp
                       jobs/job_outputs.cpp jobs/job_messages.cpp jobs/snapshot_query.cpp)
target_include_directories(crush_jobs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(crush_jobs PUBLIC crush_storage crush::scene_io crush::analysis crush::output
                                        crush::proto Threads::Threads spdlog::spdlog)
crush_target_warnings(crush_jobs)

add_library(crush_api_convert api_convert/api_convert.cpp)
target_link_libraries(crush_api_convert PUBLIC crush_jobs crush::proto)
crush_target_warnings(crush_api_convert)

add_library(crush_rpc rpc/grpc_service.cpp)
target_link_libraries(crush_rpc PUBLIC crush_jobs gRPC::grpc++ gRPC::grpc++_reflection
                                PRIVATE crush_access crush_api_convert)
crush_target_warnings(crush_rpc)

# `crushd work`: a worker that leases jobs (worker/, no gRPC) and its gRPC channel (rpc/).
add_library(crush_worker worker/worker.cpp)
target_include_directories(crush_worker PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(crush_worker PUBLIC crush_jobs crush::scene_io crush::proto spdlog::spdlog)
crush_target_warnings(crush_worker)

add_library(crush_worker_client rpc/worker_client.cpp)
target_link_libraries(crush_worker_client PUBLIC crush_worker gRPC::grpc++)
crush_target_warnings(crush_worker_client)

# crushd serve --executor slurm: Slurm arrays of crushd work tasks (no gRPC, no SQL).
add_library(crush_slurm slurm/slurm_executor.cpp slurm/command.cpp)
target_include_directories(crush_slurm PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(crush_slurm PUBLIC crush::common spdlog::spdlog)
crush_target_warnings(crush_slurm)

# `crushd run`: a scene run locally, and the files it leaves (a library, so tests can call it).
add_library(crush_local_run run_command.cpp run_outputs.cpp)
target_include_directories(crush_local_run PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(crush_local_run PUBLIC crush::scene_io crush::analysis crush::output
                                      PRIVATE nlohmann_json::nlohmann_json)
crush_target_warnings(crush_local_run)

# The live page at "/": server/http/web/ embedded into the binary (cmake/EmbedFiles.cmake).
include(EmbedFiles)
crush_embed_files(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web_files.cpp HEADER http/web_files.h
                  NAMESPACE crush::http FUNCTION web_files
                  BASE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/http/web
                  FILES index.html app.js style.css)

add_library(crush_http http/http_gateway.cpp http/metrics.cpp
                       ${CMAKE_CURRENT_BINARY_DIR}/web_files.cpp)
target_link_libraries(crush_http PUBLIC crush_jobs
                                 PRIVATE crush_access crush_api_convert PkgConfig::HTTPLIB OpenSSL::SSL
                                         prometheus-cpp::core)
crush_target_warnings(crush_http)

add_executable(crushd main.cpp demo.cpp serve_command.cpp work_command.cpp token_file.cpp)
target_link_libraries(crushd PRIVATE crush_rpc crush_worker_client crush_slurm crush_http
                                     crush_access crush_local_run crush::scene_io crush::output
                                     CLI11::CLI11)
target_compile_definitions(crushd PRIVATE CRUSH_VERSION="${PROJECT_VERSION}")
crush_target_warnings(crushd)

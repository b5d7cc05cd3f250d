# The health protocol's stubs, for checking crushd's grpc.health.v1 service in tests.
add_library(crush_health_proto grpc/health/v1/health.proto)
target_link_libraries(crush_health_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_include_directories(crush_health_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET crush_health_proto LANGUAGE cpp
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
get_target_property(CRUSH_TEST_GRPC_PLUGIN gRPC::grpc_cpp_plugin LOCATION)
protobuf_generate(TARGET crush_health_proto LANGUAGE grpc
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=${CRUSH_TEST_GRPC_PLUGIN}"
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})

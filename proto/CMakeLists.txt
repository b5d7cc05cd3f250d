# crush_proto: messages (and, as the service lands, gRPC stubs) generated from proto/crush/v1.
# Only the scene module (translation of a Scene into engine settings), server/ and client/ link it.
set(CRUSH_PROTO_FILES
    ${CMAKE_CURRENT_SOURCE_DIR}/crush/v1/scene.proto
    ${CMAKE_CURRENT_SOURCE_DIR}/crush/v1/crush_service.proto)

add_library(crush_proto ${CRUSH_PROTO_FILES})
add_library(crush::proto ALIAS crush_proto)
target_link_libraries(crush_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_include_directories(crush_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET crush_proto LANGUAGE cpp
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
get_target_property(CRUSH_GRPC_CPP_PLUGIN gRPC::grpc_cpp_plugin LOCATION)
protobuf_generate(TARGET crush_proto LANGUAGE grpc
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=${CRUSH_GRPC_CPP_PLUGIN}"
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})

# Warning flags for crush's own targets only (never for generated or third-party code).
function(crush_target_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                                           -Wno-sign-conversion -Wnon-virtual-dtor)
  if(CRUSH_WARNINGS_AS_ERRORS)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# A module library: include/crush/<name>/ public headers, src/<name>/ implementation.
function(crush_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(crush_${name} ${ARG_SOURCES})
  add_library(crush::${name} ALIAS crush_${name})
  target_include_directories(crush_${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(crush_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  crush_target_warnings(crush_${name})
endfunction()

# A library of protobuf messages and gRPC stubs generated from .proto files in the calling
# directory (paths relative to it become include paths: crush/v1/scene.proto ->
# "crush/v1/scene.pb.h").
function(crush_grpc_library target)
  add_library(${target} ${ARGN})
  target_link_libraries(${target} PUBLIC protobuf::libprotobuf gRPC::grpc++)
  target_include_directories(${target} PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
  protobuf_generate(TARGET ${target} LANGUAGE cpp
                    IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                    PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
  get_target_property(grpc_plugin gRPC::grpc_cpp_plugin LOCATION)
  protobuf_generate(TARGET ${target} LANGUAGE grpc
                    GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                    PLUGIN "protoc-gen-grpc=${grpc_plugin}"
                    IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                    PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
endfunction()

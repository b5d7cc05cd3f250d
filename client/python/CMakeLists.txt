# The Python client, package `crush`, assembled in the build tree at ${CMAKE_BINARY_DIR}/python:
# its sources (crush/*.py) beside the message and stub modules (crush/v1/*_pb2*.py) that protoc
# and grpc_python_plugin generate from proto/. Debian's python3-grpc-tools cannot compile these
# protos ("Explicit 'optional' labels are disallowed"), protoc with the plugin can.
# Use it with PYTHONPATH=build/<preset>/python (python3-grpcio and python3-protobuf at run time).
find_program(CRUSH_GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED)

set(package_dir ${CMAKE_BINARY_DIR}/python/crush)
set(proto_dir ${PROJECT_SOURCE_DIR}/proto)
set(protos crush/v1/scene.proto crush/v1/crush_service.proto)
set(sources __init__.py client.py messages.py)

set(generated ${package_dir}/v1/__init__.py)
foreach(proto IN LISTS protos)
  get_filename_component(stem ${proto} NAME_WE)
  list(APPEND generated ${package_dir}/v1/${stem}_pb2.py ${package_dir}/v1/${stem}_pb2_grpc.py)
endforeach()
list(TRANSFORM protos PREPEND ${proto_dir}/ OUTPUT_VARIABLE proto_files)
add_custom_command(
  OUTPUT ${generated}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${package_dir}/v1
  COMMAND ${Protobuf_PROTOC_EXECUTABLE} -I ${proto_dir} --python_out=${CMAKE_BINARY_DIR}/python
          --grpc_python_out=${CMAKE_BINARY_DIR}/python
          --plugin=protoc-gen-grpc_python=${CRUSH_GRPC_PYTHON_PLUGIN} ${protos}
  COMMAND ${CMAKE_COMMAND} -E touch ${package_dir}/v1/__init__.py
  DEPENDS ${proto_files}
  COMMENT "Generating the Python messages and gRPC stubs of crush.v1"
  VERBATIM)

set(copied "")
foreach(source IN LISTS sources)
  add_custom_command(
    OUTPUT ${package_dir}/${source}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/crush/${source}
            ${package_dir}/${source}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/crush/${source}
    VERBATIM)
  list(APPEND copied ${package_dir}/${source})
endforeach()

add_custom_target(crush_python ALL DEPENDS ${generated} ${copied})

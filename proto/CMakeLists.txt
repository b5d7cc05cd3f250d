# crush_proto: messages and gRPC stubs generated from proto/crush/v1.
# Only scene_io (the one Scene translation), server/ and client/ link it.
crush_grpc_library(crush_proto crush/v1/scene.proto crush/v1/crush_service.proto
                   crush/v1/worker_service.proto)
add_library(crush::proto ALIAS crush_proto)

# The health protocol's stubs, for checking crushd's grpc.health.v1 service in tests.
crush_grpc_library(crush_health_proto grpc/health/v1/health.proto)

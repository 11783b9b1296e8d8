# The sph.v1 API (proto/sph/v1/) and its generated code arrive with the gRPC service (issue 3).
# Protobuf and gRPC are already found at the top level so that a missing dependency shows now.

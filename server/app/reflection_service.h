// Server reflection, grpc.reflection.v1 and grpc.reflection.v1alpha, over the descriptors linked
// into sphd (protobuf's generated pool), so that generic clients (grpcurl, buf curl) need no
// .proto files for any service sphd serves, gRPC's built-in health service included.
//
// gRPC 1.51's own reflection (grpc++_reflection) serves only v1alpha and lists every service
// without making sure its descriptor is linked: the health service's was not, so clients found
// grpc.health.v1.Health listed but could not call it. The two versions are one API under two
// package names (proto/grpc/reflection/); one implementation serves both.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "grpcpp/grpcpp.h"

namespace sph {

// The v1 and v1alpha reflection services, listing `services` (full names, such as
// "sph.v1.SimulationService") and themselves. Aborts (SPH_CHECK) if a service's descriptor is not
// in the generated pool: a service sphd serves must have its generated code linked in.
std::vector<std::unique_ptr<grpc::Service>> make_reflection_services(
    std::vector<std::string> services);

}  // namespace sph

# sph.v1: the API contract. Generated C++ (messages and gRPC stubs) is its own library target,
# sph_proto, linked by the service adapters and by sphctl.
set(SPH_PROTOS sph/v1/scene.proto sph/v1/simulation_service.proto sph/v1/checkpoint.proto)
# The standard health API: sphctl calls it, and sphd links it so that its reflection describes
# gRPC's built-in health service.
set(SPH_HEALTH_PROTOS grpc/health/v1/health.proto)
# The standard reflection API in both its versions, served by sphd (server/app).
set(SPH_REFLECTION_PROTOS grpc/reflection/v1/reflection.proto
                          grpc/reflection/v1alpha/reflection.proto)
set(SPH_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${SPH_PROTO_OUT})

find_program(SPH_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
set(gen_srcs)
foreach(proto ${SPH_PROTOS} ${SPH_HEALTH_PROTOS} ${SPH_REFLECTION_PROTOS})
  string(REGEX REPLACE "\\.proto$" "" base ${proto})
  set(outs ${SPH_PROTO_OUT}/${base}.pb.cc ${SPH_PROTO_OUT}/${base}.pb.h
           ${SPH_PROTO_OUT}/${base}.grpc.pb.cc ${SPH_PROTO_OUT}/${base}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outs}
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${SPH_PROTO_OUT}
      --grpc_out=${SPH_PROTO_OUT}
      --plugin=protoc-gen-grpc=${SPH_GRPC_CPP_PLUGIN}
      ${CMAKE_CURRENT_SOURCE_DIR}/${proto}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${proto}
    COMMENT "protoc ${proto}"
    VERBATIM)
  if(proto IN_LIST SPH_HEALTH_PROTOS)
    list(APPEND health_srcs ${SPH_PROTO_OUT}/${base}.pb.cc ${SPH_PROTO_OUT}/${base}.grpc.pb.cc)
  elseif(proto IN_LIST SPH_REFLECTION_PROTOS)
    list(APPEND reflection_srcs ${SPH_PROTO_OUT}/${base}.pb.cc ${SPH_PROTO_OUT}/${base}.grpc.pb.cc)
  else()
    list(APPEND gen_srcs ${SPH_PROTO_OUT}/${base}.pb.cc ${SPH_PROTO_OUT}/${base}.grpc.pb.cc)
  endif()
endforeach()

add_library(sph_proto ${gen_srcs})
target_include_directories(sph_proto PUBLIC ${SPH_PROTO_OUT})
target_link_libraries(sph_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

add_library(sph_health_proto ${health_srcs})
target_include_directories(sph_health_proto PUBLIC ${SPH_PROTO_OUT})
target_link_libraries(sph_health_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

add_library(sph_reflection_proto ${reflection_srcs})
target_include_directories(sph_reflection_proto PUBLIC ${SPH_PROTO_OUT})
target_link_libraries(sph_reflection_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

# The .proto files, for clients in other languages (tests generate Python stubs from them).
set(SPH_PROTO_DIR ${CMAKE_CURRENT_SOURCE_DIR} CACHE INTERNAL "sph.v1 proto root")

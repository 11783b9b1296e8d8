# The service layer: sessions, workers, frame fan-out and encoding, and the gRPC adapter.
find_package(ZLIB REQUIRED)

add_library(sph_service
  call_signals.cc
  checkpoint.cc
  checkpoint_chunks.cc
  checkpoint_upload.cc
  frame_encoder.cc
  frame_hub.cc
  frame_stream.cc
  frame_surface.cc
  memory_estimate.cc
  state_store.cc
  probe_log.cc
  session.cc
  session_manager.cc
  simulation_service.cc
  step_pool.cc
  step_session.cc
)
sph_target_defaults(sph_service)
target_link_libraries(sph_service PUBLIC sph_engine sph_convert sph_proto sph_surface gRPC::grpc++ PRIVATE spdlog::spdlog ZLIB::ZLIB)

include(GoogleTest)
sph_add_test(frame_encoder_test SOURCES frame_encoder_test.cc LIBS sph_service LABELS unit)
# Many threads on the session manager, sessions, frame fan-out, step pool and RPC handlers
# (the ThreadSanitizer build runs these: .ci/hardening.sh).
sph_add_test(service_concurrency_test SOURCES concurrency_test.cc LIBS sph_service LABELS unit)
sph_add_test(checkpoint_test SOURCES checkpoint_test.cc LIBS sph_service sph_scenes LABELS unit)
sph_add_test(probe_log_test SOURCES probe_log_test.cc LIBS sph_service LABELS unit)
sph_add_test(step_session_test SOURCES step_session_test.cc LIBS sph_service sph_scenes LABELS unit)
sph_add_test(frame_stream_test SOURCES frame_stream_test.cc LIBS sph_service sph_scenes LABELS unit)
sph_add_test(checkpoint_chunks_test SOURCES checkpoint_chunks_test.cc LIBS sph_service sph_scenes
             LABELS unit)
sph_add_test(checkpoint_upload_test SOURCES checkpoint_upload_test.cc LIBS sph_service sph_scenes
             LABELS unit)
# The state directory (sphd --state_dir) on real file systems, full and read-only ones included.
sph_add_test(state_store_test SOURCES state_store_test.cc LIBS sph_service LABELS unit)
# Sessions in a state directory through the SessionManager: restored as themselves; many threads;
# failed writes' log lines rate-limited (read from a spdlog sink).
sph_add_test(durable_sessions_test SOURCES durable_sessions_test.cc
             LIBS sph_service sph_scenes spdlog::spdlog LABELS unit)
# A frame's surface: requests checked, reconstructed from the fluid rows, encoded in each
# encoding and read back by sphctl's decoder.
sph_add_test(frame_surface_test SOURCES frame_surface_test.cc LIBS sph_service sph_client_core
             LABELS unit)

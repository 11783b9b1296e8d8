include(GoogleTest)
sph_add_test(frame_decoder_test SOURCES frame_decoder_test.cc LIBS sph_client_core sph_service LABELS unit)

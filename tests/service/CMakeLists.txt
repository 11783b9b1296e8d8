include(GoogleTest)
sph_add_test(scene_convert_test SOURCES scene_convert_test.cc LIBS sph_service sph_scenes LABELS unit)
sph_add_test(frame_encoder_test SOURCES frame_encoder_test.cc LIBS sph_service LABELS unit)

include(GoogleTest)
sph_add_test(convert_test SOURCES convert_test.cc LIBS sph_convert sph_scenes LABELS unit)

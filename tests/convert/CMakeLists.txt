include(GoogleTest)
sph_add_test(convert_test SOURCES convert_test.cc LIBS sph_convert sph_scenes LABELS unit)
# docs/scene_reference.md is what sph_scene_reference writes from the code.
add_test(NAME scene_reference_up_to_date
         COMMAND sh -c "\"$0\" | diff -u \"$1\" - || { echo 'docs/scene_reference.md is stale: build/bin/sph_scene_reference > docs/scene_reference.md'; exit 1; }"
                 $<TARGET_FILE:sph_scene_reference> ${PROJECT_SOURCE_DIR}/docs/scene_reference.md)
set_tests_properties(scene_reference_up_to_date PROPERTIES LABELS unit TIMEOUT 60)

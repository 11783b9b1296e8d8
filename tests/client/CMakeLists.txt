include(GoogleTest)
sph_add_test(frame_decoder_test SOURCES frame_decoder_test.cc LIBS sph_client_core sph_service LABELS unit)
sph_add_test(scene_files_test SOURCES scene_files_test.cc LIBS sph_convert sph_scenes sph_engine LABELS unit)
target_compile_definitions(scene_files_test PRIVATE SPH_SCENES_DIR="${PROJECT_SOURCE_DIR}/scenes")
sph_add_test(output_test SOURCES output_test.cc LIBS sph_client_output LABELS unit)
sph_add_test(probe_samples_test SOURCES probe_samples_test.cc LIBS sph_client_core LABELS unit)
sph_add_test(json_text_test SOURCES json_text_test.cc LIBS sph_client_core LABELS unit)
add_executable(write_sample_frames write_sample_frames.cc)
sph_target_defaults(write_sample_frames)
target_link_libraries(write_sample_frames PRIVATE sph_client_output)
add_test(NAME vtk_readback_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/vtk_readback_test.py $<TARGET_FILE:write_sample_frames>)
set_tests_properties(vtk_readback_test PROPERTIES LABELS unit TIMEOUT 120)
# client/migrate_scene.py: the old example scenes (legacy_scenes/, from 740c6e8) migrate to
# scenes/, the mappings one by one, the current layout unchanged, unknown fields named.
add_test(NAME migrate_scene_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/migrate_scene_test.py ${PROJECT_SOURCE_DIR})
set_tests_properties(migrate_scene_test PROPERTIES LABELS unit TIMEOUT 120)
# The live view's frame message (client/view/view_frame.h).
sph_add_test(view_frame_test SOURCES view_frame_test.cc LIBS sph_view_frame LABELS unit)

include(GoogleTest)
sph_add_test(hydrostatic_test SOURCES hydrostatic_test.cc LIBS sph_engine sph_scenes LABELS physics)
sph_add_test(check_test SOURCES check_test.cc LIBS sph_engine LABELS unit)
sph_add_test(kernels_test SOURCES kernels_test.cc LIBS sph_engine LABELS unit)
sph_add_test(state_memory_test SOURCES state_memory_test.cc LIBS sph_engine sph_scenes
             LABELS unit)
sph_add_test(neighbor_grid_test SOURCES neighbor_grid_test.cc LIBS sph_engine LABELS unit)
sph_add_test(neighbor_list_test SOURCES neighbor_list_test.cc LIBS sph_engine LABELS unit)
sph_add_test(neighbor_search_test SOURCES neighbor_search_test.cc LIBS sph_engine sph_scenes
             LABELS unit)
sph_add_test(compile_scene_test SOURCES compile_scene_test.cc LIBS sph_engine LABELS unit)
sph_add_test(momentum_test SOURCES momentum_test.cc LIBS sph_engine LABELS physics)
sph_add_test(dam_break_test SOURCES dam_break_test.cc LIBS sph_engine sph_scenes LABELS physics)
sph_add_test(determinism_test SOURCES determinism_test.cc LIBS sph_engine sph_scenes LABELS physics)
sph_add_test(engine_concurrency_test SOURCES concurrency_test.cc LIBS sph_engine sph_scenes
             LABELS physics)
sph_add_test(monitor_test SOURCES monitor_test.cc LIBS sph_engine sph_scenes LABELS physics)
sph_add_test(taylor_green_test SOURCES taylor_green_test.cc LIBS sph_engine LABELS physics)
sph_add_test(density_methods_test SOURCES density_methods_test.cc LIBS sph_engine sph_scenes LABELS physics)
sph_add_test(stability_test SOURCES stability_test.cc LIBS sph_engine LABELS physics)
sph_add_test(time_step_test SOURCES time_step_test.cc LIBS sph_engine LABELS unit)
sph_add_test(probes_test SOURCES probes_test.cc LIBS sph_engine sph_scenes LABELS physics)
sph_add_test(solid_pressure_test SOURCES solid_pressure_test.cc LIBS sph_engine sph_scenes
             LABELS physics)

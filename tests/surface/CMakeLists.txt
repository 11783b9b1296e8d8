include(GoogleTest)
# Volumes, distances to the exact shapes, closedness and thread-count independence of the
# reconstructed surfaces (3D meshes and 2D polylines).
sph_add_test(surface_test SOURCES surface_test.cc LIBS sph_surface LABELS unit)

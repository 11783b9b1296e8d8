add_subdirectory(engine)
add_subdirectory(scenes)
add_subdirectory(app)

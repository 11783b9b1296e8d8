add_subdirectory(engine)
add_subdirectory(scenes)
add_subdirectory(service)
add_subdirectory(app)

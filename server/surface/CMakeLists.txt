# The fluid's surface from its particles (OpenVDB). The one target that includes OpenVDB's
# headers: they are slow to compile, and nothing else needs them.
#
# Debian's FindOpenVDB.cmake also asks for Boost.Iostreams' CMake files, which libopenvdb-dev
# does not pull in and this target does not use (OpenVDB's file I/O); so the library is found
# directly: its header, libopenvdb, and TBB and Imath (the packages libopenvdb-dev depends on).
find_path(SPH_OPENVDB_INCLUDE_DIR openvdb/openvdb.h REQUIRED)
find_library(SPH_OPENVDB_LIBRARY openvdb REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(Imath CONFIG REQUIRED)

add_library(sph_surface surface.cc)
sph_target_defaults(sph_surface)
target_include_directories(sph_surface SYSTEM PRIVATE ${SPH_OPENVDB_INCLUDE_DIR})
target_link_libraries(sph_surface PUBLIC absl::status absl::statusor
                      PRIVATE ${SPH_OPENVDB_LIBRARY} TBB::tbb Imath::Imath absl::str_format)
# UBSan's alignment check fires inside TBB's headers as OpenVDB instantiates them here
# (concurrent_hash_map's iterator casts its sentinel 0x3 to a node pointer, reached from
# Tree::clearAllAccessors in ParticlesToLevelSet::finalize): not this project's code, so the
# sanitizer build checks everything else of UB here but not alignment.
if(SPH_SANITIZE MATCHES "undefined")
  target_compile_options(sph_surface PRIVATE -fno-sanitize=alignment)
endif()

# sphctl view: the live view's web server (civetweb), its frame message, and the page with
# three.js embedded at build time.

find_package(Threads REQUIRED)
# Debian's civetweb ships a CMake package that also imports the `civetweb` program (another
# package), so find the header and the library themselves.
find_path(SPH_CIVETWEB_INCLUDE_DIR civetweb.h)
find_library(SPH_CIVETWEB_LIBRARY civetweb)
if(NOT SPH_CIVETWEB_INCLUDE_DIR OR NOT SPH_CIVETWEB_LIBRARY)
  message(FATAL_ERROR "civetweb not found: install libcivetweb-dev (deploy/install_deps.sh)")
endif()

# URL|type (html, js, text)|file for each embedded asset.
set(three ${PROJECT_SOURCE_DIR}/third_party/three)
set(assets
    "/index.html|html|${CMAKE_CURRENT_SOURCE_DIR}/assets/index.html"
    "/view.js|js|${CMAKE_CURRENT_SOURCE_DIR}/assets/view.js"
    "/three/three.module.min.js|js|${three}/three.module.min.js"
    "/three/three.core.min.js|js|${three}/three.core.min.js"
    "/three/addons/controls/OrbitControls.js|js|${three}/addons/controls/OrbitControls.js"
    "/three/LICENSE|text|${three}/LICENSE")
set(asset_files "")
foreach(a IN LISTS assets)
  string(REGEX REPLACE "^.*\\|" "" f "${a}")
  list(APPEND asset_files "${f}")
endforeach()
set(generated ${CMAKE_CURRENT_BINARY_DIR}/view_assets_data.cc)
string(JOIN "@@" assets_arg ${assets})  # (a list would not survive the command line)
add_custom_command(
  OUTPUT ${generated}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${generated} "-DASSETS=${assets_arg}" -P
          ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${asset_files} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "Embedding the live view's page and three.js"
  VERBATIM)

add_library(sph_view_frame view_frame.cc)
sph_target_defaults(sph_view_frame)
target_link_libraries(sph_view_frame PUBLIC sph_client_core absl::status absl::statusor absl::strings)

add_library(sph_view_server view_server.cc ${generated})
sph_target_defaults(sph_view_server)
target_include_directories(sph_view_server PRIVATE ${SPH_CIVETWEB_INCLUDE_DIR})
target_link_libraries(sph_view_server PUBLIC absl::status absl::statusor absl::strings
                                      PRIVATE ${SPH_CIVETWEB_LIBRARY} Threads::Threads)

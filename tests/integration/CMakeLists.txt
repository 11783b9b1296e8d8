# Integration tests: the real sphd binary on a loopback port, driven over gRPC.
include(GoogleTest)
foreach(t service_test streaming_test probe_service_test checkpoint_service_test)
  sph_add_test(${t} SOURCES ${t}.cc LIBS sph_client_core sph_service sph_scenes LABELS integration
               TIMEOUT 300)
  target_compile_definitions(${t} PRIVATE SPHD_BINARY="$<TARGET_FILE:sphd>")
  add_dependencies(${t} sphd)
endforeach()
# Sessions that survive a restart (--state_dir): kill -9, SIGTERM under load, faults, the lock.
sph_add_test(durable_service_test SOURCES durable_service_test.cc
             LIBS sph_client_core sph_service sph_scenes sph_health_proto LABELS integration
             TIMEOUT 300)
target_compile_definitions(durable_service_test PRIVATE SPHD_BINARY="$<TARGET_FILE:sphd>")
add_dependencies(durable_service_test sphd)

# A Python client generated from the protos runs a scene end to end.
add_test(NAME python_client_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python_client_test.py
                 $<TARGET_FILE:sphd> ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(python_client_test PROPERTIES LABELS integration TIMEOUT 120)

# sphctl against the real sphd: every command, --json, frames read back with VTK.
add_test(NAME sphctl_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sphctl_test.py
                 $<TARGET_FILE:sphd> $<TARGET_FILE:sphctl> ${PROJECT_SOURCE_DIR}/scenes)
set_tests_properties(sphctl_test PROPERTIES LABELS integration TIMEOUT 600)

# sphctl against a server whose replies contradict themselves: refused, never a crash.
add_test(NAME hostile_server_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/hostile_server_test.py
                 $<TARGET_FILE:sphctl> ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(hostile_server_test PROPERTIES LABELS integration TIMEOUT 300)
# sphctl checkpoint, restore and fork against the real sphd (a restart in the middle of a run),
# the checkpoint file read back from its documented format.
add_test(NAME sphctl_checkpoint_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sphctl_checkpoint_test.py
                 $<TARGET_FILE:sphd> $<TARGET_FILE:sphctl> ${PROJECT_SOURCE_DIR}/scenes
                 ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(sphctl_checkpoint_test PROPERTIES LABELS integration TIMEOUT 300)
# sphctl stream --resume across a kill -9 and a SIGTERM of sphd --state_dir: the frames it leaves
# are those of a stream that never stopped, byte for byte.
add_test(NAME sphctl_resume_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sphctl_resume_test.py
                 $<TARGET_FILE:sphd> $<TARGET_FILE:sphctl> ${PROJECT_SOURCE_DIR}/scenes)
set_tests_properties(sphctl_resume_test PROPERTIES LABELS integration TIMEOUT 300)

# Reflection, v1 and v1alpha, against the real sphd: a Python client with no .proto files builds
# its messages from reflection and calls health, ListSessions and CreateSession; the same with
# `buf curl` (npm's @bufbuild/buf) where SPH_BUF_PROGRAM finds it, else reported as skipped.
find_program(SPH_BUF_PROGRAM buf DOC "buf (npm @bufbuild/buf), for reflection_buf_test")
add_test(NAME reflection_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/reflection_test.py python
                 $<TARGET_FILE:sphd> ${PROJECT_SOURCE_DIR}/scenes)
add_test(NAME reflection_buf_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/reflection_test.py buf
                 $<TARGET_FILE:sphd> ${PROJECT_SOURCE_DIR}/scenes "${SPH_BUF_PROGRAM}")
set_tests_properties(reflection_test reflection_buf_test PROPERTIES LABELS integration TIMEOUT 120)
set_tests_properties(reflection_buf_test PROPERTIES SKIP_RETURN_CODE 77)

# sphclient (client/python), pip-installed offline, against the real sphd: every encoding, probes,
# errors with status and field, checkpoint and fork, TLS and token, the plot helper, the README's
# quick start and the example client.
add_test(NAME sphclient_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sphclient_test.py
                 $<TARGET_FILE:sphd> ${PROJECT_SOURCE_DIR})
set_tests_properties(sphclient_test PROPERTIES LABELS integration TIMEOUT 600)

# sphctl view against the real sphd: the page and assets over HTTP, frames over the WebSocket
# checked against the scene, latest-only delivery with a stalled browser, the controls, errors.
add_test(NAME sphctl_view_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sphctl_view_test.py
                 $<TARGET_FILE:sphd> $<TARGET_FILE:sphctl> ${PROJECT_SOURCE_DIR}/scenes
                 ${PROJECT_SOURCE_DIR}/third_party/three)
set_tests_properties(sphctl_view_test PROPERTIES LABELS integration TIMEOUT 300)
# sphctl view in a real browser: headless Chromium (software WebGL) draws a 2D and a 3D session;
# the page's pixel statistics, screenshots, the PNG and Pause buttons. Skipped without chromium
# (deploy/install_deps.sh test installs it); screenshots left in the build folder.
add_test(NAME sphctl_view_browser_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sphctl_view_browser_test.py
                 $<TARGET_FILE:sphd> $<TARGET_FILE:sphctl> ${PROJECT_SOURCE_DIR}/scenes
                 ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(sphctl_view_browser_test PROPERTIES LABELS integration TIMEOUT 300
                                                         SKIP_RETURN_CODE 77)
# Surfaces (sphctl --surface, --surface-only, snapshot) against the real sphd: the 2D elliptical
# drop's polylines and a 3D cube's meshes read back by VTK's readers, volumes, closedness.
add_test(NAME sphctl_surface_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sphctl_surface_test.py
                 $<TARGET_FILE:sphd> $<TARGET_FILE:sphctl> ${PROJECT_SOURCE_DIR}/scenes
                 ${PROJECT_SOURCE_DIR}/validation/refdata/elliptical_drop_monaghan1994.csv)
set_tests_properties(sphctl_surface_test PROPERTIES LABELS integration TIMEOUT 300)
# Surfaces through sphclient against the real sphd, compared with sphctl's files of the same
# state; a mutation fuzz of the Python decoder on real surface frames.
add_test(NAME sphclient_surface_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sphclient_surface_test.py
                 $<TARGET_FILE:sphd> $<TARGET_FILE:sphctl> ${PROJECT_SOURCE_DIR})
set_tests_properties(sphclient_surface_test PROPERTIES LABELS integration TIMEOUT 300)

add_executable(sphctl main.cc)
sph_target_defaults(sphctl)

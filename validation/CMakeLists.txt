# The validation suite's quick mode as a test: the reference cases and the stability matrix run
# through the real sphd, and the test fails when the server crashes, a run hangs or returns NaN,
# or an error metric passes its bound in bounds_quick.json (about 1.4x what was measured).
# About 3 minutes on 2 cores; leave it out with `ctest -LE validation`.
add_test(NAME validation_quick
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/run_validation.py
                 --sphd $<TARGET_FILE:sphd> --out ${CMAKE_CURRENT_BINARY_DIR}/quick --quick
                 --bounds ${CMAKE_CURRENT_SOURCE_DIR}/bounds_quick.json)
set_tests_properties(validation_quick PROPERTIES LABELS validation TIMEOUT 900)

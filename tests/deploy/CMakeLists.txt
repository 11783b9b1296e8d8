# The container and deployment files (deploy/Dockerfile, docker-compose.yml, k8s/) against the
# real sphd and sphctl: flags, port, secrets and probes they name exist and agree; sphd starts
# with each one's flags and secret files and answers its probes. .ci/container.sh runs the image.
add_test(NAME check_deploy_yaml
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_deploy_yaml.py
                 $<TARGET_FILE:sphd> $<TARGET_FILE:sphctl> ${PROJECT_SOURCE_DIR})
set_tests_properties(check_deploy_yaml PROPERTIES LABELS deploy TIMEOUT 120)

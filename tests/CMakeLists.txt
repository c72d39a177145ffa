# Unit tests: every tests/unit/test_*.c is one ctest program (label unit), linked with the
# libraries; it prints "N passed, M failed" and exits non-zero on any failure.
file(GLOB VSM_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_*.c)
foreach(src ${VSM_UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/unit)
  target_link_libraries(${name} PRIVATE vsm_core)
  if(name MATCHES "^test_(bus|codec)")
    target_link_libraries(${name} PRIVATE vsm_transport)
    target_include_directories(${name} PRIVATE ${CMAKE_BINARY_DIR}/generated) # vsm_loopback_xml.h
  endif()
  if(name MATCHES "^test_coord")
    target_link_libraries(${name} PRIVATE vsm_coordinator)
  endif()
  add_test(NAME unit.${name} COMMAND ${name})
  set_tests_properties(unit.${name} PROPERTIES LABELS unit TIMEOUT 60
    ENVIRONMENT "VSM_SOURCE_DIR=${CMAKE_SOURCE_DIR};VSM_BUILD_DIR=${CMAKE_BINARY_DIR}")
endforeach()

# The fuzz seeds that are the repository's own inputs (cases/*.m and tests/data/grid/*.m;
# scenarios/*.json and tests/data/scenarios/*.json: the globs run_fuzz.sh seeds from) are not
# kept a second time under tests/data/fuzz: the build copies them into fuzz-seeds/case and
# fuzz-seeds/scenario, which test_fuzz_case_regress and test_fuzz_regress replay beside the
# kept corpus. The directories are made afresh, so a removed input goes too.
file(GLOB VSM_FUZZ_CASE_SEEDS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/cases/*.m
     ${CMAKE_SOURCE_DIR}/tests/data/grid/*.m)
file(GLOB VSM_FUZZ_SCENARIO_SEEDS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/scenarios/*.json
     ${CMAKE_SOURCE_DIR}/tests/data/scenarios/*.json)
set(VSM_FUZZ_SEEDS ${CMAKE_BINARY_DIR}/fuzz-seeds)
add_custom_command(OUTPUT ${VSM_FUZZ_SEEDS}/stamp
  COMMAND ${CMAKE_COMMAND} -E remove_directory ${VSM_FUZZ_SEEDS}/case
  COMMAND ${CMAKE_COMMAND} -E remove_directory ${VSM_FUZZ_SEEDS}/scenario
  COMMAND ${CMAKE_COMMAND} -E make_directory ${VSM_FUZZ_SEEDS}/case ${VSM_FUZZ_SEEDS}/scenario
  COMMAND ${CMAKE_COMMAND} -E copy ${VSM_FUZZ_CASE_SEEDS} ${VSM_FUZZ_SEEDS}/case
  COMMAND ${CMAKE_COMMAND} -E copy ${VSM_FUZZ_SCENARIO_SEEDS} ${VSM_FUZZ_SEEDS}/scenario
  COMMAND ${CMAKE_COMMAND} -E touch ${VSM_FUZZ_SEEDS}/stamp
  DEPENDS ${VSM_FUZZ_CASE_SEEDS} ${VSM_FUZZ_SCENARIO_SEEDS}
  COMMENT "Copying the cases and scenarios into fuzz-seeds/")
add_custom_target(vsm_fuzz_seeds ALL DEPENDS ${VSM_FUZZ_SEEDS}/stamp)
add_dependencies(test_fuzz_regress vsm_fuzz_seeds)
add_dependencies(test_fuzz_case_regress vsm_fuzz_seeds)

# security_probe: DDS reader and loopback capture for test_security.sh (docs/security.md).
add_executable(security_probe integration/security_probe.c)
target_include_directories(security_probe PRIVATE ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(security_probe PRIVATE vsm_transport CycloneDDS::ddsc) # vsm_transport holds the IDL code
add_dependencies(security_probe vsm_transport) # generates vsm_loopback_xml.h
set_target_properties(security_probe PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

# fastdds_trace_reader: a Fast DDS client for test_fastdds.sh, built here when Fast DDS and
# fastddsgen are installed at configure time (otherwise the test builds tests/foreign itself).
find_package(fastrtps QUIET)
find_program(VSM_FASTDDSGEN fastddsgen)
if(fastrtps_FOUND AND VSM_FASTDDSGEN)
  add_subdirectory(foreign)
endif()

add_executable(rogue integration/rogue.c)
target_link_libraries(rogue PRIVATE vsm_transport)
set_target_properties(rogue PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

# Integration tests: every tests/integration/test_*.sh runs the real launch scripts against
# the built binaries (label integration). Each gets its own DDS domain, so ctest -j2 is safe.
# The domains run from VSM_TEST_DOMAIN_BASE + 1 up, one per test in alphabetical order: two
# checkouts whose suites run side by side on one machine set different bases (40 apart).
set(VSM_TEST_DOMAIN_BASE 40 CACHE STRING "one below the DDS domain of the first integration test")
file(GLOB VSM_INTEGRATION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_*.sh)
set(domain ${VSM_TEST_DOMAIN_BASE})
# ctest's limit per integration test: 240 s, twice that in the sanitized build (test_web, the
# longest, took 60-160 s in CI runs, and 233 s in a plain build beside a second running
# suite; the sanitized pass also runs with VSM_TIMEOUT_SCALE=3)
set(VSM_TEST_TIMEOUT 240)
if(VSM_SANITIZE)
  set(VSM_TEST_TIMEOUT 480)
endif()
foreach(src ${VSM_INTEGRATION_TESTS})
  get_filename_component(name ${src} NAME_WE)
  math(EXPR domain "${domain} + 1")
  add_test(NAME integration.${name} COMMAND bash ${src})
  set_tests_properties(integration.${name} PROPERTIES LABELS integration TIMEOUT ${VSM_TEST_TIMEOUT}
    SKIP_RETURN_CODE 77
    ENVIRONMENT "VSM_SOURCE_DIR=${CMAKE_SOURCE_DIR};VSM_BUILD_DIR=${CMAKE_BINARY_DIR};VSM_DOMAIN=${domain}")
endforeach()
# test_scale's runs of 64 and 118 nodes take both cores: beside them (ctest -j2) another test's
# processes were starved past their leases or waits (test_security's secure runs, twice in a
# sanitized pass). It runs alone. So does test_security: ten secure processes handshaking at
# once, sanitized, beside another test's runs, stalled its paced run past the step timeout
# (one node's data missing for 15 s, once in three sanitized passes; not understood yet).
# test_multihost's 150-node runs on three namespace hosts take both cores as test_scale's do.
set_tests_properties(integration.test_scale integration.test_security integration.test_multihost
  PROPERTIES RUN_SERIAL TRUE)

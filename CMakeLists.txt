cmake_minimum_required(VERSION 3.16)
project(vsmsync VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
add_compile_options(-Wall -Wextra -Wpedantic)
add_compile_definitions(_POSIX_C_SOURCE=200809L)

option(VSM_SANITIZE "build with -fsanitize=address,undefined" OFF)
if(VSM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(CycloneDDS REQUIRED)
# GSL from its static archives where the system has them (Debian's libgsl-dev does): a process
# that maps the shared libgsl touches 1.2-1.5 MB of it at load (symbol tables, fault-around),
# counted in the RSS of every exec'd process (the coordinator's, bench/README.md "Memory"),
# although it calls a few solvers. -DVSM_GSL_STATIC=OFF links the shared library.
option(VSM_GSL_STATIC "link GSL's static archives when they exist" ON)
if(VSM_GSL_STATIC AND NOT GSL_LIBRARY)
  find_library(VSM_GSL_ARCHIVE NAMES libgsl.a)
  find_library(VSM_GSLCBLAS_ARCHIVE NAMES libgslcblas.a)
  if(VSM_GSL_ARCHIVE AND VSM_GSLCBLAS_ARCHIVE)
    set(GSL_LIBRARY ${VSM_GSL_ARCHIVE} CACHE FILEPATH "GSL library (static)")
    set(GSL_CBLAS_LIBRARY ${VSM_GSLCBLAS_ARCHIVE} CACHE FILEPATH "GSL CBLAS library (static)")
    set(GSL_LIBRARY_DEBUG ${VSM_GSL_ARCHIVE} CACHE FILEPATH "GSL library (static)")
    set(GSL_CBLAS_LIBRARY_DEBUG ${VSM_GSLCBLAS_ARCHIVE} CACHE FILEPATH "GSL CBLAS library (static)")
  endif()
endif()
find_package(GSL REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(CJSON REQUIRED IMPORTED_TARGET libcjson)

# --- numerics: the equations; libm + GSL only, no DDS, no I/O -------------------------------
add_library(vsm_numerics STATIC
  numerics/vsm_status.c numerics/vsm_model.c numerics/vsm_law.c numerics/vsm_law_vsm.c
  numerics/vsm_law_droop.c numerics/vsm_law_dvoc.c numerics/vsm_law_sg.c numerics/vsm_rk4.c numerics/vsm_rk4_region.c numerics/vsm_exchange.c numerics/vsm_network.c
  numerics/vsm_equilibrium.c numerics/vsm_metrics.c numerics/vsm_delay.c
  numerics/vsm_bisect.c numerics/vsm_histo.c numerics/vsm_analysis.c numerics/vsm_grid.c)
target_include_directories(vsm_numerics PUBLIC numerics)
target_link_libraries(vsm_numerics PUBLIC GSL::gsl m)

# --- core: scenario files, outputs, logging, flags (no DDS) ----------------------------------
add_library(vsm_core STATIC
  core/vsm_scenario.c core/vsm_recorder.c core/vsm_log.c core/vsm_cli.c core/vsm_plan.c
  core/vsm_refsim.c core/vsm_events.c core/vsm_matpower.c core/vsm_dyn.c core/vsm_case.c
  core/vsm_place.c core/vsm_file.c core/vsm_run.c core/vsm_ports.c core/vsm_outlock.c
  core/vsm_stepcheck.c core/vsm_jsonout.c core/vsm_ids.c)
target_include_directories(vsm_core PUBLIC core)
target_link_libraries(vsm_core PUBLIC vsm_numerics PkgConfig::CJSON)

# --- transport: the only code that sees dds/dds.h -------------------------------------------
# NO_TYPE_INFO: the topics carry no XTypes type information in discovery (idlc -t), so they
# match by type name, as Fast DDS and a reader generated with type information both do; every
# peer kept a copy of each endpoint's, 0.5 MB of a 54-node coordinator (bench/README.md)
idlc_generate(TARGET vsm_idl FILES idl/vsm.idl WARNINGS no-implicit-extensibility NO_TYPE_INFO)
set(LOOPBACK_XML ${CMAKE_SOURCE_DIR}/launch_scripts/cyclonedds-loopback.xml)
set(LOOPBACK_H ${CMAKE_BINARY_DIR}/generated/vsm_loopback_xml.h)
add_custom_command(OUTPUT ${LOOPBACK_H}
  COMMAND ${CMAKE_COMMAND} -DIN=${LOOPBACK_XML} -DOUT=${LOOPBACK_H} -DNAME=vsm_loopback_xml
          -P ${CMAKE_SOURCE_DIR}/cmake/embed_text.cmake
  DEPENDS ${LOOPBACK_XML} ${CMAKE_SOURCE_DIR}/cmake/embed_text.cmake)
add_library(vsm_transport STATIC transport/vsm_bus.c transport/vsm_codec.c ${LOOPBACK_H})
# The IDL's generated sources are compiled into vsm_transport (PRIVATE), so they do not travel
# as interface sources to targets in other directories (which cannot see they are generated);
# consumers get the generated header's directory instead.
target_include_directories(vsm_transport PUBLIC transport ${CMAKE_CURRENT_BINARY_DIR}
                           PRIVATE ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(vsm_transport PRIVATE vsm_idl PUBLIC vsm_core CycloneDDS::ddsc)

# --- programs -------------------------------------------------------------------------------
# the relay (vsm-relay, and vsm-node's spawner forks it beside the nodes: nodes/vsm_spawn.h)
add_library(vsm_relay STATIC relay/vsm_relay.c relay/vsm_relay_bridge.c relay/vsm_relay_cli.c
            relay/vsm_relay_half.c)
target_include_directories(vsm_relay PUBLIC relay)
target_link_libraries(vsm_relay PUBLIC vsm_transport)
add_executable(vsm-relay relay/vsm_relay_main.c)
target_link_libraries(vsm-relay PRIVATE vsm_relay)

# the coordinator (vsm-coordinator, and vsm-node's spawner forks it too: nodes/vsm_spawn.h)
add_library(vsm_coordinator STATIC coordinator/vsm_coord_cli.c coordinator/vsm_coord.c
  coordinator/vsm_coord_runid.c coordinator/vsm_coord_handshake.c coordinator/vsm_coord_clock.c
  coordinator/vsm_coord_collect.c coordinator/vsm_coord_requests.c coordinator/vsm_coord_audit.c
  coordinator/vsm_coord_status.c coordinator/vsm_coord_summary.c)
target_include_directories(vsm_coordinator PUBLIC coordinator)
target_link_libraries(vsm_coordinator PUBLIC vsm_transport)
add_executable(vsm-coordinator coordinator/vsm_coordinator_main.c)
target_link_libraries(vsm-coordinator PRIVATE vsm_coordinator)

add_executable(vsm-node nodes/vsm_node_main.c nodes/vsm_node.c nodes/vsm_node_config.c
  nodes/vsm_node_rings.c nodes/vsm_node_lockstep.c nodes/vsm_node_writes.c
  nodes/vsm_node_supervise.c nodes/vsm_spawn.c)
target_include_directories(vsm-node PRIVATE nodes)
target_link_libraries(vsm-node PRIVATE vsm_transport vsm_relay vsm_coordinator)

add_executable(vsm-reference tools/vsm_reference.c)
target_link_libraries(vsm-reference PRIVATE vsm_core)
add_executable(vsm-compare tools/vsm_compare.c)
target_link_libraries(vsm-compare PRIVATE vsm_core)
# run discovery shared by vsm-inject and vsm-monitor
add_library(vsm_runfind STATIC tools/vsm_runfind.c)
target_link_libraries(vsm_runfind PUBLIC vsm_transport)
add_executable(vsm-inject tools/vsm_inject.c)
target_link_libraries(vsm-inject PRIVATE vsm_runfind)
add_executable(vsm-monitor tools/vsm_monitor.c)
target_link_libraries(vsm-monitor PRIVATE vsm_runfind)
# vsm-web: the page, its script and style sheet compiled in (no file to install, no CDN)
pkg_check_modules(MHD REQUIRED IMPORTED_TARGET libmicrohttpd)
set(WEB_ASSETS)
foreach(asset index.html app.js style.css)
  string(REPLACE "." "_" aname "web_${asset}")
  set(aout ${CMAKE_BINARY_DIR}/generated/${aname}.h)
  add_custom_command(OUTPUT ${aout}
    COMMAND ${CMAKE_COMMAND} -DIN=${CMAKE_SOURCE_DIR}/tools/web/${asset} -DOUT=${aout} -DNAME=${aname}
            -P ${CMAKE_SOURCE_DIR}/cmake/embed_bytes.cmake
    DEPENDS ${CMAKE_SOURCE_DIR}/tools/web/${asset} ${CMAKE_SOURCE_DIR}/cmake/embed_bytes.cmake)
  list(APPEND WEB_ASSETS ${aout})
endforeach()
find_package(Threads REQUIRED)
add_executable(vsm-web tools/vsm_web.c ${WEB_ASSETS})
target_include_directories(vsm-web PRIVATE ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(vsm-web PRIVATE vsm_runfind PkgConfig::MHD Threads::Threads)
add_executable(vsm-analyze tools/vsm_analyze.c)
target_link_libraries(vsm-analyze PRIVATE vsm_core)
add_executable(vsm-scenario tools/vsm_scenario.c)
target_link_libraries(vsm-scenario PRIVATE vsm_core)
add_executable(vsm-report tools/vsm_report.c)
target_link_libraries(vsm-report PRIVATE vsm_core)
add_executable(vsm-ports tools/vsm_ports.c)
target_link_libraries(vsm-ports PRIVATE vsm_core)
add_executable(vsm-grid tools/vsm_grid.c)
target_link_libraries(vsm-grid PRIVATE vsm_core)
# the one JSON reader of the launch scripts and the tests
add_executable(vsm-json tools/vsm_json.c)
target_link_libraries(vsm-json PRIVATE vsm_core)
# the metrics of a finished run that summary.json does not hold (the studies' tables)
add_executable(vsm-metrics tools/vsm_metrics.c)
target_link_libraries(vsm-metrics PRIVATE vsm_core)
# the decisions of delay_sweep.sh --critical (the bisection for the critical delay)
add_executable(vsm-bisect tools/vsm_bisect.c)
target_link_libraries(vsm-bisect PRIVATE vsm_core)

# --- benchmarks (bench/README.md) ----------------------------------------------------------
add_executable(vsm-ring-floor bench/ring_floor.c)
target_link_libraries(vsm-ring-floor PRIVATE vsm_transport)

# --- tests ----------------------------------------------------------------------------------
include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()

# libFuzzer target over the scenario loader (clang only): tests/fuzz/run_fuzz.sh builds and runs it.
option(VSM_FUZZ "build the libFuzzer target (needs clang)" OFF)
if(VSM_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# The libFuzzer target (see README.md). Included from the top level with
#   option(VSM_FUZZ "build the libFuzzer target tests/fuzz (needs clang)" OFF)
#   if(VSM_FUZZ)
#     add_subdirectory(tests/fuzz)
#   endif()
# It compiles its own copy of the sources it fuzzes, so the instrumentation does not leak into
# vsm_core / vsm_numerics (which the rest of the build links without -fsanitize=fuzzer).
if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "VSM_FUZZ needs clang (configure with -DCMAKE_C_COMPILER=clang)")
endif()

get_filename_component(VSM_FUZZ_SRC ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
set(VSM_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
# the laws (nodes[].type): every numerics/vsm_law*.c, so a new law needs no edit here
file(GLOB VSM_FUZZ_LAWS CONFIGURE_DEPENDS ${VSM_FUZZ_SRC}/numerics/vsm_law*.c)
add_executable(fuzz_scenario
  ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_scenario.c
  ${VSM_FUZZ_SRC}/core/vsm_scenario.c ${VSM_FUZZ_SRC}/core/vsm_plan.c
  ${VSM_FUZZ_SRC}/core/vsm_events.c ${VSM_FUZZ_SRC}/core/vsm_file.c
  ${VSM_FUZZ_SRC}/numerics/vsm_status.c ${VSM_FUZZ_SRC}/numerics/vsm_model.c ${VSM_FUZZ_LAWS}
  ${VSM_FUZZ_SRC}/numerics/vsm_rk4.c ${VSM_FUZZ_SRC}/numerics/vsm_network.c
  ${VSM_FUZZ_SRC}/numerics/vsm_equilibrium.c ${VSM_FUZZ_SRC}/numerics/vsm_metrics.c
  ${VSM_FUZZ_SRC}/numerics/vsm_delay.c ${VSM_FUZZ_SRC}/numerics/vsm_histo.c)
target_include_directories(fuzz_scenario PRIVATE ${VSM_FUZZ_SRC}/core
  ${VSM_FUZZ_SRC}/numerics)
target_compile_options(fuzz_scenario PRIVATE ${VSM_FUZZ_FLAGS})
target_link_options(fuzz_scenario PRIVATE ${VSM_FUZZ_FLAGS})
target_link_libraries(fuzz_scenario PRIVATE PkgConfig::CJSON GSL::gsl m)

# The MATPOWER case reader and the grid reduction (vsm-grid's path).
add_executable(fuzz_case
  ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_case.c
  ${VSM_FUZZ_SRC}/core/vsm_matpower.c ${VSM_FUZZ_SRC}/core/vsm_dyn.c
  ${VSM_FUZZ_SRC}/core/vsm_case.c ${VSM_FUZZ_SRC}/core/vsm_file.c ${VSM_FUZZ_SRC}/numerics/vsm_grid.c
  ${VSM_FUZZ_SRC}/numerics/vsm_status.c)
target_include_directories(fuzz_case PRIVATE ${VSM_FUZZ_SRC}/core ${VSM_FUZZ_SRC}/numerics)
target_compile_options(fuzz_case PRIVATE ${VSM_FUZZ_FLAGS})
target_link_options(fuzz_case PRIVATE ${VSM_FUZZ_FLAGS})
target_link_libraries(fuzz_case PRIVATE GSL::gsl m)

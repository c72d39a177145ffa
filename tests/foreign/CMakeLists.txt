# The Fast DDS reader (fastdds_trace_reader.cpp): a foreign DDS client of a vsmsync run, with
# types that fastddsgen generates from idl/vsm.idl at build time. Built as part of the main
# build when Fast DDS (Debian: libfastrtps-dev) and fastddsgen are there at configure time;
# test_fastdds.sh otherwise builds this directory on its own (cmake -S tests/foreign) once it
# has installed them.
cmake_minimum_required(VERSION 3.16)
if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  project(vsm_foreign LANGUAGES CXX)
  set(VSM_IDL ${CMAKE_CURRENT_SOURCE_DIR}/../../idl/vsm.idl)
  set(VSM_FOREIGN_OUT ${CMAKE_BINARY_DIR})
else()
  enable_language(CXX)
  set(VSM_IDL ${CMAKE_SOURCE_DIR}/idl/vsm.idl)
  set(VSM_FOREIGN_OUT ${CMAKE_BINARY_DIR})
endif()
# a foreign client, not vsmsync's code: none of the project's options (warnings, sanitizers:
# libfastrtps is not instrumented, and its exit-time allocations would fail LeakSanitizer)
set_property(DIRECTORY PROPERTY COMPILE_OPTIONS "")
set_property(DIRECTORY PROPERTY LINK_OPTIONS "")
find_package(fastrtps REQUIRED)
find_package(fastcdr REQUIRED)
find_program(FASTDDSGEN fastddsgen REQUIRED)

set(gen ${CMAKE_CURRENT_BINARY_DIR}/fastdds_types)
set(gen_src ${gen}/vsm.cxx ${gen}/vsmPubSubTypes.cxx)
add_custom_command(
  OUTPUT ${gen_src} ${gen}/vsm.h ${gen}/vsmPubSubTypes.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${gen}
  COMMAND ${FASTDDSGEN} -replace -d ${gen} ${VSM_IDL} > ${gen}/fastddsgen.log
  DEPENDS ${VSM_IDL}
  COMMENT "fastddsgen idl/vsm.idl (C++ types for Fast DDS)")

add_executable(fastdds_trace_reader ${CMAKE_CURRENT_SOURCE_DIR}/fastdds_trace_reader.cpp ${gen_src})
set_target_properties(fastdds_trace_reader PROPERTIES CXX_STANDARD 14 CXX_STANDARD_REQUIRED ON
  RUNTIME_OUTPUT_DIRECTORY ${VSM_FOREIGN_OUT})
target_include_directories(fastdds_trace_reader PRIVATE ${gen})
target_link_libraries(fastdds_trace_reader PRIVATE fastrtps fastcdr)
# generated code is fastddsgen's, not ours: only our source gets the project's warnings
set_source_files_properties(${gen_src} PROPERTIES COMPILE_OPTIONS "-w")
target_compile_options(fastdds_trace_reader PRIVATE -Wall -Wextra)

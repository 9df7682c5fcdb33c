# libFuzzer targets for every reader of outside bytes (fuzz/README.md), opt-in: -DMESHAE_FUZZ=ON with clang, in a
# build directory of its own (scripts/fuzz configures build-fuzz). Each target is also a ctest test, label "fuzz",
# that fuzzes for MESHAE_FUZZ_SECONDS from a copy of its seed corpus and fails when it finds a crash.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang" OR NOT CMAKE_C_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR
    "MESHAE_FUZZ needs clang for libFuzzer (C: ${CMAKE_C_COMPILER_ID}, C++: ${CMAKE_CXX_COMPILER_ID}). Configure a "
    "separate build directory with CC=clang CXX=clang++ (scripts/fuzz does) and install libclang-rt-14-dev.")
endif()
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_LINK_OPTIONS -fsanitize=fuzzer,address,undefined)
check_cxx_source_compiles([[
#include <cstddef>
#include <cstdint>
extern "C" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }
]] MESHAE_CLANG_HAS_LIBFUZZER)
unset(CMAKE_REQUIRED_LINK_OPTIONS)
if(NOT MESHAE_CLANG_HAS_LIBFUZZER)
  message(FATAL_ERROR "${CMAKE_CXX_COMPILER} cannot link -fsanitize=fuzzer,address,undefined: install "
                      "libclang-rt-14-dev (the libFuzzer and sanitizer runtimes of clang 14).")
endif()

set(MESHAE_FUZZ_SECONDS 30 CACHE STRING "Seconds each fuzz target runs under ctest -L fuzz")
set(MESHAE_FUZZ_RSS_LIMIT_MB 2048 CACHE STRING "libFuzzer -rss_limit_mb of the ctest runs")
# A single allocation over this is reported as a crash: no input of a few KB should make a reader allocate that
# much (the hostile-input suites use the same cap, tests/core/mesh/CMakeLists.txt).
set(MESHAE_FUZZ_MALLOC_LIMIT_MB 256 CACHE STRING "libFuzzer -malloc_limit_mb of the ctest runs")

# UB aborts (no recovery) so that libFuzzer records the input; line tables for readable stack traces.
set(meshae_fuzz_flags -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
                      -gline-tables-only)

# The libraries that own the readers are compiled with coverage instrumentation and the sanitizers, so that libFuzzer
# sees their branches and ASan/UBSan check their code. meshae_spectral, which the manifest and weights targets only
# link, stays plain: no reader lives there, and instrumenting it would only slow the build. Users of the instrumented
# libraries must link the sanitizer runtimes, hence the INTERFACE link options; that is all a program without libFuzzer
# needs (the seed writer is one): the sanitizer runtime provides the coverage callbacks.
foreach(lib meshae_common meshae_mesh meshae_nn)
  target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link ${meshae_fuzz_flags})
  target_link_options(${lib} INTERFACE -fsanitize=address,undefined)
endforeach()

set(meshae_fuzz_targets)

# meshae_fuzz_target(NAME SOURCES ... DEPS ... [DEFINITIONS ...] [DICT file] [LEAKS ON|OFF])
# One libFuzzer executable, and its ctest test fuzz.NAME (run_fuzz_target.cmake) on the corpus fuzz/corpus/NAME/ with
# the dictionary fuzz/dict/DICT.
function(meshae_fuzz_target name)
  cmake_parse_arguments(ARG "" "DICT;LEAKS" "SOURCES;DEPS;DEFINITIONS" ${ARGN})
  if(NOT DEFINED ARG_LEAKS)
    set(ARG_LEAKS ON)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${meshae_fuzz_flags} -Wall -Wextra -Wno-unused-parameter)
  target_compile_definitions(${name} PRIVATE ${ARG_DEFINITIONS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})

  set(extra -rss_limit_mb=${MESHAE_FUZZ_RSS_LIMIT_MB} -malloc_limit_mb=${MESHAE_FUZZ_MALLOC_LIMIT_MB} -timeout=10
            -print_final_stats=1)
  if(ARG_DICT)
    list(APPEND extra -dict=${CMAKE_CURRENT_SOURCE_DIR}/dict/${ARG_DICT})
  endif()
  if(NOT ARG_LEAKS)
    list(APPEND extra -detect_leaks=0)
  endif()
  list(JOIN extra "|" extra)  # a CMake list cannot pass through -D intact
  add_test(NAME fuzz.${name}
           COMMAND ${CMAKE_COMMAND} -DFUZZER=$<TARGET_FILE:${name}>
                   -DSEEDS=${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/runs/${name}
                   -DSECONDS=${MESHAE_FUZZ_SECONDS} "-DEXTRA=${extra}"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzz_target.cmake)
  math(EXPR timeout "${MESHAE_FUZZ_SECONDS} + 120")
  set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT ${timeout}
                       ENVIRONMENT "UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
  set(meshae_fuzz_targets ${meshae_fuzz_targets} ${name} PARENT_SCOPE)
endfunction()

set(mesh_deps meshae::mesh spdlog::spdlog)
meshae_fuzz_target(off_reader_fuzz SOURCES off_reader_fuzz.cc DEPS ${mesh_deps} DICT off.dict)
meshae_fuzz_target(obj_reader_fuzz SOURCES obj_reader_fuzz.cc DEPS ${mesh_deps} DICT obj.dict)
meshae_fuzz_target(ply_reader_fuzz SOURCES ply_reader_fuzz.cc DEPS ${mesh_deps} DICT ply.dict)
meshae_fuzz_target(stl_reader_fuzz SOURCES stl_reader_fuzz.cc DEPS ${mesh_deps} DICT stl.dict)
meshae_fuzz_target(draco_reader_fuzz SOURCES draco_reader_fuzz.cc DEPS ${mesh_deps})
# The client library itself needs gRPC and the generated protobuf code; the code file reader needs neither, so its
# one source is compiled here (instrumented) instead.
meshae_fuzz_target(code_file_fuzz SOURCES code_file_fuzz.cc ${PROJECT_SOURCE_DIR}/client/code_file.cc
                   DEPS meshae::mesh nlohmann_json::nlohmann_json DICT json.dict)
# The store's sources are compiled in rather than linked as meshae::store, which would bring meshae::model and with
# it fmap, data and LibTorch: model_store.cc needs only the saved basis (core/model/saved_basis.cc) of them.
set(store_sources model_manifest_fuzz.cc ${PROJECT_SOURCE_DIR}/core/store/model_store.cc
                  ${PROJECT_SOURCE_DIR}/core/model/saved_basis.cc)
set(store_deps meshae::spectral nlohmann_json::nlohmann_json spdlog::spdlog)
meshae_fuzz_target(model_manifest_fuzz SOURCES ${store_sources} DEPS ${store_deps} DICT json.dict)
meshae_fuzz_target(model_manifest_files_fuzz SOURCES ${store_sources} DEPS ${store_deps} DICT json.dict
                   DEFINITIONS MESHAE_FUZZ_LISTED_FILES=1)
# LibTorch keeps caches it never frees, which LeakSanitizer would report after the first input.
meshae_fuzz_target(weights_reader_fuzz SOURCES weights_reader_fuzz.cc DEPS meshae::nn LEAKS OFF)

# Writes fuzz/corpus/ from meshae's own writers (scripts/fuzz --seeds); not built by default.
add_executable(meshae_fuzz_seed_writer EXCLUDE_FROM_ALL seed_writer.cc ${PROJECT_SOURCE_DIR}/client/code_file.cc
                                       ${PROJECT_SOURCE_DIR}/core/store/model_store.cc
                                       ${PROJECT_SOURCE_DIR}/core/model/saved_basis.cc)
target_compile_options(meshae_fuzz_seed_writer PRIVATE ${meshae_fuzz_flags} -Wall -Wextra -Wno-unused-parameter)
target_link_options(meshae_fuzz_seed_writer PRIVATE -fsanitize=address,undefined)
target_link_libraries(meshae_fuzz_seed_writer PRIVATE meshae::mesh meshae::nn nlohmann_json::nlohmann_json
                                                      spdlog::spdlog)

add_custom_target(meshae_fuzz DEPENDS ${meshae_fuzz_targets})

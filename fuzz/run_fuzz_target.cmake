# One ctest run of a fuzz target (fuzz/CMakeLists.txt registers it): cmake -DFUZZER=exe -DSEEDS=dir -DWORK=dir
# -DSECONDS=n -DEXTRA="flag|flag|..." -P run_fuzz_target.cmake.
#
# The fuzzer works on WORK/corpus, a copy of the seed corpus that keeps what earlier runs added (scripts/fuzz --merge
# minimises those back into fuzz/corpus), so nothing under the source tree is ever written. Crashing, leaking, slow
# and out-of-memory inputs go to WORK/artifacts/; any of them fails the test.
foreach(var FUZZER SEEDS WORK SECONDS)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "run_fuzz_target.cmake: -D${var}=... is required")
  endif()
endforeach()
string(REPLACE "|" ";" extra "${EXTRA}")

file(MAKE_DIRECTORY ${WORK}/corpus ${WORK}/artifacts)
file(GLOB seeds ${SEEDS}/*)
if(seeds)
  file(COPY ${seeds} DESTINATION ${WORK}/corpus)
endif()
file(GLOB old_artifacts ${WORK}/artifacts/*)
if(old_artifacts)
  file(REMOVE ${old_artifacts})  # from an earlier run: only this run's findings should fail it
endif()

execute_process(
  COMMAND ${FUZZER} -max_total_time=${SECONDS} -artifact_prefix=${WORK}/artifacts/ ${extra} ${WORK}/corpus
  WORKING_DIRECTORY ${WORK}
  RESULT_VARIABLE rc)
file(GLOB found ${WORK}/artifacts/*)
if(NOT rc EQUAL 0 OR found)
  message(FATAL_ERROR "${FUZZER} failed (exit ${rc}); inputs that reproduce it: ${found}\n"
                      "Reproduce with: ${FUZZER} <input>")
endif()

# The libFuzzer targets (tests/fuzz/), 45 s each, built and run by
# scripts/run-fuzz with clang: the CAN protocol's (the log parser and writer,
# frame decode and encode, the E2E receiver) and the readers' (the recording
# CSV with its two-foot columns and sidecar, the SIL stream with the pipeline
# it configures, the calibration blob with its field, the bench CSV). One
# test runs all seven, ~5.5 min (the first build of build/fuzz/obj/ adds
# 2.5-5 min); its closing line counts them. Release tree only: the fuzzers
# carry their own ASan and UBSan and build apart from any CMake tree
# (build/fuzz/), so a sanitizer tree would only run them twice.
if(NOT MAGSTRIDE_SANITIZE)
  add_test(NAME fuzz
    COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/run-fuzz" --seconds 45
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(fuzz PROPERTIES TIMEOUT 1200)
endif()

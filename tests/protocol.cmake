# tests/protocol.cmake

# The DBC against the C++ protocol, through cantools (an independent decoder
# and E2E implementation): tests/integration/test_dbc_cantools.py drives
# protocol_vectors both ways and runs tools/gen-dbc --check.
add_executable(protocol_vectors support/protocol_vectors.cpp)
target_link_libraries(protocol_vectors PRIVATE magstride_common)
target_compile_options(protocol_vectors PRIVATE -Wall -Wextra -Werror)
add_test(NAME dbc_matches_cantools
  COMMAND python3 "${PROJECT_SOURCE_DIR}/tests/integration/test_dbc_cantools.py" $<TARGET_FILE:protocol_vectors>
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
# The first run creates the venv (pip, ~15 s); then the check takes seconds.
set_tests_properties(dbc_matches_cantools PROPERTIES TIMEOUT 300 RESOURCE_LOCK python_venv)

# The protocol and the candump log format, unit by unit (E2E detection figures
# print to stdout).
magstride_test(protocol_tests unit/can_protocol_test.cpp unit/candump_log_test.cpp unit/boot_protocol_test.cpp)

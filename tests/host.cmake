# tests/host.cmake: the host program magstride (host/README.md).

# decode, stats, synth and the command line on logs of known content: clean
# counts and values, each injected fault as exactly its kind, malformed lines
# by FILE:LINE, missing files, --out files complete, --threads-independent
# results, --help everywhere, log's clear failure without SocketCAN.
add_test(NAME host_decode
  COMMAND python3 "${PROJECT_SOURCE_DIR}/tests/integration/test_host_decode.py"
          $<TARGET_FILE:magstride> $<TARGET_FILE:magstride-calib>
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(host_decode PROPERTIES TIMEOUT 300)

# retrace (docs/crew-view.md, "Retrace"): exact synthetic tracks (a square
# detour, a crossing loop, a figure-eight, a corridor in and out, a straight
# line that stays one leg, turn signs, a 5 km track's cost), then a simulated
# walk with a detour loop through the real firmware (tools/scenarios/detour.scn,
# magstride-sim, -sil-pack, -fw-posix), whose retrace must leave the loop out.
magstride_test(host_crew_tests unit/retrace_test.cpp)
target_link_libraries(host_crew_tests PRIVATE magstride_host_crew)
add_test(NAME host_retrace
  COMMAND python3 "${PROJECT_SOURCE_DIR}/tests/integration/test_retrace.py"
          $<TARGET_FILE:magstride> $<TARGET_FILE:magstride-sim> $<TARGET_FILE:magstride-sil-pack>
          $<TARGET_FILE:magstride-fw-posix>
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(host_retrace PROPERTIES TIMEOUT 300)

# view (docs/crew-view.md, "View"): two simulated firefighters in one log
# drawn to PNG, SVG and PDF; the PNG is kept as out/view/two_firefighters.png.
add_test(NAME host_view
  COMMAND python3 "${PROJECT_SOURCE_DIR}/tests/integration/test_host_view.py"
          $<TARGET_FILE:magstride> $<TARGET_FILE:magstride-sim> $<TARGET_FILE:magstride-sil-pack>
          $<TARGET_FILE:magstride-fw-posix>
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(host_view PROPERTIES TIMEOUT 300)

# feed (docs/crew-view.md, "Incident-command feed"): a private mosquitto and a
# paho-mqtt command post (the venv): normal delivery, retained last states
# for a late subscriber, schema-valid payloads equal to the log's, a broker
# restart mid-run (nothing lost or reordered), a buffer too small for the
# outage (drops counted exactly, the rest in order), and a PUBACK-withholding
# stub server (exactly the unacknowledged messages resent, in order).
add_test(NAME mqtt_feed
  COMMAND python3 "${PROJECT_SOURCE_DIR}/tests/integration/test_mqtt_feed.py" $<TARGET_FILE:magstride>
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(mqtt_feed PROPERTIES TIMEOUT 300 RESOURCE_LOCK python_venv)

# serve (docs/crew-view.md, "Live page"): headless Chromium over the DevTools
# protocol opens the crew page while two simulated firefighters' log replays
# at 20x: positions equal the log's at the page's log time, both tracks
# drawn, the lost link marked when the log says, the route back drawn, only
# 127.0.0.1 asked; the screenshot is kept as out/serve/crew_page.png.
add_test(NAME serve_browser
  COMMAND python3 "${PROJECT_SOURCE_DIR}/tests/integration/test_serve_browser.py"
          $<TARGET_FILE:magstride> $<TARGET_FILE:magstride-fw-posix> $<TARGET_FILE:magstride-sim>
          $<TARGET_FILE:magstride-sil-pack>
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(serve_browser PROPERTIES TIMEOUT 180)

# The host's half of the bootloader protocol (common/protocol/boot_client.h)
# against a scripted boot on the frame level: drops, corruption, late
# replies, resumption, refusals (the real Bootloader: tools/flash-faults).
magstride_test(boot_client_tests unit/boot_client_test.cpp)

# keygen, sign and flash --dry-run (host/magstride/flash*.cpp): key files,
# the image layout checked with zlib, hashlib and the cryptography package's
# Ed25519, and each refusal's exit status; flashing a boot for real:
# tests/integration/test_flash_vm.py.
# Debian's interpreter: the oracle is its python3-cryptography (install-deps).
add_test(NAME host_flash_sign
  COMMAND /usr/bin/python3 "${PROJECT_SOURCE_DIR}/tests/integration/test_host_flash.py"
          $<TARGET_FILE:magstride> $<TARGET_FILE:magstride-bench-sim>
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(host_flash_sign PROPERTIES TIMEOUT 120)

# magstride flash against the real posix bootloader over vcan0 in a small VM
# (no GPIO: the boot found waiting, kStart): every refusal that needs a boot
# with its exit status (no answer, the application running, wrong hardware,
# too large, downgrade, the boot's own signature check, a transfer cut by a
# stopped boot, an application that never reports), a cut transfer resumed,
# a calibration image installed, --progress's bar, the Identity printed.
# ~80 s under TCG.
if(NOT MAGSTRIDE_SANITIZE)
  add_test(NAME host_flash_refusals_vm
    COMMAND python3 "${PROJECT_SOURCE_DIR}/tests/integration/test_flash_refusals_vm.py"
            $<TARGET_FILE:magstride> $<TARGET_FILE:magstride-boot-posix> $<TARGET_FILE:magstride-fw-posix>
            $<TARGET_FILE:magstride-sim> $<TARGET_FILE:magstride-sil-pack> $<TARGET_FILE:magstride-bench-sim>
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(host_flash_refusals_vm PROPERTIES TIMEOUT 480 PROCESSORS 2)
endif()

# host/: host-side libraries and tools.
find_package(nlohmann_json 3 REQUIRED)
add_library(magstride_recording STATIC recording/recording.cpp)
target_include_directories(magstride_recording PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_recording PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
target_compile_options(magstride_recording PRIVATE -Wall -Wextra -Wconversion -Werror)

# The CAN side: decoding, per-node files, summaries, log reading and the
# SocketCAN receiver, shared by every subcommand of magstride.
find_package(CLI11 CONFIG REQUIRED)
find_package(Threads REQUIRED)
add_library(magstride_host_can STATIC
  can/atomic_file.cpp
  can/decoder.cpp
  can/log_reader.cpp
  can/node_writer.cpp
  can/parallel_decode.cpp
  can/report.cpp
  can/socketcan.cpp
)
target_include_directories(magstride_host_can PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_host_can PUBLIC magstride_common nlohmann_json::nlohmann_json Threads::Threads)
target_compile_options(magstride_host_can PRIVATE -Wall -Wextra -Wconversion -Werror)

# magstride: decode, stats, log, calib (magstride-calib's command line) and
# synth (synthetic logs for the tests and tools/bench-decode).
add_executable(magstride
  magstride/main.cpp
  magstride/decode.cpp
  magstride/log.cpp
  magstride/synth.cpp
)
target_link_libraries(magstride PRIVATE magstride_host_can magstride_calib CLI11::CLI11)
target_compile_options(magstride PRIVATE -Wall -Wextra -Werror)

# The crew: per-node state from the decoder's rows (view, retrace, serve, feed).
add_library(magstride_host_crew STATIC crew/crew_state.cpp crew/live_source.cpp crew/retrace.cpp)
target_include_directories(magstride_host_crew PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_host_crew PUBLIC magstride_host_can)
target_compile_options(magstride_host_crew PRIVATE -Wall -Wextra -Wconversion -Werror)

# serve: the crew page (host/web, embedded) over cpp-httplib. Debian's
# cpp-httplib is a compiled library built with OpenSSL, zlib and brotli, and
# its header's Request changes layout with CPPHTTPLIB_OPENSSL_SUPPORT: the
# library's own flags (pkg-config) keep both sides alike. Plain HTTP only.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
add_subdirectory(web)
target_sources(magstride PRIVATE magstride/serve.cpp)
target_link_libraries(magstride PRIVATE magstride_host_crew magstride_web PkgConfig::HTTPLIB)

# retrace and view (docs/crew-view.md); view runs host/view/view.py, found
# beside the executable's share/ or in this source tree.
target_sources(magstride PRIVATE magstride/retrace.cpp magstride/view.cpp)
target_link_libraries(magstride PRIVATE magstride_host_crew)
target_compile_definitions(magstride PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# feed: the incident-command feed over MQTT on libmosquitto (Debian's
# libmosquitto-dev; docs/crew-view.md "Incident-command feed").
find_package(PkgConfig REQUIRED)
pkg_check_modules(MOSQUITTO REQUIRED IMPORTED_TARGET libmosquitto)
target_sources(magstride_host_crew PRIVATE crew/mqtt_feed.cpp)
target_link_libraries(magstride_host_crew PUBLIC PkgConfig::MOSQUITTO)
target_sources(magstride PRIVATE magstride/feed.cpp)
target_link_libraries(magstride PRIVATE magstride_host_crew)

# flash, sign and keygen: field flashing through the CAN bootloader
# (common/protocol/boot_client.h), libsodium for SHA-256 and Ed25519,
# libgpiod 1.6 (the v1 API) for the RESET and BOOT lines. The development
# public key's path is compiled in, as the posix bootloader's is.
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
target_sources(magstride PRIVATE magstride/flash.cpp magstride/flash_sign.cpp magstride/flash_image.cpp
               magstride/flash_gpio.cpp magstride/flash_link.cpp)
target_link_libraries(magstride PRIVATE PkgConfig::SODIUM PkgConfig::GPIOD)
target_compile_definitions(magstride PRIVATE
  MAGSTRIDE_DEV_PUBLIC_KEY="${PROJECT_SOURCE_DIR}/firmware/bootloader/keys/dev-ed25519.public")

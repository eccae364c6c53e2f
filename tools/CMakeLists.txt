# tools/: simulator, evaluation, benchmarks (host only).
find_package(CLI11 CONFIG REQUIRED)

# "key = value" parameter files, read by the simulator and the evaluation.
add_library(magstride_params_file STATIC common/params_file.cpp)
target_include_directories(magstride_params_file PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(magstride_params_file PRIVATE -Wall -Wextra -Werror)

add_library(magstride_sim STATIC
  sim/gait.cpp
  sim/heel_strike.cpp
  sim/sensor_models.cpp
  sim/magnetics.cpp
)
target_include_directories(magstride_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_sim PUBLIC Eigen3::Eigen magstride_params_file)
target_compile_options(magstride_sim PRIVATE -Wall -Wextra -Werror)

add_executable(magstride-sim sim/sim_main.cpp)
target_link_libraries(magstride-sim PRIVATE magstride_sim magstride_recording magstride_common CLI11::CLI11)
target_compile_definitions(magstride-sim PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(magstride-sim PRIVATE -Wall -Wextra -Werror)

add_executable(magstride-bench-sim sim/bench_sim_main.cpp)
target_link_libraries(magstride-bench-sim PRIVATE magstride_sim magstride_calib CLI11::CLI11)
target_compile_definitions(magstride-bench-sim PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(magstride-bench-sim PRIVATE -Wall -Wextra -Werror)

add_library(magstride_eval STATIC eval/evaluation.cpp eval/fit_truth.cpp eval/motion_figures.cpp)
target_include_directories(magstride_eval PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_eval PUBLIC magstride_common magstride_recording magstride_params_file)
target_compile_options(magstride_eval PRIVATE -Wall -Wextra -Werror)
# --plot runs tools/plots/track.py from this source tree.
target_compile_definitions(magstride_eval PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(magstride-eval eval/eval_main.cpp)
target_link_libraries(magstride-eval PRIVATE magstride_eval CLI11::CLI11)
target_compile_definitions(magstride-eval PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(magstride-eval PRIVATE -Wall -Wextra -Werror)

add_executable(magstride-sil-pack sil/sil_pack_main.cpp)
target_link_libraries(magstride-sil-pack PRIVATE magstride_eval CLI11::CLI11)
target_compile_options(magstride-sil-pack PRIVATE -Wall -Wextra -Werror)
target_compile_definitions(magstride-sil-pack PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

find_package(benchmark REQUIRED)
add_executable(magstride-bench-nav benchmarks/bench_nav.cpp)
target_link_libraries(magstride-bench-nav PRIVATE magstride_eval magstride_sim benchmark::benchmark)

add_executable(magstride-bench-files benchmarks/bench_files.cpp)
target_link_libraries(magstride-bench-files PRIVATE magstride_eval CLI11::CLI11)
target_compile_definitions(magstride-bench-files PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(magstride-bench-fit benchmarks/bench_fit.cpp)
target_link_libraries(magstride-bench-fit PRIVATE magstride_common magstride_sim CLI11::CLI11)

# The instruction-counting QEMU plugin behind tools/budgets.
add_library(insn_budget MODULE qemu-plugin/insn_budget.c)
set_target_properties(insn_budget PROPERTIES PREFIX "" C_VISIBILITY_PRESET hidden)
target_compile_options(insn_budget PRIVATE -Wall -Wextra -Werror)

# tools/flash-faults: seeded power, bus and image faults against the real
# bootloader logic on a simulated NOR flash and the real host client.
add_executable(magstride-flash-faults flash_faults/flash_faults_main.cpp flash_faults/fault_rig.cpp)
target_link_libraries(magstride-flash-faults PRIVATE magstride_boot_host magstride_common CLI11::CLI11)
target_compile_definitions(magstride-flash-faults PRIVATE
  MAGSTRIDE_DEV_SECRET_KEY_FILE="${PROJECT_SOURCE_DIR}/firmware/bootloader/keys/dev-ed25519.secret")
target_compile_options(magstride-flash-faults PRIVATE -Wall -Wextra -Werror)

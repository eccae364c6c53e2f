# tools/: simulator, evaluation, benchmarks (host only).
add_library(magstride_sim STATIC
  sim/gait.cpp
  sim/params_file.cpp
  sim/sensor_models.cpp
  sim/magnetics.cpp
)
target_include_directories(magstride_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_sim PUBLIC Eigen3::Eigen)
target_compile_options(magstride_sim PRIVATE -Wall -Wextra -Werror)

add_executable(magstride-sim sim/sim_main.cpp)
target_link_libraries(magstride-sim PRIVATE magstride_sim magstride_recording magstride_common)
target_compile_definitions(magstride-sim PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(magstride-sim PRIVATE -Wall -Wextra -Werror)

add_executable(magstride-bench-sim sim/bench_sim_main.cpp)
target_link_libraries(magstride-bench-sim PRIVATE magstride_sim magstride_calib)
target_compile_definitions(magstride-bench-sim PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(magstride-bench-sim PRIVATE -Wall -Wextra -Werror)

add_library(magstride_eval STATIC eval/evaluation.cpp)
target_include_directories(magstride_eval PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_eval PUBLIC magstride_common magstride_recording magstride_sim)
target_compile_options(magstride_eval PRIVATE -Wall -Wextra -Werror)

add_executable(magstride-eval eval/eval_main.cpp)
target_link_libraries(magstride-eval PRIVATE magstride_eval)
target_compile_definitions(magstride-eval PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(magstride-eval PRIVATE -Wall -Wextra -Werror)

add_executable(magstride-sil-pack sil/sil_pack_main.cpp)
target_link_libraries(magstride-sil-pack PRIVATE magstride_eval)
target_compile_options(magstride-sil-pack PRIVATE -Wall -Wextra -Werror)
target_compile_definitions(magstride-sil-pack PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

find_package(benchmark REQUIRED)
add_executable(magstride-bench-nav benchmarks/bench_nav.cpp)
target_link_libraries(magstride-bench-nav PRIVATE magstride_eval magstride_sim benchmark::benchmark)

add_executable(magstride-bench-files benchmarks/bench_files.cpp)
target_link_libraries(magstride-bench-files PRIVATE magstride_eval)
target_compile_definitions(magstride-bench-files PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(magstride-bench-fit benchmarks/bench_fit.cpp)
target_link_libraries(magstride-bench-fit PRIVATE magstride_common magstride_sim)

# The instruction-counting QEMU plugin behind tools/budgets.
add_library(insn_budget MODULE qemu-plugin/insn_budget.c)
set_target_properties(insn_budget PROPERTIES PREFIX "" C_VISIBILITY_PRESET hidden)
target_compile_options(insn_budget PRIVATE -Wall -Wextra -Werror)

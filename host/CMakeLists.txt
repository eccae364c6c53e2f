# host/: host-side libraries and tools.
find_package(nlohmann_json 3 REQUIRED)
add_library(magstride_recording STATIC recording/recording.cpp)
target_include_directories(magstride_recording PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_recording PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
target_compile_options(magstride_recording PRIVATE -Wall -Wextra -Wconversion -Werror)

# firmware/: the magnetometer boot's application and its ports.
add_library(magstride_app STATIC app/nav_app.cpp)
target_include_directories(magstride_app PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_app PUBLIC magstride_common)
target_compile_options(magstride_app PRIVATE ${MAGSTRIDE_STRICT_WARNINGS} -fno-exceptions -fno-rtti)

if(MAGSTRIDE_TARGET)
  add_subdirectory(ports/cortex-m7)
else()
  add_executable(magstride-fw-posix ports/posix/main.cpp)
  target_link_libraries(magstride-fw-posix PRIVATE magstride_app)
  target_compile_options(magstride-fw-posix PRIVATE -Wall -Wextra -Werror)
endif()

# calib/: bench calibration of the magnet's field (host only: CGAL, Ceres).
find_package(Ceres REQUIRED)
find_package(CGAL REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
add_library(magstride_calib STATIC
  bench_data.cpp
  dipole_fit.cpp
  field_triangulation.cpp
  export.cpp
  model_selection.cpp
  calib_main.cpp  # the command line, shared by magstride-calib and `magstride calib`
  band_plot.cpp   # select --plot: calib/plot_bands.py (matplotlib) on a CSV
)
target_include_directories(magstride_calib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_calib PUBLIC magstride_common magstride_recording Eigen3::Eigen Ceres::ceres CGAL::CGAL)
target_link_libraries(magstride_calib PRIVATE CLI11::CLI11)
target_compile_definitions(magstride_calib PRIVATE MAGSTRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(magstride_calib PRIVATE -Wall -Wextra -Werror)

add_executable(magstride-calib magstride_calib.cpp)
target_link_libraries(magstride-calib PRIVATE magstride_calib)
target_compile_options(magstride-calib PRIVATE -Wall -Wextra -Werror)

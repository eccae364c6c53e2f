# common/: navigation core shared by firmware and host, under the embedded rules.
add_library(magstride_common STATIC
  nav/strapdown.cpp
  nav/error_state_filter.cpp
  nav/zero_velocity_detector.cpp
  nav/stance_segmenter.cpp
  nav/clip_repair.cpp
  nav/foot_navigator.cpp
  pipeline/nav_pipeline.cpp
  pipeline/sample_screen.cpp
  pipeline/pipeline_defaults.cpp
  pipeline/settings.cpp
  protocol/can_protocol.cpp
  protocol/candump_log.cpp
  protocol/sil_stream.cpp
  protocol/boot_protocol.cpp
  protocol/firmware_image.cpp
  protocol/boot_client.cpp
  field/dipole_field.cpp
  field/calibration_blob.cpp
  field/tabulated_field.cpp
  relpose/relpose_fit.cpp
  relpose/relpose_corrector.cpp
  relpose/relpose_correction_geometry.cpp
  relpose/relpose_deferred_fit.cpp
  relpose/relpose_frame_merge.cpp
  relpose/relpose_fused_correction.cpp
  relpose/relpose_lock.cpp
  relpose/relpose_patent_correction.cpp
  relpose/relpose_reading_instant.cpp
  relpose/relpose_search.cpp
  relpose/relpose_stance_buffers.cpp
)
target_include_directories(magstride_common PUBLIC ${PROJECT_SOURCE_DIR})
# Eigen as a system header: warnings stay about our code.
get_target_property(_eigen_inc Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
target_include_directories(magstride_common SYSTEM PUBLIC ${_eigen_inc})
target_compile_options(magstride_common PRIVATE ${MAGSTRIDE_STRICT_WARNINGS})
# The rules hold for common itself; host tools that link it may use exceptions.
target_compile_options(magstride_common PRIVATE -fno-exceptions -fno-rtti)
if(MAGSTRIDE_TARGET)
  target_compile_definitions(magstride_common PUBLIC MAGSTRIDE_TARGET)
endif()

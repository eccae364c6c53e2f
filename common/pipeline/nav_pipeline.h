// The one pipeline object: samples of both feet in, positions and stance events
// out. The firmware app, the posix port and the offline evaluation all run this,
// so that no tool re-implements the navigation.
//
// Foot 0 is the left (magnet) boot, foot 1 the right (magnetometer) boot. A
// recording of one foot runs with only that foot present.
#pragma once

#include <cstdint>

#include "common/nav/foot_navigator.h"
#include "common/pipeline/sample_screen.h"
#include "common/relpose/relpose_corrector.h"

namespace magstride {

enum Foot : int { kLeftFoot = 0, kRightFoot = 1, kFootCount = 2 };

template <typename T>
struct PipelineConfig {
  FootNavConfig<T> foot[kFootCount];
  bool foot_present[kFootCount] = {true, true};
  RelPoseConfig<T> relpose;  // the magnet correction (classical: off)
  SampleScreenConfig<T> screen[kFootCount];  // the right's mag_full_scale_uT is the magnetometer's
};

template <typename T>
struct PipelineInput {
  int64_t time_us = 0;
  ImuSample<T> imu[kFootCount];
  // -1: the detector decides; 0/1: externally given still flag for the sample
  // each foot's output is about (see FootNavigator::step).
  int8_t still_override[kFootCount] = {-1, -1};
  // The magnetometer (right boot), sensor axes; only when mag_valid.
  Vec3<T> mag_uT = Vec3<T>::Zero();
  bool mag_valid = false;
  // How long before time_us the magnetometer took that reading (its
  // data-ready instant, captured by a timer; 0: taken at time_us). At its own
  // ODR a reading is up to one IMU period old; the fit takes both feet's
  // poses at that instant (a swing turns the sensor through the Earth field
  // by up to 25 mrad in 2.5 ms, docs/relpose-fit.md).
  int32_t mag_age_us = 0;
  // false: no sample from this foot's IMU this cycle (link lost). The foot
  // is not stepped; when it returns it restarts across the gap at its first
  // stance (FootNavigator::note_gap), placed where it last stood relative to
  // the other foot at a stance start (else moved by the other's displacement).
  bool imu_valid[kFootCount] = {true, true};
};

template <typename T>
struct PipelineOutput {
  int64_t time_us = 0;
  FootOutput<T> foot[kFootCount];
  bool fit_ran = false;  // a T_c/C_c fit ran at this step (result in `fit`)
  RelPoseFitResult<T> fit;
  // What the screen said of each foot's sample (kAccepted where no sample
  // came: imu_valid false or the foot absent).
  SampleVerdict verdict[kFootCount] = {SampleVerdict::kAccepted, SampleVerdict::kAccepted};
  bool mag_rejected = false;  // a reading marked valid that the screen refused
  // The numeric guard restarted this foot at this step (see NavPipeline).
  bool numeric_reset[kFootCount] = {false, false};
};

template <typename T>
class NavPipeline {
 public:
  explicit NavPipeline(const PipelineConfig<T>& config);

  PipelineOutput<T> step(const PipelineInput<T>& input);
  // The deferred T_c/C_c fit (RelPoseConfig::apply_delay_samples > 0 and
  // fit_in_step false): call from a context step() may preempt.
  bool run_pending_fit() { return corrector_.run_pending_fit(); }
  bool fit_pending() const { return corrector_.fit_pending(); }

  const FootNavigator<T>& foot(int i) const { return feet_[i]; }
  FootNavigator<T>& mutable_foot(int i) { return feet_[i]; }
  bool present(int i) const { return config_.foot_present[i]; }
  const RelPoseCorrector<T>& corrector() const { return corrector_; }
  const SampleScreen<T>& screen(int i) const { return screens_[i]; }
  // The numeric guard: after every step each foot's state and covariance
  // diagonal must be finite, the diagonal non-negative and the quaternion
  // near unit; at each stance end also the whole covariance finite and
  // every 2x2 principal minor non-negative (|P_ij|^2 <= P_ii P_jj, a
  // necessary condition of positive semi-definiteness for 105 products; a
  // Cholesky would cost 15x more). A foot that fails restarts from its last
  // stance end that passed (FootNavigator::restart_from); nothing
  // non-finite is output. Counts: restarts, and of those the ones whose
  // state or covariance held a non-finite value.
  uint32_t numeric_resets(int i) const { return numeric_resets_[i]; }
  uint32_t non_finite_outputs(int i) const { return non_finite_states_[i]; }
  // Times the magnet foot was put back beside the other, lost beyond the
  // search's reach (RelPoseConfig::max_feet_apart_m).
  uint32_t feet_replaced() const { return feet_replaced_; }

 private:
  // The guard's check (see numeric_resets); `non_finite` says why it failed.
  static bool healthy(const FootNavigator<T>& nav, bool full, bool& non_finite);
  void guard(int i, PipelineOutput<T>& out);
  // note_gap for foot i, moved by the other's displacement since
  // other_start_m (when other_ok) and turned to the heading their last
  // common stance implies.
  void restart_across_gap(int i, bool other_ok, const Vec3<T>& other_start_m);
  // Foot i's stance-start offset from the other's last stance (its heading
  // frame) and relative heading: medians of the last three records.
  void stance_record(int i, Vec3<T>& offset_m, T& dyaw_rad) const;
  // Puts foot i at that offset and relative heading from where the other
  // foot last stood.
  void place_beside_other(int i, const Vec3<T>& offset_m, T rel_dyaw_rad);
  // step()'s stages. Foot i's sample through its screen, outage and gap
  // handling into its navigator.
  void step_foot(int i, const PipelineInput<T>& input, PipelineOutput<T>& out);
  // At foot i's restart or stance start: re-placement beside the other foot,
  // or a new stance record (and the locked offset while the fits hold).
  void relate_to_other(int i, PipelineOutput<T>& out);
  // Where and how each standing foot stands, for the records above.
  void note_stances(const PipelineOutput<T>& out);
  // The magnet correction, with the magnetometer delayed to the feet's lag.
  void correct(const PipelineInput<T>& input, bool mag_valid, PipelineOutput<T>& out);

  PipelineConfig<T> config_;
  FootNavigator<T> feet_[kFootCount];
  RelPoseCorrector<T> corrector_;
  SampleScreen<T> screens_[kFootCount];
  uint32_t numeric_resets_[kFootCount] = {0, 0}, non_finite_states_[kFootCount] = {0, 0};
  // Each foot's last stance-end state (and covariance) that passed the
  // guard's full check: where a reset restarts it.
  NavState<T> good_state_[kFootCount];
  typename ErrorStateFilter<T>::Cov good_P_[kFootCount];
  // Magnetometer readings delayed like the feet's outputs (FootNavigator::delay).
  Vec3<T> mag_fifo_[FootNavigator<T>::kMaxDelay + 1];
  bool mag_valid_fifo_[FootNavigator<T>::kMaxDelay + 1] = {};
  int32_t mag_age_fifo_[FootNavigator<T>::kMaxDelay + 1] = {};
  int mag_head_ = 0;
  bool in_gap_[kFootCount] = {false, false};
  // The magnet foot's stance-start offset from the other's last stance (its
  // heading frame) and relative heading, medians of three, while locked.
  Vec3<T> locked_offset_m_ = Vec3<T>::Zero();
  T locked_dyaw_rad_ = T(0);
  bool have_locked_offset_ = false;
  uint32_t feet_replaced_ = 0;
  // A sample dropped for its time opened a possible gap (SampleScreen).
  bool time_gap_open_[kFootCount] = {false, false};
  Vec3<T> time_gap_other_start_m_[kFootCount] = {Vec3<T>::Zero(), Vec3<T>::Zero()};
  Vec3<T> gap_other_start_m_[kFootCount] = {Vec3<T>::Zero(), Vec3<T>::Zero()};
  // Heading of each foot at its last stance, and of the left relative to the
  // right at their last common stance: what a foot back from a gap turns to.
  T stance_yaw_[kFootCount] = {T(0), T(0)};
  T rel_yaw_left_right_ = T(0);
  bool have_rel_yaw_ = false;
  // Where each foot stood (and headed) relative to where the other last
  // stood, at its last stance starts, in that stance's heading frame: a foot
  // back from a gap restarts at its first stance, the same phase of the
  // gait, so this puts it within the stride-to-stride variation of where it is.
  // The last three records per foot (a ring, slot = record count % 3): the
  // offset, and the own heading minus the other's last planted one.
  Vec3<T> stance_offset_ring_[kFootCount][3] = {};
  T stance_dyaw_ring_[kFootCount][3] = {};
  uint32_t stance_records_[kFootCount] = {0, 0};
  // Each foot where it last stood: position, heading's cos and sin.
  Vec3<T> stance_pos_[kFootCount] = {Vec3<T>::Zero(), Vec3<T>::Zero()};
  T stance_c_[kFootCount] = {T(1), T(1)}, stance_s_[kFootCount] = {T(0), T(0)};
  bool have_stance_pos_[kFootCount] = {false, false};
};

extern template class NavPipeline<float>;
extern template class NavPipeline<double>;

}  // namespace magstride

// The magnetometer boot's application: one fixed-rate cycle per sample (read
// both IMUs and the magnetometer, run NavPipeline, emit frames), and a
// background step that runs the deferred T_c/C_c fit. The port decides what
// drives them: the Cortex-M7 port calls cycle() from the timer interrupt and
// background() from thread mode, so the fit never delays a sample; the posix
// port calls them in turn. The pipeline is the one the offline evaluation
// runs; the app adds only I/O, scheduling and health.
#pragma once

#include <cstdint>

#include "common/pipeline/nav_pipeline.h"
#include "common/protocol/position_frame.h"

namespace magstride {

// What a port provides. read_sample returns false at the end of the input
// (SIL) and ORs fault flags (FaultFlag) it saw into *faults.
class AppIo {
 public:
  virtual bool read_sample(PipelineInput<float>& in, uint16_t* faults) = 0;
  virtual void send_frame(const CanFrame& f, int64_t time_us) = 0;

 protected:
  ~AppIo() = default;
};

struct AppOptions {
  int frame_every_samples = 40;    // 10 Hz at 400 Hz
  int health_every_samples = 400;  // 1 Hz
};

class NavApp {
 public:
  NavApp(const PipelineConfig<float>& config, const AppOptions& options, AppIo* io);

  // One fixed-rate cycle. False when the input has ended (the final frames
  // have been sent then).
  bool cycle();
  // Runs the deferred fit if one waits; true if it ran.
  bool background() { return pipeline_.run_pending_fit(); }
  bool fit_pending() const { return pipeline_.fit_pending(); }
  // The port's timer saw a cycle start late (the previous one still running).
  void note_missed_deadline() { ++health_.missed_deadlines; }
  void set_fault(uint16_t flags) { health_.fault_flags = static_cast<uint16_t>(health_.fault_flags | flags); }

  const NavPipeline<float>& pipeline() const { return pipeline_; }
  const HealthFrameData& health() const { return health_; }
  uint32_t samples() const { return samples_; }

 private:
  void send_positions(int64_t time_us);
  void send_health(int64_t time_us);

  NavPipeline<float> pipeline_;
  AppOptions options_;
  AppIo* io_;
  HealthFrameData health_;
  PipelineOutput<float> last_;
  uint32_t samples_ = 0;
  uint8_t seq_ = 0, health_seq_ = 0;
  bool ended_ = false;
};

}  // namespace magstride

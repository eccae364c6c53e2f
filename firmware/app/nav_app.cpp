#include "firmware/app/nav_app.h"

#include <cmath>

namespace magstride {

NavApp::NavApp(const PipelineConfig<float>& config, const AppOptions& options, AppIo* io)
    : pipeline_(config), options_(options), io_(io) {}

bool NavApp::cycle() {
  if (ended_) return false;
  PipelineInput<float> in;
  uint16_t faults = 0;
  if (!io_->read_sample(in, &faults)) {
    ended_ = true;
    set_fault(faults);
    send_positions(last_.time_us);
    send_health(last_.time_us);
    return false;
  }
  set_fault(faults);
  const PipelineOutput<float> out = pipeline_.step(in);
  ++samples_;
  for (int f = 0; f < kFootCount; ++f)
    if (out.foot[f].valid) last_.foot[f] = out.foot[f];
  last_.time_us = in.time_us;
  health_.fits_applied = pipeline_.corrector().counters().applied;
  health_.late_fits = pipeline_.corrector().counters().late;
  if (options_.frame_every_samples > 0 && samples_ % static_cast<uint32_t>(options_.frame_every_samples) == 0)
    send_positions(in.time_us);
  if (options_.health_every_samples > 0 && samples_ % static_cast<uint32_t>(options_.health_every_samples) == 0)
    send_health(in.time_us);
  return true;
}

void NavApp::send_positions(int64_t time_us) {
  for (int f = 0; f < kFootCount; ++f) {
    if (!pipeline_.present(f)) continue;
    const FootOutput<float>& o = last_.foot[f];
    FootFrameData d;
    for (int i = 0; i < 3; ++i) d.pos_m[i] = o.state.pos_n_m(i);
    const Mat3<float> C = o.state.q_nav_from_body.toRotationMatrix();
    d.yaw_rad = atan2_det(C(1, 0), C(0, 0));
    d.aligned = o.aligned;
    d.in_stance = o.in_stance;
    CanFrame frames[2];
    encode_foot_frames(f, d, seq_, frames);
    io_->send_frame(frames[0], time_us);
    io_->send_frame(frames[1], time_us);
  }
  ++seq_;
}

void NavApp::send_health(int64_t time_us) { io_->send_frame(encode_health_frame(health_, health_seq_++), time_us); }

}  // namespace magstride

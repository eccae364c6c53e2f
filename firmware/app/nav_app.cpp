#include "firmware/app/nav_app.h"

#include <cmath>

namespace magstride {

namespace {

using can::MsgType;

uint32_t cycles_per(float rate_hz, uint16_t period_ms) {
  const float n = rate_hz * float(period_ms) * 1e-3f + 0.5f;
  return n < 1.f ? 1u : static_cast<uint32_t>(n);
}
uint16_t sat16(uint32_t v) { return v > 0xFFFFu ? uint16_t(0xFFFFu) : static_cast<uint16_t>(v); }
uint32_t boot_ms(int64_t time_us) { return static_cast<uint32_t>(static_cast<uint64_t>(time_us < 0 ? 0 : time_us) / 1000u); }

// yaw from the attitude, as the evaluation reads it
float yaw_of(const FootOutput<float>& o) {
  const Mat3<float> C = o.state.q_nav_from_body.toRotationMatrix();
  return atan2_det(C(1, 0), C(0, 0));
}

// Largest eigenvalue of a symmetric 2x2 [a b; b c]: the variance along the
// horizontal direction the position is least sure of.
float max_eig2(float a, float b, float c) {
  const float m = 0.5f * (a + c), d = 0.5f * (a - c);
  return m + std::sqrt(d * d + b * b);
}

}  // namespace

NavApp::NavApp(const PipelineConfig<float>& config, const AppOptions& options, AppIo* io)
    : pipeline_(config),
      options_(options),
      io_(io),
      correction_mode_(static_cast<uint8_t>(config.relpose.mode)),
      body_every_(cycles_per(options.sample_rate_hz, can::msg_info(int(MsgType::kBodyPosition))->period_ms)),
      foot_every_(cycles_per(options.sample_rate_hz, can::msg_info(int(MsgType::kLeftFootPosition))->period_ms)),
      status_every_(cycles_per(options.sample_rate_hz, can::msg_info(int(MsgType::kStatus))->period_ms)),
      identity_every_(cycles_per(options.sample_rate_hz, can::msg_info(int(MsgType::kIdentity))->period_ms)) {}

bool NavApp::cycle() {
  if (ended_) return false;
  PipelineInput<float> in;
  uint16_t faults = 0;
  if (!io_->read_sample(in, &faults)) {
    ended_ = true;
    set_fault(faults);
    send_body(last_.time_us);
    for (int f = 0; f < kFootCount; ++f) send_foot(f, last_.time_us);
    send_status(last_.time_us);
    return false;
  }
  set_fault(faults);
  const PipelineOutput<float> out = pipeline_.step(in);
  for (int f = 0; f < kFootCount; ++f) {
    if (out.verdict[f] != SampleVerdict::kAccepted) set_fault(kFaultBadSample);
    if (out.numeric_reset[f]) set_fault(kFaultNumericReset);
  }
  if (out.mag_rejected) set_fault(kFaultBadSample);
  if (samples_ == 0) send_identity(in.time_us);
  ++samples_;
  for (int f = 0; f < kFootCount; ++f) {
    if (!out.foot[f].valid) continue;
    last_.foot[f] = out.foot[f];
    restarted_[f] = restarted_[f] || out.foot[f].restarted;
    if (out.foot[f].event != StanceEvent::kNone) send_step(f, out.foot[f].event, out.foot[f].time_us);
  }
  last_.time_us = in.time_us;
  health_.fits_applied = pipeline_.corrector().counters().applied;
  health_.late_fits = pipeline_.corrector().counters().late;
  // Each kind of frame at its own phase of the body's period, so that no
  // cycle sends them all (the worst cycle is the CPU budget) and the bus sees
  // an even load; each foot half a foot period after the other.
  const uint32_t q = body_every_ / 4u;
  if (due(body_every_, 0u)) send_body(in.time_us);
  if (due(foot_every_, 2u * q)) send_foot(kLeftFoot, in.time_us);
  if (due(foot_every_, 2u * q + foot_every_ / 2u)) send_foot(kRightFoot, in.time_us);
  if (due(status_every_, q)) send_status(in.time_us);
  if (due(identity_every_, 3u * q)) send_identity(in.time_us);
  return true;
}

void NavApp::send(can::Message& m, int64_t time_us) {
  m.node = options_.node;
  uint8_t& c = counter_[static_cast<int>(m.type) & 0xF];
  m.counter = c;
  c = static_cast<uint8_t>((c + 1u) & 0xFu);
  io_->send_frame(can::encode(m), time_us);
  ++frames_sent_;
}

void NavApp::send_body(int64_t time_us) {
  Vec3<float> pos = Vec3<float>::Zero();
  float cos_sum = 0.f, sin_sum = 0.f, a = 0.f, b = 0.f, c = 0.f;
  int n = 0;
  for (int f = 0; f < kFootCount; ++f) {
    if (!pipeline_.present(f)) continue;
    const FootOutput<float>& o = last_.foot[f];
    pos += o.state.pos_n_m;
    const Mat3<float> C = o.state.q_nav_from_body.toRotationMatrix();
    cos_sum += C(0, 0);
    sin_sum += C(1, 0);
    const auto& P = pipeline_.foot(f).filter().covariance();
    a += P(0, 0);
    b += P(0, 1);
    c += P(1, 1);
    ++n;
  }
  if (n == 0) return;
  // The feet's errors taken as independent: the mean's covariance is the
  // sum over n^2 (the magnet fits correlate them; this is the upper side).
  const float inv_n = 1.f / float(n);
  pos *= inv_n;
  const float var = max_eig2(a, b, c) * inv_n * inv_n;
  can::Message m;
  m.type = MsgType::kBodyPosition;
  m.position.x_mm = can::mm_from_m(pos.x());
  m.position.y_mm = can::mm_from_m(pos.y());
  send(m, time_us);
  m.type = MsgType::kBodyHeight;
  m.body_height.z_mm = can::mm_from_m(pos.z());
  m.body_height.heading = can::heading_from_rad(atan2_det(sin_sum, cos_sum));
  m.body_height.sigma_h_cm = can::sigma_cm_from_m(var > 0.f ? std::sqrt(var) : 0.f);
  send(m, time_us);
}

void NavApp::send_foot(int foot, int64_t time_us) {
  if (!pipeline_.present(foot)) return;
  const FootOutput<float>& o = last_.foot[foot];
  can::Message m;
  m.type = foot == kLeftFoot ? MsgType::kLeftFootPosition : MsgType::kRightFootPosition;
  m.position.x_mm = can::mm_from_m(o.state.pos_n_m.x());
  m.position.y_mm = can::mm_from_m(o.state.pos_n_m.y());
  send(m, time_us);
  m.type = foot == kLeftFoot ? MsgType::kLeftFootHeight : MsgType::kRightFootHeight;
  m.foot_height.z_mm = can::mm_from_m(o.state.pos_n_m.z());
  m.foot_height.heading = can::heading_from_rad(yaw_of(o));
  using F = can::FootHeightSignals;
  uint32_t flags = 0;
  if (o.aligned) flags |= F::kAligned;
  if (o.in_stance) flags |= F::kInStance;
  if (restarted_[foot]) flags |= F::kRestarted;
  m.foot_height.flags = static_cast<uint16_t>(flags);
  restarted_[foot] = false;
  send(m, time_us);
}

void NavApp::send_step(int foot, StanceEvent event, int64_t event_time_us) {
  can::Message m;
  m.type = MsgType::kStep;
  if (event == StanceEvent::kStanceStart) ++step_count_[foot];
  m.step.time_ms = boot_ms(event_time_us);
  m.step.step_count = static_cast<uint16_t>(step_count_[foot] & 0x3FFFu);
  m.step.foot = static_cast<uint8_t>(foot);
  m.step.event = event == StanceEvent::kStanceStart ? 0u : 1u;
  send(m, event_time_us);
}

void NavApp::send_status(int64_t time_us) {
  can::Message m;
  m.type = MsgType::kStatus;
  m.status.time_ms = boot_ms(time_us);
  m.status.fault_flags = health_.fault_flags;
  send(m, time_us);
  m.type = MsgType::kHealth;
  m.health.missed_deadlines = sat16(health_.missed_deadlines);
  m.health.fits_applied = sat16(health_.fits_applied);
  m.health.late_fits = health_.late_fits > 0xFFu ? uint8_t(0xFFu) : static_cast<uint8_t>(health_.late_fits);
  m.health.correction_mode = correction_mode_;
  for (int f = 0; f < kFootCount; ++f) {
    if (pipeline_.present(f)) m.health.feet_present = static_cast<uint8_t>(m.health.feet_present | (1u << f));
    if (last_.foot[f].aligned) m.health.feet_aligned = static_cast<uint8_t>(m.health.feet_aligned | (1u << f));
  }
  send(m, time_us);
}

void NavApp::send_identity(int64_t time_us) {
  can::Message m;
  m.type = MsgType::kIdentity;
  for (uint8_t page = 0; page < can::kIdentityPages; ++page) {
    m.identity = can::IdentitySignals();
    m.identity.page = page;
    m.identity.protocol_version = can::kProtocolVersion;
    m.identity.firmware_major = kFirmwareMajor;
    m.identity.firmware_minor = kFirmwareMinor;
    m.identity.firmware_patch = kFirmwarePatch;
    m.identity.hardware_id = options_.hardware_id;
    m.identity.calibration_crc = options_.calibration_crc;
    send(m, time_us);
  }
}

}  // namespace magstride

#include "host/crew/crew_state.h"

#include <cmath>
#include <cstdio>
#include <limits>

namespace magstride::host {

using can::E2eClass;
using can::MsgType;

const char* link_state_name(LinkState s) {
  switch (s) {
    case LinkState::kOk: return "ok";
    case LinkState::kErrors: return "errors";
    case LinkState::kStale: return "stale";
  }
  return "?";
}

namespace {

constexpr double kHeadingDegPerLsb = 360.0 / 4096.0;

bool any_stale(const NodeState& s) {
  for (bool b : s.stale)
    if (b) return true;
  return false;
}

void update_link(NodeState& s, int64_t now_us) {
  if (any_stale(s))
    s.link = LinkState::kStale;
  else if (s.last_error_us != std::numeric_limits<int64_t>::min() &&
           now_us - s.last_error_us <= CrewState::kErrorWindowUs)
    s.link = LinkState::kErrors;
  else
    s.link = LinkState::kOk;
}

// The 14-bit step counter unwrapped: counts only go up.
uint32_t unwrap14(uint32_t previous, uint16_t wire) {
  const uint32_t delta = (static_cast<uint32_t>(wire) - previous) & 0x3FFFu;
  return previous + delta;
}

void apply_message(NodeState& s, const can::Message& m, int64_t time_us) {
  switch (m.type) {
    case MsgType::kBodyPosition:
      s.has_position = true;
      s.x_m = m.position.x_mm * 1e-3;
      s.y_m = m.position.y_mm * 1e-3;
      s.track.push_back(TrackPoint{time_us, s.x_m, s.y_m, s.z_m});
      break;
    case MsgType::kBodyHeight:
      s.z_m = m.body_height.z_mm * 1e-3;
      s.heading_deg = m.body_height.heading * kHeadingDegPerLsb;
      s.sigma_h_m = m.body_height.sigma_h_cm >= 4095 ? -1.0 : m.body_height.sigma_h_cm * 1e-2;
      break;
    case MsgType::kLeftFootPosition:
    case MsgType::kRightFootPosition: {
      const int f = m.type == MsgType::kLeftFootPosition ? 0 : 1;
      s.has_foot[f] = true;
      s.foot_x_m[f] = m.position.x_mm * 1e-3;
      s.foot_y_m[f] = m.position.y_mm * 1e-3;
      break;
    }
    case MsgType::kLeftFootHeight:
    case MsgType::kRightFootHeight:
      s.foot_z_m[m.type == MsgType::kLeftFootHeight ? 0 : 1] = m.foot_height.z_mm * 1e-3;
      break;
    case MsgType::kStep:
      s.steps[m.step.foot & 1] = unwrap14(s.steps[m.step.foot & 1], m.step.step_count);
      break;
    case MsgType::kStatus:
      s.fault_flags = m.status.fault_flags;
      s.boot_time_ms = m.status.time_ms;
      break;
    case MsgType::kHealth: s.health = m.health; break;
    case MsgType::kIdentity: {
      const can::IdentitySignals& id = m.identity;
      if (id.page >= can::kIdentityPages) break;
      s.has_identity[id.page] = true;
      if (id.page == 0) {
        s.identity.protocol_version = id.protocol_version;
        s.identity.firmware_major = id.firmware_major;
        s.identity.firmware_minor = id.firmware_minor;
        s.identity.firmware_patch = id.firmware_patch;
      } else if (id.page == 1) {
        s.identity.hardware_id = id.hardware_id;
      } else {
        s.identity.calibration_crc = id.calibration_crc;
      }
      break;
    }
  }
}

}  // namespace

void CrewState::row(const Row& r) {
  if (r.node < 0 || r.node >= can::kNodeCount) return;
  NodeState& s = nodes_[static_cast<size_t>(r.node)];
  s.node = r.node;
  if (r.time_us > latest_us_) latest_us_ = r.time_us;
  ++version_;
  if (r.cls == E2eClass::kStale) {
    ++s.errors_by_class[static_cast<int>(E2eClass::kStale)];
    if (r.type >= 0 && r.type < can::kTypeSlots) s.stale[r.type] = true;
    update_link(s, r.time_us);
    return;
  }
  if (r.cls != E2eClass::kOk) {
    ++s.errors_by_class[static_cast<int>(r.cls)];
    s.last_error_us = r.time_us;
  }
  if (r.msg != nullptr && (r.cls == E2eClass::kOk || r.cls == E2eClass::kLostBefore)) {
    if (!s.seen) s.first_us = r.time_us;
    s.seen = true;
    s.last_us = r.time_us;
    if (r.type >= 0 && r.type < can::kTypeSlots) s.stale[r.type] = false;
    apply_message(s, *r.msg, r.time_us);
  }
  update_link(s, r.time_us);
}

void CrewState::tick(int64_t now_us) {
  if (now_us > latest_us_) latest_us_ = now_us;
  for (NodeState& s : nodes_) {
    if (!s.seen) continue;
    const LinkState before = s.link;
    update_link(s, now_us);
    if (s.link != before) ++version_;
  }
}

std::vector<int> CrewState::nodes_seen() const {
  std::vector<int> out;
  for (const NodeState& s : nodes_)
    if (s.seen) out.push_back(s.node);
  return out;
}

void append_json_string(std::string& out, const std::string& s) {
  out += '"';
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
      out += buf;
    } else {
      out += c;
    }
  }
  out += '"';
}

void append_json_number(std::string& out, double v, int decimals) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  out += buf;
}

std::string node_state_json(const NodeState& s, const std::string& incident) {
  std::string o;
  o.reserve(640);
  o += "{\"schema\":\"magstride.node_state/1\",\"incident\":";
  append_json_string(o, incident);
  o += ",\"node\":" + std::to_string(s.node);
  o += ",\"time_s\":";
  append_json_number(o, static_cast<double>(s.last_us) * 1e-6, 6);
  o += ",\"position\":";
  if (s.has_position) {
    o += "{\"x_m\":";
    append_json_number(o, s.x_m, 3);
    o += ",\"y_m\":";
    append_json_number(o, s.y_m, 3);
    o += ",\"z_m\":";
    append_json_number(o, s.z_m, 3);
    o += ",\"heading_deg\":";
    append_json_number(o, s.heading_deg, 2);
    o += "}";
  } else {
    o += "null";
  }
  o += ",\"sigma_h_m\":";
  if (s.sigma_h_m >= 0) append_json_number(o, s.sigma_h_m, 2);
  else o += "null";
  o += ",\"steps\":" + std::to_string(s.steps[0] + s.steps[1]);
  o += ",\"status\":{\"link\":\"";
  o += link_state_name(s.link);
  o += "\",\"fault_flags\":" + std::to_string(s.fault_flags);
  o += ",\"faults\":[";
  static const char* kFaultNames[] = {"imu_left", "imu_right", "mag", "mag_saturated", "stuck_sensor", "watchdog",
                                      "input", "bad_sample", "numeric_reset"};
  bool first = true;
  for (int b = 0; b < int(sizeof kFaultNames / sizeof kFaultNames[0]); ++b) {
    if (!(s.fault_flags & (1u << b))) continue;
    if (!first) o += ',';
    first = false;
    o += '"';
    o += kFaultNames[b];
    o += '"';
  }
  o += "],\"boot_time_s\":";
  append_json_number(o, s.boot_time_ms * 1e-3, 3);
  o += ",\"missed_deadlines\":" + std::to_string(s.health.missed_deadlines);
  o += ",\"correction_mode\":" + std::to_string(s.health.correction_mode);
  o += "},\"e2e_errors\":{";
  first = true;
  for (int c = 1; c < can::kE2eClassCount; ++c) {
    if (!first) o += ',';
    first = false;
    o += '"';
    o += can::e2e_class_name(static_cast<E2eClass>(c));
    o += "\":" + std::to_string(s.errors_by_class[c]);
  }
  o += "},\"identity\":";
  if (s.has_identity[0]) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "{\"firmware\":\"%u.%u.%u\",\"hardware_id\":%u,\"calibration_crc\":%u}",
                  s.identity.firmware_major, s.identity.firmware_minor, s.identity.firmware_patch,
                  s.identity.hardware_id, s.identity.calibration_crc);
    o += buf;
  } else {
    o += "null";
  }
  o += "}";
  return o;
}

}  // namespace magstride::host

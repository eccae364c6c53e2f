#include "common/protocol/boot_protocol.h"

#include "common/protocol/little_endian.h"

namespace magstride::boot {
namespace {

void put_u24(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 3; ++i) p[i] = static_cast<uint8_t>((v >> (8 * i)) & 0xFFu);
}
uint32_t get_u24(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) | (static_cast<uint32_t>(p[2]) << 16);
}

CanFrame frame(int type, int node) {
  CanFrame f;
  f.id = boot_can_id(type, node);
  f.len = 8;
  return f;
}

// A classic 8-byte standard frame of this type for this node.
bool is_frame(const CanFrame& f, int type, int node) {
  return f.flags == 0 && f.len == 8 && f.id == boot_can_id(type, node);
}

bool valid_target(uint8_t t) {
  return t == static_cast<uint8_t>(ImageTarget::kApplication) ||
         t == static_cast<uint8_t>(ImageTarget::kCalibration);
}

}  // namespace

const char* boot_status_name(BootStatus s) {
  static const char* const kNames[kBootStatusCount] = {
      "ok",           "bad_request",    "bad_target",      "too_large",     "crc_mismatch",
      "missing_data", "flash_error",    "bad_header",      "wrong_hardware", "digest_mismatch",
      "bad_signature", "not_complete",  "no_valid_image"};
  const auto i = static_cast<unsigned>(s);
  return i < kBootStatusCount ? kNames[i] : "unknown";
}

CanFrame encode_request(const Request& r, int node) {
  CanFrame f = frame(kTypeRequest, node);
  f.data[0] = static_cast<uint8_t>(r.op);
  switch (r.op) {
    case Opcode::kQuery:
      f.data[1] = static_cast<uint8_t>(r.page);
      break;
    case Opcode::kBegin:
      f.data[1] = static_cast<uint8_t>(r.target);
      put_u24(f.data + 2, r.image_bytes);
      put_u24(f.data + 5, r.image_tag);
      break;
    case Opcode::kSegment:
      put_u24(f.data + 1, r.offset);
      le::put_u32(f.data + 4, r.crc32);
      break;
    default:
      break;
  }
  return f;
}

bool decode_request(const CanFrame& f, int node, Request* out) {
  if (!is_frame(f, kTypeRequest, node)) return false;
  Request r;
  const uint8_t op = f.data[0];
  if (op < static_cast<uint8_t>(Opcode::kQuery) || op > static_cast<uint8_t>(Opcode::kStart)) return false;
  r.op = static_cast<Opcode>(op);
  switch (r.op) {
    case Opcode::kQuery:
      if (f.data[1] > static_cast<uint8_t>(QueryPage::kStaging)) return false;
      r.page = static_cast<QueryPage>(f.data[1]);
      break;
    case Opcode::kBegin:
      if (!valid_target(f.data[1])) return false;
      r.target = static_cast<ImageTarget>(f.data[1]);
      r.image_bytes = get_u24(f.data + 2);
      r.image_tag = get_u24(f.data + 5);
      break;
    case Opcode::kSegment:
      r.offset = get_u24(f.data + 1);
      r.crc32 = le::get_u32(f.data + 4);
      if (r.offset % kSegmentBytes != 0) return false;
      break;
    default:
      break;
  }
  *out = r;
  return true;
}

CanFrame encode_data(uint8_t index, const uint8_t* bytes, size_t n, int node) {
  CanFrame f = frame(kTypeData, node);
  f.data[0] = index;
  for (size_t i = 0; i < n && i < static_cast<size_t>(kDataBytesPerFrame); ++i) f.data[1 + i] = bytes[i];
  return f;
}

bool decode_data(const CanFrame& f, int node, uint8_t* index, uint8_t bytes[7]) {
  if (!is_frame(f, kTypeData, node)) return false;
  *index = f.data[0];
  for (int i = 0; i < kDataBytesPerFrame; ++i) bytes[i] = f.data[1 + i];
  return true;
}

CanFrame encode_reply(const Reply& r, int node) {
  CanFrame f = frame(kTypeReply, node);
  f.data[0] = static_cast<uint8_t>(r.op);
  f.data[1] = static_cast<uint8_t>(r.status);
  switch (r.op) {
    case Opcode::kQuery:
      f.data[7] = static_cast<uint8_t>(r.page);
      if (r.page == QueryPage::kApplication) {
        for (int i = 0; i < 3; ++i) f.data[2 + i] = r.version[i];
        f.data[5] = r.flags;
      } else if (r.page == QueryPage::kCalibration) {
        le::put_u32(f.data + 2, r.calibration_crc);
      } else {
        put_u24(f.data + 2, r.offset);
        f.data[5] = static_cast<uint8_t>(r.target);
      }
      break;
    case Opcode::kBegin:
    case Opcode::kSegment:
      put_u24(f.data + 2, r.offset);
      break;
    default:
      break;
  }
  return f;
}

bool decode_reply(const CanFrame& f, int node, Reply* out) {
  if (!is_frame(f, kTypeReply, node)) return false;
  Reply r;
  const uint8_t op = f.data[0];
  if (op < static_cast<uint8_t>(Opcode::kQuery) || op > static_cast<uint8_t>(Opcode::kStart)) return false;
  if (f.data[1] >= kBootStatusCount) return false;
  r.op = static_cast<Opcode>(op);
  r.status = static_cast<BootStatus>(f.data[1]);
  switch (r.op) {
    case Opcode::kQuery:
      if (f.data[7] > static_cast<uint8_t>(QueryPage::kStaging)) return false;
      r.page = static_cast<QueryPage>(f.data[7]);
      if (r.page == QueryPage::kApplication) {
        for (int i = 0; i < 3; ++i) r.version[i] = f.data[2 + i];
        r.flags = f.data[5];
      } else if (r.page == QueryPage::kCalibration) {
        r.calibration_crc = le::get_u32(f.data + 2);
      } else {
        r.offset = get_u24(f.data + 2);
        r.target = f.data[5] <= static_cast<uint8_t>(ImageTarget::kCalibration) ? static_cast<ImageTarget>(f.data[5])
                                                                               : ImageTarget::kNone;
      }
      break;
    case Opcode::kBegin:
    case Opcode::kSegment:
      r.offset = get_u24(f.data + 2);
      break;
    default:
      break;
  }
  *out = r;
  return true;
}

CanFrame encode_hello(const Hello& h, int node) {
  CanFrame f = frame(kTypeHello, node);
  f.data[0] = h.version;
  f.data[1] = h.flags;
  le::put_u32(f.data + 2, h.hardware_id);
  f.data[6] = static_cast<uint8_t>(h.reason);
  return f;
}

bool decode_hello(const CanFrame& f, int node, Hello* out) {
  if (!is_frame(f, kTypeHello, node)) return false;
  if (f.data[6] > static_cast<uint8_t>(WaitReason::kStartFailed)) return false;
  Hello h;
  h.version = f.data[0];
  h.flags = f.data[1];
  h.hardware_id = le::get_u32(f.data + 2);
  h.reason = static_cast<WaitReason>(f.data[6]);
  *out = h;
  return true;
}

}  // namespace magstride::boot

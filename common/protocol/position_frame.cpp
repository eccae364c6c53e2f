#include "common/protocol/position_frame.h"

#include <cmath>

#include "common/protocol/little_endian.h"

namespace magstride {

namespace {

int32_t to_i32(float v) {
  if (!(v == v)) return 0;  // NaN
  if (v >= 2147483520.f) return INT32_MAX;
  if (v <= -2147483520.f) return INT32_MIN;
  return static_cast<int32_t>(std::lround(v));
}
int16_t to_i16(float v) {
  if (!(v == v)) return 0;
  if (v >= 32767.f) return INT16_MAX;
  if (v <= -32768.f) return INT16_MIN;
  return static_cast<int16_t>(std::lround(v));
}
using le::put_u16;
using le::put_u32;
uint16_t sat16(uint32_t v) { return v > 0xFFFFu ? uint16_t(0xFFFFu) : static_cast<uint16_t>(v); }

}  // namespace

void encode_foot_frames(int foot, const FootFrameData& d, uint8_t seq, CanFrame out[2]) {
  const uint32_t f = static_cast<uint32_t>(foot & 0xF);
  out[0] = CanFrame();
  out[0].id = 0x100u + f;
  out[0].len = 8;
  put_u32(out[0].data, static_cast<uint32_t>(to_i32(d.pos_m[0] * 1000.f)));
  put_u32(out[0].data + 4, static_cast<uint32_t>(to_i32(d.pos_m[1] * 1000.f)));
  out[1] = CanFrame();
  out[1].id = 0x110u + f;
  out[1].len = 8;
  put_u32(out[1].data, static_cast<uint32_t>(to_i32(d.pos_m[2] * 1000.f)));
  put_u16(out[1].data + 4, static_cast<uint16_t>(to_i16(d.yaw_rad * 1000.f)));
  out[1].data[6] = seq;
  out[1].data[7] = static_cast<uint8_t>((d.aligned ? 1u : 0u) | (d.in_stance ? 2u : 0u));
}

CanFrame encode_health_frame(const HealthFrameData& h, uint8_t seq) {
  CanFrame c;
  c.id = 0x120u;
  c.len = 8;
  put_u16(c.data, sat16(h.missed_deadlines));
  put_u16(c.data + 2, sat16(h.fits_applied));
  put_u16(c.data + 4, h.fault_flags);
  c.data[6] = h.late_fits > 0xFFu ? uint8_t(0xFFu) : static_cast<uint8_t>(h.late_fits);
  c.data[7] = seq;
  return c;
}

size_t format_candump_line(const CanFrame& f, int64_t time_us, const char* iface, char* buf, size_t cap) {
  static const char hex[] = "0123456789ABCDEF";
  char tmp[96];
  size_t n = 0;
  const uint64_t t = time_us < 0 ? 0u : static_cast<uint64_t>(time_us);
  uint64_t sec = t / 1000000u;
  uint32_t usec = static_cast<uint32_t>(t % 1000000u);
  tmp[n++] = '(';
  char digits[20];
  int nd = 0;
  for (int i = 0; i < 10 || sec > 0; ++i) {  // at least 10 digits, like candump
    digits[nd++] = static_cast<char>('0' + sec % 10u);
    sec /= 10u;
    if (nd == 20) break;
  }
  while (nd > 0) tmp[n++] = digits[--nd];
  tmp[n++] = '.';
  for (int i = 5; i >= 0; --i) {
    tmp[n + static_cast<size_t>(i)] = static_cast<char>('0' + usec % 10u);
    usec /= 10u;
  }
  n += 6;
  tmp[n++] = ')';
  tmp[n++] = ' ';
  for (int i = 0; iface[i] && i < 16; ++i) tmp[n++] = iface[i];  // IFNAMSIZ
  tmp[n++] = ' ';
  for (int s = 8; s >= 0; s -= 4) tmp[n++] = hex[(f.id >> s) & 0xFu];
  tmp[n++] = '#';
  const size_t len = f.len > 8 ? 8u : f.len;
  if (n + 2 * len + 1 > cap || n + 2 * len + 1 > sizeof tmp) return 0;
  for (size_t i = 0; i < len; ++i) {
    tmp[n++] = hex[f.data[i] >> 4];
    tmp[n++] = hex[f.data[i] & 0xFu];
  }
  tmp[n++] = '\n';
  for (size_t i = 0; i < n; ++i) buf[i] = tmp[i];
  return n;
}

}  // namespace magstride

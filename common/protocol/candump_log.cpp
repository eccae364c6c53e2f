#include "common/protocol/candump_log.h"

namespace magstride {

namespace {

const char kHex[] = "0123456789ABCDEF";

// A digit's value by table (the host decodes millions of lines a second);
// -1 for a character that is no hex digit.
struct HexTable {
  int8_t v[256];
  constexpr HexTable() : v() {
    for (int i = 0; i < 256; ++i) v[i] = -1;
    for (int i = 0; i < 10; ++i) v['0' + i] = static_cast<int8_t>(i);
    for (int i = 0; i < 6; ++i) {
      v['a' + i] = static_cast<int8_t>(10 + i);
      v['A' + i] = static_cast<int8_t>(10 + i);
    }
  }
};
constexpr HexTable kHexValue;

int hex_value(char c) { return kHexValue.v[static_cast<unsigned char>(c)]; }

// FD data lengths by DLC code; a classic DLC is its byte count.
constexpr uint8_t kFdLengths[] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};

}  // namespace

size_t format_candump_line(const CanFrame& f, int64_t time_us, const char* iface, char* buf, size_t cap) {
  char tmp[96];
  size_t n = 0;
  const uint64_t t = time_us < 0 ? 0u : static_cast<uint64_t>(time_us);
  uint64_t sec = t / 1000000u;
  uint32_t usec = static_cast<uint32_t>(t % 1000000u);
  tmp[n++] = '(';
  char digits[20];
  int nd = 0;
  for (int i = 0; (i < 10 || sec > 0) && nd < 20; ++i) {  // at least 10 digits, like candump
    digits[nd++] = static_cast<char>('0' + sec % 10u);
    sec /= 10u;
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
  const bool wide = (f.flags & (CanFrame::kExtended | CanFrame::kError)) != 0;
  // The log carries an error frame's CAN_ERR_FLAG in the id (the parser takes it
  // back out into kError), as candump prints it.
  const uint32_t id = (f.flags & CanFrame::kError) ? ((f.id & 0x1FFFFFFFu) | 0x20000000u) : f.id;
  for (int s = wide ? 28 : 8; s >= 0; s -= 4) tmp[n++] = kHex[(id >> s) & 0xFu];
  tmp[n++] = '#';
  if (f.flags & CanFrame::kRemote) {
    tmp[n++] = 'R';
    if (f.len > 0 && f.len <= 8) tmp[n++] = static_cast<char>('0' + f.len);
  } else {
    const size_t len = f.len > 8 ? 8u : f.len;
    for (size_t i = 0; i < len; ++i) {
      tmp[n++] = kHex[f.data[i] >> 4];
      tmp[n++] = kHex[f.data[i] & 0xFu];
    }
  }
  tmp[n++] = '\n';
  if (n > cap) return 0;
  for (size_t i = 0; i < n; ++i) buf[i] = tmp[i];
  return n;
}

namespace {

// The shape candump -L and magstride log write, "(S.UUUUUU) IFACE ID#DATA"
// with a classic data frame: read without the general parser's per-character
// cases (about twice as fast). Anything else, or anything this path doubts,
// returns false and the general parser decides.
bool parse_canonical(const char* line, size_t n, CandumpLine* out) {
  if (n < 14 || line[0] != '(') return false;
  size_t i = 1;
  int64_t sec = 0;
  const size_t sec_end = n < 14 ? n : 14;  // at most 12 digits, as below
  while (i < sec_end && line[i] >= '0' && line[i] <= '9') sec = sec * 10 + (line[i++] - '0');
  if (i == 1 || i > 13 || i + 9 > n || line[i] != '.') return false;
  int64_t usec = 0;
  for (size_t k = i + 1; k < i + 7; ++k) {
    if (line[k] < '0' || line[k] > '9') return false;
    usec = usec * 10 + (line[k] - '0');
  }
  i += 7;
  if (line[i] != ')' || line[i + 1] != ' ') return false;
  i += 2;
  CandumpLine r;
  size_t len = 0;
  while (i < n && line[i] != ' ') {
    const char c = line[i++];
    if (len >= 16 || c == '\0' || c == '\t') return false;
    r.iface[len++] = c;
  }
  if (len == 0 || i + 5 > n) return false;
  ++i;
  const int h0 = hex_value(line[i]), h1 = hex_value(line[i + 1]), h2 = hex_value(line[i + 2]);
  if (h0 < 0 || h0 > 7 || h1 < 0 || h2 < 0 || line[i + 3] != '#') return false;
  r.frame.id = static_cast<uint32_t>((h0 << 8) | (h1 << 4) | h2);
  i += 4;
  const size_t digits = n - i;
  if (digits > 16 || (digits & 1u)) return false;
  for (size_t b = 0; b < digits / 2; ++b) {
    const int hi = hex_value(line[i + 2 * b]), lo = hex_value(line[i + 2 * b + 1]);
    if (hi < 0 || lo < 0) return false;
    r.frame.data[b] = static_cast<uint8_t>((hi << 4) | lo);
  }
  r.frame.len = static_cast<uint8_t>(digits / 2);
  r.time_us = sec * 1000000 + usec;
  *out = r;
  return true;
}

// The fields of candump's "(seconds.micro) IFACE ID#DATA" line, each from
// the cursor i, which it leaves after what it read; false for malformed.

// (seconds.micro): candump always writes 6 fractional digits; fewer are read
// as a fraction (canplayer does the same), more are refused.
bool parse_stamp(const char* line, size_t n, size_t& i, int64_t& time_us) {
  if (line[i++] != '(') return false;
  int64_t sec = 0;
  int sec_digits = 0;
  while (i < n && line[i] >= '0' && line[i] <= '9') {
    if (++sec_digits > 12) return false;  // beyond year 33,000
    sec = sec * 10 + (line[i++] - '0');
  }
  if (sec_digits == 0 || i >= n || line[i++] != '.') return false;
  int64_t usec = 0;
  int frac = 0;
  while (i < n && line[i] >= '0' && line[i] <= '9') {
    if (++frac > 6) return false;
    usec = usec * 10 + (line[i++] - '0');
  }
  if (frac == 0 || i >= n || line[i++] != ')') return false;
  for (int k = frac; k < 6; ++k) usec *= 10;
  time_us = sec * 1000000 + usec;
  return true;
}

bool parse_iface(const char* line, size_t n, size_t& i, char* iface) {
  if (i >= n || line[i] != ' ') return false;
  while (i < n && line[i] == ' ') ++i;
  size_t len = 0;
  while (i < n && line[i] != ' ' && line[i] != '\t') {
    // A NUL would end the name early: the line would not come back the same.
    if (len >= 16 || line[i] == '\0') return false;
    iface[len++] = line[i++];
  }
  if (len == 0 || i >= n) return false;
  while (i < n && line[i] == ' ') ++i;
  return true;
}

// ID#: 3 hex digits standard, 8 extended (the error flag in bit 29).
bool parse_id(const char* line, size_t n, size_t& i, CanFrame& f) {
  size_t id_digits = 0;
  uint32_t id = 0;
  while (i < n && line[i] != '#') {
    const int v = hex_value(line[i++]);
    if (v < 0 || ++id_digits > 8) return false;
    id = (id << 4) | static_cast<uint32_t>(v);
  }
  if (i >= n || (id_digits != 3 && id_digits != 8)) return false;
  ++i;  // '#'
  if (id_digits == 8) {
    if (id & 0x20000000u) f.flags = static_cast<uint8_t>(f.flags | CanFrame::kError);
    else f.flags = static_cast<uint8_t>(f.flags | CanFrame::kExtended);
    if (id > 0x3FFFFFFFu) return false;  // RTR / EFF bits are not written in the id
    f.id = id & 0x1FFFFFFFu;
  } else {
    if (id > 0x7FFu) return false;
    f.id = id;
  }
  return true;
}

// R[len]: a remote frame, nothing after it but whitespace.
bool parse_remote(const char* line, size_t n, size_t& i, CanFrame& f) {
  ++i;
  f.flags = static_cast<uint8_t>(f.flags | CanFrame::kRemote);
  f.len = 0;
  if (i < n && line[i] >= '0' && line[i] <= '8') f.len = static_cast<uint8_t>(line[i++] - '0');
  while (i < n && (line[i] == ' ' || line[i] == '\t')) ++i;
  return i == n;
}

// Hex bytes, optionally '.'-separated (cansend's separator). Anything after
// the data (candump -x writes direction and flags) is allowed only as
// whitespace-separated words; we keep the frame.
bool parse_data(const char* line, size_t n, size_t& i, bool fd, CanFrame& f) {
  size_t bytes = 0;
  while (i < n && line[i] != ' ' && line[i] != '\t') {
    if (line[i] == '.') {
      ++i;
      continue;
    }
    if (i + 1 >= n) return false;
    const int hi = hex_value(line[i]), lo = hex_value(line[i + 1]);
    if (hi < 0 || lo < 0 || bytes >= (fd ? 64u : 8u)) return false;
    if (bytes < 8) f.data[bytes] = static_cast<uint8_t>((hi << 4) | lo);
    ++bytes;
    i += 2;
  }
  if (fd) {
    bool valid = false;
    for (uint8_t l : kFdLengths) valid = valid || l == bytes;
    if (!valid) return false;
  }
  f.len = static_cast<uint8_t>(bytes);
  return true;
}

}  // namespace

CandumpParse parse_candump_line(const char* line, size_t n, CandumpLine* out) {
  while (n > 0 && (line[n - 1] == '\n' || line[n - 1] == '\r')) --n;
  if (parse_canonical(line, n, out)) return CandumpParse::kFrame;
  size_t i = 0;
  while (i < n && (line[i] == ' ' || line[i] == '\t')) ++i;
  if (i == n) return CandumpParse::kEmpty;
  CandumpLine r;
  if (!parse_stamp(line, n, i, r.time_us) || !parse_iface(line, n, i, r.iface) || !parse_id(line, n, i, r.frame))
    return CandumpParse::kMalformed;
  CanFrame& f = r.frame;
  bool fd = false;
  if (i < n && line[i] == '#') {  // CAN FD: ##F then data
    fd = true;
    ++i;
    if (i >= n || hex_value(line[i]) < 0) return CandumpParse::kMalformed;
    ++i;
    f.flags = static_cast<uint8_t>(f.flags | CanFrame::kFd);
  } else if (i < n && (line[i] == 'R' || line[i] == 'r')) {
    if (!parse_remote(line, n, i, f)) return CandumpParse::kMalformed;
    *out = r;
    return CandumpParse::kFrame;
  }
  if (!parse_data(line, n, i, fd, f)) return CandumpParse::kMalformed;
  *out = r;
  return CandumpParse::kFrame;
}

}  // namespace magstride

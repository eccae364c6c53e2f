// A SIL stream held in memory, read as the ports read their files
// (firmware/app/sil_source.h's ByteReader): for tests that run the app
// through SilSensorSource without a file.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "firmware/app/sil_source.h"

namespace magstride::testing {

class MemoryReader : public ByteReader {
 public:
  explicit MemoryReader(const std::vector<uint8_t>& d) : d_(d) {}
  size_t read(void* buf, size_t n) override {
    const size_t k = std::min(n, d_.size() - at_);
    std::memcpy(buf, d_.data() + at_, k);
    at_ += k;
    return k;
  }

 private:
  const std::vector<uint8_t>& d_;
  size_t at_ = 0;
};

}  // namespace magstride::testing

// The posix port's flash: a file of layout.total_bytes() mapped shared, so
// every erase and program is in the file the moment it returns (a killed
// process is a power cut between two operations). NOR rules as BootFlash
// says: program only clears bits and wants whole words. Host only.
#pragma once

#include <cstdint>
#include <string>

#include "firmware/bootloader/boot_port.h"

namespace magstride::boot {

class FileFlash final : public BootFlash {
 public:
  explicit FileFlash(const FlashLayout& layout) : layout_(layout) {}
  ~FileFlash();
  FileFlash(const FileFlash&) = delete;
  FileFlash& operator=(const FileFlash&) = delete;

  // Opens path (created erased when missing); false with *error set when it
  // cannot, or when the file's size is not the layout's.
  bool open(const std::string& path, std::string* error);

  const FlashLayout& layout() const override { return layout_; }
  bool read(uint32_t offset, uint8_t* out, uint32_t n) override;
  bool erase_page(uint32_t offset) override;
  bool program(uint32_t offset, const uint8_t* in, uint32_t n) override;

  const uint8_t* data() const { return map_; }

 private:
  bool in_range(uint32_t offset, uint32_t n) const { return map_ && offset <= size_ && n <= size_ - offset; }

  FlashLayout layout_;
  uint8_t* map_ = nullptr;
  uint32_t size_ = 0;
};

}  // namespace magstride::boot

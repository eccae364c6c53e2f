#include "firmware/bootloader/file_flash.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

namespace magstride::boot {
namespace {

// A new file, written erased in full (not a sparse hole of zeros).
bool create_erased(const std::string& path, uint32_t bytes, std::string* error) {
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) {
    *error = "cannot create " + tmp + ": " + std::strerror(errno);
    return false;
  }
  const std::vector<uint8_t> erased(bytes, 0xFFu);
  const bool ok = ::write(fd, erased.data(), bytes) == static_cast<ssize_t>(bytes) && ::fsync(fd) == 0;
  ::close(fd);
  if (!ok || ::rename(tmp.c_str(), path.c_str()) != 0) {
    *error = "cannot write " + path + ": " + std::strerror(errno);
    ::unlink(tmp.c_str());
    return false;
  }
  return true;
}

}  // namespace

FileFlash::~FileFlash() {
  if (map_) ::munmap(map_, size_);
}

bool FileFlash::open(const std::string& path, std::string* error) {
  const uint32_t want = layout_.total_bytes();
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 && !create_erased(path, want, error)) return false;
  const int fd = ::open(path.c_str(), O_RDWR);
  if (fd < 0) {
    *error = "cannot open " + path + ": " + std::strerror(errno);
    return false;
  }
  if (::fstat(fd, &st) != 0 || st.st_size != static_cast<off_t>(want)) {
    *error = path + " is " + std::to_string(st.st_size) + " bytes, the flash layout " + std::to_string(want);
    ::close(fd);
    return false;
  }
  void* m = ::mmap(nullptr, want, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  ::close(fd);
  if (m == MAP_FAILED) {
    *error = "cannot map " + path + ": " + std::strerror(errno);
    return false;
  }
  map_ = static_cast<uint8_t*>(m);
  size_ = want;
  return true;
}

bool FileFlash::read(uint32_t offset, uint8_t* out, uint32_t n) {
  if (!in_range(offset, n)) return false;
  std::memcpy(out, map_ + offset, n);
  return true;
}

bool FileFlash::erase_page(uint32_t offset) {
  if (offset % layout_.page_bytes != 0 || !in_range(offset, layout_.page_bytes)) return false;
  std::memset(map_ + offset, 0xFF, layout_.page_bytes);
  return true;
}

bool FileFlash::program(uint32_t offset, const uint8_t* in, uint32_t n) {
  if (offset % kFlashWordBytes != 0 || n % kFlashWordBytes != 0 || !in_range(offset, n)) return false;
  for (uint32_t i = 0; i < n; ++i) map_[offset + i] &= in[i];
  return true;
}

}  // namespace magstride::boot

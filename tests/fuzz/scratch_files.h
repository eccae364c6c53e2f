// Files for the fuzz targets whose readers take a path (load_recording, with
// its sidecar found beside the CSV by name; read_bench_csv): the input is
// written to a directory of the process's own under $TMPDIR (else /tmp), made
// on first use and removed with its files at exit. A file per input costs a
// few microseconds on tmpfs; copying the readers' path handling into an
// in-memory twin would fuzz the twin.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace magstride {
namespace fuzz {

class ScratchFiles {
 public:
  static ScratchFiles& get() {
    static ScratchFiles s;
    return s;
  }
  // DIR/name with these bytes; exits the fuzzer (a broken run, not a finding)
  // if it cannot be written.
  std::string write(const std::string& name, const uint8_t* data, size_t size) {
    const std::string path = path_of(name);
    FILE* f = std::fopen(path.c_str(), "wb");
    if (f == nullptr || (size > 0 && std::fwrite(data, 1, size, f) != size) || std::fclose(f) != 0) {
      std::fprintf(stderr, "%s:%d: cannot write %s\n", __FILE__, __LINE__, path.c_str());
      std::_Exit(2);
    }
    return path;
  }
  void remove(const std::string& name) { std::remove(path_of(name).c_str()); }
  std::string path_of(const std::string& name) {
    bool known = false;
    for (const std::string& n : names_) known |= n == name;
    if (!known) names_.push_back(name);
    return dir_ + "/" + name;
  }

 private:
  ScratchFiles() {
    const char* tmp = std::getenv("TMPDIR");
    std::string templ = std::string(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") + "/magstride-fuzz-XXXXXX";
    std::vector<char> buf(templ.begin(), templ.end());
    buf.push_back('\0');
    if (mkdtemp(buf.data()) == nullptr) {
      std::fprintf(stderr, "%s:%d: cannot make a directory like %s\n", __FILE__, __LINE__, templ.c_str());
      std::_Exit(2);
    }
    dir_ = buf.data();
  }
  // At exit (libFuzzer ends its runs with exit()); a crash leaves the
  // directory behind, with the input that crashed.
  ~ScratchFiles() {
    // Each name also as NAME.partial: a writer that failed halfway.
    for (const std::string& n : names_) {
      std::remove((dir_ + "/" + n).c_str());
      std::remove((dir_ + "/" + n + ".partial").c_str());
    }
    rmdir(dir_.c_str());
  }
  std::string dir_;
  std::vector<std::string> names_;
};

}  // namespace fuzz
}  // namespace magstride

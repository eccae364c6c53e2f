// libFuzzer target: the recording reader (host/recording). The input is a CSV,
// then optionally a NUL and a JSON sidecar (fuzz_input.h). Two ways in, which
// must agree:
//   parse_csv on the text in memory, the strict reader itself: a table whose
//     shape holds (rows x columns values, increasing line numbers, no
//     infinity), or an error that names the file;
//   load_recording on the same bytes written as a file (and the sidecar
//     beside it: it is found by name, so a file it is): the one-foot and
//     two-foot column sets, the counters, the sidecar. It fails exactly where
//     the table did, with the same message; where the table has t_s, IMU
//     columns and two rows it loads every row of every foot present, or
//     refuses a row's time (NaN, out of range) or the sidecar.
// Built and run by scripts/run-fuzz.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <string>

#include "host/recording/recording.h"
#include "tests/fuzz/fuzz_input.h"
#include "tests/fuzz/scratch_files.h"

namespace rec = magstride::rec;

namespace {

// Every message of the reader starts with the file's name, then ':'.
bool names_file(const std::string& error, const std::string& name) {
  return error.size() > name.size() && error.compare(0, name.size(), name) == 0 && error[name.size()] == ':';
}

void check_table(const rec::CsvTable& t) {
  if (t.names.empty() || t.values.size() != t.rows * t.names.size() || t.lines.size() != t.rows) __builtin_trap();
  for (const std::string& n : t.names)
    if (n.empty()) __builtin_trap();
  for (size_t r = 0; r < t.rows; ++r)
    if (t.lines[r] < 2 || (r > 0 && t.lines[r] <= t.lines[r - 1])) __builtin_trap();
  for (const double v : t.values)
    if (std::isinf(v)) __builtin_trap();
}

bool has_imu(const rec::CsvTable& t, const std::string& prefix) {
  for (const char* c : {"ax_mps2", "ay_mps2", "az_mps2", "gx_radps", "gy_radps", "gz_radps"})
    if (t.col(prefix + c) < 0) return false;
  return true;
}

void check_foot(const rec::FootData& f, size_t rows) {
  if (f.accel_mps2.size() != rows || f.gyro_radps.size() != rows) __builtin_trap();
  if (f.has_truth_pos != (f.gt_pos_m.size() == rows && rows > 0)) __builtin_trap();
  if (f.has_truth_att != (f.gt_q_world_from_body.size() == rows && rows > 0)) __builtin_trap();
  if (f.has_truth_stance != (f.gt_stance.size() == rows && rows > 0)) __builtin_trap();
  if (f.has_mag != (f.mag_uT.size() == rows && rows > 0)) __builtin_trap();
  if (f.has_mag_time != (f.mag_time_us.size() == rows && rows > 0) || (f.has_mag_time && !f.has_mag))
    __builtin_trap();
  for (const uint8_t s : f.gt_stance)
    if (s > 1) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const char* text = reinterpret_cast<const char*>(data);
  const void* sep = std::memchr(data, magstride::fuzz::kSidecarSeparator, size);
  const size_t csv_size = sep ? static_cast<size_t>(static_cast<const uint8_t*>(sep) - data) : size;
  const bool with_sidecar = sep != nullptr;

  const std::string mem_name = "fuzz.csv";
  std::istringstream in(std::string(text, csv_size));
  rec::CsvTable table;
  std::string mem_error;
  const bool parsed = rec::parse_csv(in, mem_name, table, mem_error);
  if (parsed) {
    check_table(table);
  } else if (!names_file(mem_error, mem_name)) {
    __builtin_trap();
  }

  magstride::fuzz::ScratchFiles& files = magstride::fuzz::ScratchFiles::get();
  const std::string path = files.write("rec.csv", data, csv_size);
  if (with_sidecar)
    files.write("rec.json", data + csv_size + 1, size - csv_size - 1);
  else
    files.remove("rec.json");
  rec::Recording r;
  std::string error;
  const bool loaded = rec::load_recording(path, r, error);

  if (!parsed) {
    // The same reader behind both: the same refusal, named for the file.
    if (loaded || error != path + mem_error.substr(mem_name.size())) __builtin_trap();
    return 0;
  }
  const bool loadable = table.col("t_s") >= 0 && table.rows >= 2 &&
                        (has_imu(table, "l_") || has_imu(table, "r_") || has_imu(table, ""));
  if (!loaded) {
    if (!names_file(error, path) && !names_file(error, files.path_of("rec.json"))) __builtin_trap();
    // A loadable table fails only on a row's time (NaN, out of range) or on
    // the sidecar.
    const bool row_or_sidecar = error.find(": t_s ") != std::string::npos || error.find("sidecar") != std::string::npos;
    if (loadable != row_or_sidecar) __builtin_trap();
    return 0;
  }
  if (!loadable || r.rows != table.rows || r.time_us.size() != r.rows || r.lines != table.lines) __builtin_trap();
  if (r.has_sidecar != with_sidecar) __builtin_trap();
  const bool left = r.feet[0].present, right = r.feet[1].present;
  if (!right && !left) __builtin_trap();
  if (r.two_feet != (left && right)) __builtin_trap();
  // One foot without a prefix is the right boot's (recording.h).
  if (left && !has_imu(table, "l_")) __builtin_trap();
  for (const rec::FootData& f : r.feet)
    if (f.present) check_foot(f, r.rows);
  if (r.nan_imu_rows > r.rows || r.repeated_rows > r.zero_dt_rows || r.zero_dt_rows + r.negative_dt_rows >= r.rows)
    __builtin_trap();
  for (size_t k = 0; k < r.rows; ++k) {
    const int32_t age = rec::mag_age_us(r, k);
    if (age < 0 || age > 65535) __builtin_trap();
  }
  return 0;
}

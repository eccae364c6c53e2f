// Recording files: the CSV format of ../shared/data/README.md, and its
// two-foot extension written by the simulator (docs/recording-format.md).
// One small host-side library shared by the simulator, the evaluation and the
// posix port. Errors are reported with file and line; nothing is dropped
// silently: skipped rows are counted.
#pragma once

#include <cstdint>
#include <cstdio>
#include <istream>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

namespace magstride::rec {

struct CsvTable {
  std::vector<std::string> names;
  std::vector<double> values;  // row-major
  std::vector<size_t> lines;   // the file's line number of each row (for messages)
  size_t rows = 0;
  int col(const std::string& name) const;  // -1 if absent
  double at(size_t row, int col) const { return values[row * names.size() + size_t(col)]; }
};

// Strict reader: header line, then rows with exactly as many numeric fields
// (or "nan"). Returns false with "FILE:LINE: message" on the first bad line.
bool read_csv(const std::string& path, CsvTable& table, std::string& error);
// read_csv on text already open (the fuzz target's way in, tests/fuzz/):
// `name` stands for the file in the messages.
bool parse_csv(std::istream& in, const std::string& name, CsvTable& table, std::string& error);

// Writes to PATH.partial and renames on close(), so a failed run never leaves
// a truncated file under the final name.
class CsvWriter {
 public:
  CsvWriter() = default;
  CsvWriter(const CsvWriter&) = delete;
  CsvWriter& operator=(const CsvWriter&) = delete;
  ~CsvWriter();
  // decimals[i]: digits after the point for column i (fixed notation, never an
  // exponent, as the format requires).
  bool open(const std::string& path, const std::vector<std::string>& names,
            const std::vector<int>& decimals, std::string& error);
  void row(const double* values);
  bool close(std::string& error);

 private:
  std::string path_, tmp_;
  std::vector<int> decimals_;
  FILE* f_ = nullptr;
  std::string line_;
};

struct FootData {
  bool present = false;
  std::vector<Eigen::Vector3d> accel_mps2, gyro_radps;
  bool has_truth_pos = false, has_truth_att = false, has_truth_stance = false;
  std::vector<Eigen::Vector3d> gt_pos_m;
  std::vector<Eigen::Quaterniond> gt_q_world_from_body;
  std::vector<uint8_t> gt_stance;
  bool has_mag = false;
  std::vector<Eigen::Vector3d> mag_uT;  // NaN where the magnetometer had no sample
  // The magnetometer sample's own instant (`mag_t_s`), where the recording
  // has it: a sample is taken up to one IMU period before its row.
  bool has_mag_time = false;
  std::vector<int64_t> mag_time_us;  // INT64_MIN where unknown
};

struct Recording;
// How long before row k's time the magnetometer took row k's sample (us,
// 0..65535), 0 where the recording does not say (PipelineInput::mag_age_us).
int32_t mag_age_us(const Recording& rec, size_t k);

struct Recording {
  std::string path;
  bool two_feet = false;
  std::vector<int64_t> time_us;
  std::vector<size_t> lines;  // the file's line number of each row (for messages)
  FootData feet[2];  // 0 left (magnet boot), 1 right (magnetometer boot)
  // Counters of what the reader found (the navigation counts the rest).
  size_t rows = 0, nan_imu_rows = 0, repeated_rows = 0, zero_dt_rows = 0, negative_dt_rows = 0;
  bool has_sidecar = false;
  nlohmann::json sidecar;
  // The simulator's truth of the motion in progress (`gt_motion`, a code per
  // row, as read: nan where unknown), where the file has the column.
  bool has_truth_motion = false;
  std::vector<double> gt_motion;
};

// Loads a recording (single foot: standard columns, stored as foot 1, the
// right boot, which is where every development set's sensor sits). Reads the
// JSON sidecar (same base name) when it exists.
bool load_recording(const std::string& path, Recording& rec, std::string& error);

}  // namespace magstride::rec

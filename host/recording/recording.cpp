#include "host/recording/recording.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

namespace magstride::rec {

int CsvTable::col(const std::string& name) const {
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return int(i);
  return -1;
}

bool read_csv(const std::string& path, CsvTable& t, std::string& error) {
  t = CsvTable();
  std::ifstream f(path);
  if (!f) {
    error = path + ": cannot open (" + std::strerror(errno) + ")";
    return false;
  }
  return parse_csv(f, path, t, error);
}

bool parse_csv(std::istream& f, const std::string& path, CsvTable& t, std::string& error) {
  t = CsvTable();
  std::string line;
  if (!std::getline(f, line)) {
    error = path + ":1: empty file (expected a header line)";
    return false;
  }
  if (!line.empty() && line.back() == '\r') line.pop_back();
  // The fields are read as C strings: a NUL (a file cut off or padded where
  // it was written) would end a line early and keep what came before.
  if (line.find('\0') != std::string::npos) {
    error = path + ":1: NUL byte in the header";
    return false;
  }
  {
    std::stringstream h(line);
    std::string cell;
    while (std::getline(h, cell, ',')) {
      if (cell.empty()) {
        error = path + ":1: empty column name in header";
        return false;
      }
      t.names.push_back(cell);
    }
  }
  if (t.names.empty()) {
    error = path + ":1: no columns in header";
    return false;
  }
  const size_t n = t.names.size();
  size_t lineno = 1;
  while (std::getline(f, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    if (line.find('\0') != std::string::npos) {
      error = path + ":" + std::to_string(lineno) + ": NUL byte in the line";
      return false;
    }
    const char* p = line.c_str();
    size_t fields = 0;
    while (true) {
      char* end = nullptr;
      const double v = std::strtod(p, &end);
      if (end == p || (*end != ',' && *end != '\0')) {
        const char* stop = std::strchr(p, ',');
        error = path + ":" + std::to_string(lineno) + ": field " + std::to_string(fields + 1) +
                " (" + t.names[std::min(fields, n - 1)] + ") is not a number: '" +
                std::string(p, stop ? size_t(stop - p) : std::strlen(p)) + "'";
        return false;
      }
      if (std::isinf(v)) {
        error = path + ":" + std::to_string(lineno) + ": field " + std::to_string(fields + 1) + " is infinite";
        return false;
      }
      ++fields;
      if (fields > n) break;
      t.values.push_back(v);
      if (*end == '\0') break;
      p = end + 1;
    }
    if (fields != n) {
      error = path + ":" + std::to_string(lineno) + ": " + std::to_string(fields) +
              " fields, header has " + std::to_string(n);
      return false;
    }
    t.lines.push_back(lineno);
    ++t.rows;
  }
  return true;
}

CsvWriter::~CsvWriter() {
  if (f_) {
    std::fclose(f_);
    std::remove(tmp_.c_str());
  }
}

bool CsvWriter::open(const std::string& path, const std::vector<std::string>& names,
                     const std::vector<int>& decimals, std::string& error) {
  path_ = path;
  tmp_ = path + ".partial";
  decimals_ = decimals;
  f_ = std::fopen(tmp_.c_str(), "w");
  if (!f_) {
    error = tmp_ + ": cannot create (" + std::strerror(errno) + ")";
    return false;
  }
  std::string h;
  for (size_t i = 0; i < names.size(); ++i) h += (i ? "," : "") + names[i];
  h += '\n';
  std::fputs(h.c_str(), f_);
  return true;
}

void CsvWriter::row(const double* v) {
  line_.clear();
  char buf[64];
  for (size_t i = 0; i < decimals_.size(); ++i) {
    if (i) line_ += ',';
    if (std::isnan(v[i])) {
      line_ += "nan";
    } else {
      const int n = std::snprintf(buf, sizeof buf, "%.*f", decimals_[i], v[i]);
      if (n >= int(sizeof buf)) {
        // Fixed notation has every digit: from ~1e56 the text outgrows buf,
        // and a cut one is another number (a fuzzer's find).
        std::string whole(size_t(n) + 1, '\0');
        std::snprintf(&whole[0], whole.size(), "%.*f", decimals_[i], v[i]);
        whole.resize(size_t(n));
        line_ += whole;
      } else {
        line_ += buf;
      }
    }
  }
  line_ += '\n';
  std::fputs(line_.c_str(), f_);
}

bool CsvWriter::close(std::string& error) {
  if (!f_) return true;
  const bool ok = std::ferror(f_) == 0;
  const bool closed = std::fclose(f_) == 0;
  f_ = nullptr;
  if (!ok || !closed || std::rename(tmp_.c_str(), path_.c_str()) != 0) {
    error = path_ + ": write failed (" + std::strerror(errno) + ")";
    std::remove(tmp_.c_str());
    return false;
  }
  return true;
}

namespace {

bool load_foot(const CsvTable& t, const std::string& prefix, FootData& foot) {
  const char* imu[6] = {"ax_mps2", "ay_mps2", "az_mps2", "gx_radps", "gy_radps", "gz_radps"};
  int c[6];
  for (int i = 0; i < 6; ++i) {
    c[i] = t.col(prefix + imu[i]);
    if (c[i] < 0) return false;
  }
  foot.present = true;
  foot.accel_mps2.resize(t.rows);
  foot.gyro_radps.resize(t.rows);
  for (size_t r = 0; r < t.rows; ++r) {
    foot.accel_mps2[r] = Eigen::Vector3d(t.at(r, c[0]), t.at(r, c[1]), t.at(r, c[2]));
    foot.gyro_radps[r] = Eigen::Vector3d(t.at(r, c[3]), t.at(r, c[4]), t.at(r, c[5]));
  }
  const int px = t.col(prefix + "gt_x_m"), py = t.col(prefix + "gt_y_m"), pz = t.col(prefix + "gt_z_m");
  if (px >= 0 && py >= 0 && pz >= 0) {
    foot.has_truth_pos = true;
    foot.gt_pos_m.resize(t.rows);
    for (size_t r = 0; r < t.rows; ++r) foot.gt_pos_m[r] = Eigen::Vector3d(t.at(r, px), t.at(r, py), t.at(r, pz));
  }
  const int qw = t.col(prefix + "gt_qw"), qx = t.col(prefix + "gt_qx"), qy = t.col(prefix + "gt_qy"),
            qz = t.col(prefix + "gt_qz");
  if (qw >= 0 && qx >= 0 && qy >= 0 && qz >= 0) {
    foot.has_truth_att = true;
    foot.gt_q_world_from_body.resize(t.rows);
    for (size_t r = 0; r < t.rows; ++r)
      foot.gt_q_world_from_body[r] = Eigen::Quaterniond(t.at(r, qw), t.at(r, qx), t.at(r, qy), t.at(r, qz));
  }
  const int st = t.col(prefix + "gt_stance");
  if (st >= 0) {
    foot.has_truth_stance = true;
    foot.gt_stance.resize(t.rows);
    for (size_t r = 0; r < t.rows; ++r) foot.gt_stance[r] = t.at(r, st) > 0.5 ? 1 : 0;
  }
  const int mx = t.col(prefix + "mx_uT"), my = t.col(prefix + "my_uT"), mz = t.col(prefix + "mz_uT");
  if (mx >= 0 && my >= 0 && mz >= 0) {
    foot.has_mag = true;
    foot.mag_uT.resize(t.rows);
    for (size_t r = 0; r < t.rows; ++r) foot.mag_uT[r] = Eigen::Vector3d(t.at(r, mx), t.at(r, my), t.at(r, mz));
    const int mt = t.col(prefix + "mag_t_s");
    if (mt >= 0) {
      foot.has_mag_time = true;
      foot.mag_time_us.resize(t.rows);
      for (size_t r = 0; r < t.rows; ++r) {
        const double v = t.at(r, mt);
        foot.mag_time_us[r] = std::isfinite(v) ? int64_t(std::llround(v * 1e6)) : INT64_MIN;
      }
    }
  }
  return true;
}

}  // namespace

int32_t mag_age_us(const Recording& rec, size_t k) {
  const FootData& f = rec.feet[1];
  if (!f.has_mag_time || k >= f.mag_time_us.size() || f.mag_time_us[k] == INT64_MIN) return 0;
  const int64_t age = rec.time_us[k] - f.mag_time_us[k];
  return int32_t(age < 0 ? 0 : (age > 65535 ? 65535 : age));
}

bool load_recording(const std::string& path, Recording& rec, std::string& error) {
  rec = Recording();
  rec.path = path;
  CsvTable t;
  if (!read_csv(path, t, error)) return false;
  const int tc = t.col("t_s");
  if (tc < 0) {
    error = path + ":1: no 't_s' column";
    return false;
  }
  if (t.rows < 2) {
    error = path + ": fewer than 2 samples";
    return false;
  }
  const bool left = load_foot(t, "l_", rec.feet[0]);
  const bool right = load_foot(t, "r_", rec.feet[1]);
  if (left || right) {
    rec.two_feet = left && right;
  } else if (!load_foot(t, "", rec.feet[1])) {
    error = path + ":1: no IMU columns (expected ax_mps2..gz_radps, or l_/r_ prefixed)";
    return false;
  }
  rec.rows = t.rows;
  rec.lines = t.lines;
  if (const int mc = t.col("gt_motion"); mc >= 0) {
    rec.has_truth_motion = true;
    rec.gt_motion.resize(t.rows);
    for (size_t r = 0; r < t.rows; ++r) rec.gt_motion[r] = t.at(r, mc);
  }
  rec.time_us.resize(t.rows);
  for (size_t r = 0; r < t.rows; ++r) {
    const double ts = t.at(r, tc);
    if (std::isnan(ts)) {
      error = path + ":" + std::to_string(r + 2) + ": t_s is nan";
      return false;
    }
    // Beyond +-1e12 s (31,700 years) no clock stamps a sample, and llround
    // of it would leave int64_t.
    if (!(std::fabs(ts) <= 1e12)) {
      error = path + ":" + std::to_string(t.lines[r]) + ": t_s beyond +-1e12 s";
      return false;
    }
    rec.time_us[r] = std::llround(ts * 1e6);
    if (r > 0) {
      if (rec.time_us[r] == rec.time_us[r - 1]) ++rec.zero_dt_rows;
      if (rec.time_us[r] < rec.time_us[r - 1]) ++rec.negative_dt_rows;
    }
    bool nan_row = false, repeated = r > 0;
    for (const auto& foot : rec.feet) {
      if (!foot.present) continue;
      nan_row |= !foot.accel_mps2[r].allFinite() || !foot.gyro_radps[r].allFinite();
      if (r > 0)
        repeated &= foot.accel_mps2[r] == foot.accel_mps2[r - 1] && foot.gyro_radps[r] == foot.gyro_radps[r - 1];
    }
    if (nan_row) ++rec.nan_imu_rows;
    if (repeated && r > 0 && rec.time_us[r] == rec.time_us[r - 1]) ++rec.repeated_rows;
  }
  std::string side = path;
  const auto dot = side.rfind(".csv");
  if (dot != std::string::npos) {
    side = side.substr(0, dot) + ".json";
    std::ifstream js(side);
    if (js) {
      try {
        rec.sidecar = nlohmann::json::parse(js);
        rec.has_sidecar = true;
      } catch (const nlohmann::json::exception& e) {
        error = side + ": invalid JSON sidecar: " + e.what();
        return false;
      }
    }
  }
  return true;
}

}  // namespace magstride::rec

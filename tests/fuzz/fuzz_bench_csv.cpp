// libFuzzer target: the bench CSV reader (calib/bench_data). The input is the
// file, whole (NULs and all), written where read_bench_csv can open it
// (scratch_files.h). With min_points 1, so that a short input reaches every
// check the reader makes. Then:
//   - it agrees with the table underneath (rec::parse_csv on the same bytes):
//     the same refusal, or every row a point or a saturated row; a NUL
//     anywhere is refused;
//   - a session holds what the reader promises: finite values, no point
//     closer than min_range_m, none saturated, samples >= 1, no duplicate,
//     lines in file order; read_bench_truth on the file finds its truth
//     columns for every point or says there are none;
//   - written back (write_bench_csv, with the fields as truth) and read
//     again it gives the same points to the written decimals (6 for metres
//     and radians, 4 for uT, 0 for samples), unless the rounding itself moved
//     a point across one of the reader's limits.
// Built and run by scripts/run-fuzz.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

#include "calib/bench_data.h"
#include "host/recording/recording.h"
#include "tests/fuzz/scratch_files.h"

namespace calib = magstride::calib;
namespace rec = magstride::rec;

namespace {

bool names_file(const std::string& error, const std::string& name) {
  return error.size() > name.size() && error.compare(0, name.size(), name) == 0 && error[name.size()] == ':';
}

// A value written with `decimals` and read back: within half the last digit
// (and the double's own rounding).
bool same_to(double a, double b, int decimals) {
  return std::fabs(a - b) <= 0.5 * std::pow(10.0, -decimals) * (1 + 1e-9) + 4e-16 * std::fabs(a);
}

bool same_point(const calib::BenchPoint& a, const calib::BenchPoint& b) {
  for (int i = 0; i < 3; ++i)
    if (!same_to(a.pos_m(i), b.pos_m(i), 6) || !same_to(a.field_uT(i), b.field_uT(i), 4) ||
        !same_to(a.rotvec_rad(i), b.rotvec_rad(i), 6))
      return false;
  return same_to(a.samples, b.samples, 0);
}

// Whether rounding to the written decimals could carry the session across a
// limit of the reader: a point within a rounding of min_range_m or of the
// full scale, or two points within a rounding of being duplicates.
bool near_a_limit(const calib::BenchSession& s, const calib::BenchReadOptions& opt) {
  for (const calib::BenchPoint& p : s.points)
    if (p.pos_m.norm() < opt.min_range_m + 2e-6 || p.field_uT.cwiseAbs().maxCoeff() >= opt.full_scale_uT - 1e-4)
      return true;
  for (size_t i = 0; i < s.points.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      if ((s.points[i].pos_m - s.points[j].pos_m).norm() < 3e-6 &&
          (s.points[i].rotvec_rad - s.points[j].rotvec_rad).norm() < 3e-6)
        return true;
  return false;
}

void check_session(const calib::BenchSession& s, const calib::BenchReadOptions& opt, const rec::CsvTable& t) {
  if (s.points.empty() || s.points.size() + s.saturated_rows != t.rows) __builtin_trap();
  if (s.has_rotation != (t.col("rx_rad") >= 0)) __builtin_trap();
  for (size_t i = 0; i < s.points.size(); ++i) {
    const calib::BenchPoint& p = s.points[i];
    if (!p.pos_m.allFinite() || !p.field_uT.allFinite() || !p.rotvec_rad.allFinite() || !(p.samples >= 1.0))
      __builtin_trap();
    if (p.pos_m.norm() < opt.min_range_m || p.field_uT.cwiseAbs().maxCoeff() >= opt.full_scale_uT) __builtin_trap();
    if (!s.has_rotation && !p.rotvec_rad.isZero(0)) __builtin_trap();
    if (p.line < 2 || (i > 0 && p.line <= s.points[i - 1].line)) __builtin_trap();
    for (size_t j = 0; j < i; ++j)
      if ((p.pos_m - s.points[j].pos_m).norm() < 1e-6 && (p.rotvec_rad - s.points[j].rotvec_rad).norm() < 1e-9)
        __builtin_trap();
    const Eigen::Matrix3d R = calib::rig_rotation(p);
    if (!R.allFinite() || !(R * R.transpose()).isIdentity(1e-9)) __builtin_trap();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  magstride::fuzz::ScratchFiles& files = magstride::fuzz::ScratchFiles::get();
  const std::string path = files.write("bench.csv", data, size);
  calib::BenchReadOptions opt;
  opt.min_points = 1;
  calib::BenchSession s;
  std::string error;
  const bool ok = calib::read_bench_csv(path, opt, s, error);

  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  rec::CsvTable t;
  std::string table_error;
  const bool parsed = rec::parse_csv(in, path, t, table_error);
  // A NUL anywhere is refused (the reader reads fields as C strings).
  if (parsed && std::memchr(data, 0, size) != nullptr) __builtin_trap();
  if (!ok) {
    if (!names_file(error, path)) __builtin_trap();
    if (!parsed && error != table_error) __builtin_trap();
    return 0;
  }
  if (!parsed || s.path != path) __builtin_trap();
  check_session(s, opt, t);

  std::vector<Eigen::Vector3d> truth;
  std::string truth_error;
  const bool has_truth = t.col("true_bx_uT") >= 0 && t.col("true_by_uT") >= 0 && t.col("true_bz_uT") >= 0;
  if (calib::read_bench_truth(path, s, truth, truth_error) != has_truth) __builtin_trap();
  if (has_truth ? truth.size() != s.points.size() : truth_error != path + ": no truth columns") __builtin_trap();

  // Back out and in again.
  std::vector<Eigen::Vector3d> fields;
  for (const calib::BenchPoint& p : s.points) fields.push_back(p.field_uT);
  const std::string out_path = files.path_of("again.csv");
  std::string write_error;
  if (!calib::write_bench_csv(out_path, s, write_error, &fields)) __builtin_trap();
  calib::BenchSession again;
  const bool reread = calib::read_bench_csv(out_path, opt, again, error);
  if (!reread || again.points.size() != s.points.size()) {
    if (!near_a_limit(s, opt)) __builtin_trap();
    return 0;
  }
  if (again.has_rotation != s.has_rotation) __builtin_trap();
  for (size_t i = 0; i < s.points.size(); ++i)
    if (!same_point(s.points[i], again.points[i])) __builtin_trap();
  std::vector<Eigen::Vector3d> truth_again;
  if (!calib::read_bench_truth(out_path, again, truth_again, truth_error) || truth_again.size() != fields.size())
    __builtin_trap();
  for (size_t i = 0; i < fields.size(); ++i)
    for (int k = 0; k < 3; ++k)
      if (!same_to(fields[i](k), truth_again[i](k), 4)) __builtin_trap();
  return 0;
}

// magstride-bench-sim: a simulated bench session for calib/: a gantry moves
// the finite (cylinder) magnet around a fixed LIS3MDL and logs the averaged
// readings (docs/calibration.md, "Bench CSV"). The truth is richer than any
// model calib/ fits: a finite magnet mounted off-centre and tilted, gantry
// position error, sensor noise, quantisation, saturation, soft and hard iron,
// and the Earth's field.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <Eigen/Geometry>

#include "calib/bench_data.h"
#include "tools/sim/magnetics.h"
#include "tools/sim/params_file.h"
#include "tools/sim/sensor_models.h"

#ifndef MAGSTRIDE_SOURCE_DIR
#define MAGSTRIDE_SOURCE_DIR "."
#endif

using namespace magstride;
using namespace magstride::sim;

namespace {

const char* kUsage = R"(usage: magstride-bench-sim -o OUT.csv [options]

Simulates a bench calibration session of the boot magnet: positions of the
magnetometer relative to the magnet (magnet frame) and the averaged raw
readings, as calib/ reads them. Extra columns true_bx_uT.. hold the noiseless
reading at the logged position (what a perfect model would predict).

  -o, --output FILE     output CSV (written atomically)
  --points N            number of positions (default 3000)
  --pattern P           shells (default): log-spaced shells, Fibonacci points;
                        grid: a cubic grid; random: log-uniform radius
  --r-min M, --r-max M  range of distances (default 0.05 0.60)
  --samples N           readings averaged per position (default 256: 1.7 s at 155 Hz)
  --rig-sigma-m S       gantry position error, 1-sigma per axis (default 2e-4)
  --mount-offset-m S    magnet centre off the rig's origin (default 5e-4)
  --mount-tilt-deg D    magnet axis tilt from the rig's z (default 1)
  --rotate              turn the magnet to a random orientation at each position
                        (writes rx_rad,ry_rad,rz_rad)
  --mag FILE            magnetometer parameters (default tools/params/lis3mdl.params)
  --seed N              random seed (default 1)
  --quiet               no progress on stderr
  -h, --help            this text
)";

[[noreturn]] void die(const std::string& msg) {
  std::fprintf(stderr, "magstride-bench-sim: %s\n", msg.c_str());
  std::exit(2);
}

double num(const char* s, const char* what) {
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || !std::isfinite(v)) die(std::string("bad value for ") + what + ": '" + s + "'");
  return v;
}

Eigen::Vector3d random_unit(Rng& rng) {
  Eigen::Vector3d v(rng.normal(), rng.normal(), rng.normal());
  return v.normalized();
}

}  // namespace

int main(int argc, char** argv) {
  std::string out_path, pattern = "shells";
  std::string mag_path = std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/params/lis3mdl.params";
  int points = 3000, samples = 256;
  double r_min = 0.05, r_max = 0.60, rig_sigma = 2e-4, mount_offset = 5e-4, tilt_deg = 1.0;
  bool rotate = false, quiet = false;
  uint64_t seed = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) die("missing value after " + a);
      return argv[++i];
    };
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a == "-o" || a == "--output") out_path = next();
    else if (a == "--points") points = static_cast<int>(num(next(), "--points"));
    else if (a == "--pattern") pattern = next();
    else if (a == "--r-min") r_min = num(next(), "--r-min");
    else if (a == "--r-max") r_max = num(next(), "--r-max");
    else if (a == "--samples") samples = static_cast<int>(num(next(), "--samples"));
    else if (a == "--rig-sigma-m") rig_sigma = num(next(), "--rig-sigma-m");
    else if (a == "--mount-offset-m") mount_offset = num(next(), "--mount-offset-m");
    else if (a == "--mount-tilt-deg") tilt_deg = num(next(), "--mount-tilt-deg");
    else if (a == "--rotate") rotate = true;
    else if (a == "--mag") mag_path = next();
    else if (a == "--seed") seed = static_cast<uint64_t>(num(next(), "--seed"));
    else if (a == "--quiet") quiet = true;
    else die("unknown option '" + a + "' (see --help)");
  }
  if (out_path.empty()) die("no output file (-o); see --help");
  if (points < 4) die("--points must be at least 4");
  if (samples < 1) die("--samples must be at least 1");
  if (!(r_min > 0.0 && r_max > r_min)) die("need 0 < --r-min < --r-max");
  if (pattern != "shells" && pattern != "grid" && pattern != "random") die("unknown --pattern '" + pattern + "'");

  std::string error;
  ParamsFile mag_params;
  if (!mag_params.load(mag_path, error)) die(error);
  const MagSpec spec = MagSpec::from_params(mag_params);
  Rng rng(seed);
  MagnetometerModel sensor(spec, false, rng);
  CylinderMagnet magnet;
  magnet.build();

  // How the magnet actually sits on the rig, and the Earth's field in the
  // sensor's frame (the sensor does not move).
  const Eigen::Vector3d mount_c = mount_offset * random_unit(rng);
  const Eigen::Matrix3d mount_R =
      Eigen::AngleAxisd(tilt_deg * M_PI / 180.0, random_unit(rng).cross(Eigen::Vector3d::UnitZ()).normalized())
          .toRotationMatrix();
  const Eigen::Vector3d earth_uT = 49.0 * random_unit(rng);
  auto true_magnet_field = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector3d(mount_R * magnet.field_uT(mount_R.transpose() * (p - mount_c)));
  };

  // Positions.
  std::vector<Eigen::Vector3d> pos;
  if (pattern == "shells") {
    const int shells = std::max(2, static_cast<int>(std::lround(2.0 * std::log(r_max / r_min) / std::log(1.25) / 2.0)) + 1);
    const int per = std::max(1, points / shells);
    for (int s = 0; s < shells && static_cast<int>(pos.size()) < points; ++s) {
      const double r = r_min * std::pow(r_max / r_min, double(s) / double(shells - 1));
      const Eigen::Matrix3d turn =
          Eigen::Quaterniond(Eigen::Vector4d(rng.normal(), rng.normal(), rng.normal(), rng.normal()).normalized())
              .toRotationMatrix();  // a random turn per shell, so shells do not line up
      const int count = s + 1 == shells ? points - static_cast<int>(pos.size()) : per;
      for (int k = 0; k < count; ++k) {
        const double z = 1.0 - (2.0 * k + 1.0) / count;
        const double phi = k * M_PI * (3.0 - std::sqrt(5.0));
        const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
        pos.push_back(r * (turn * Eigen::Vector3d(rho * std::cos(phi), rho * std::sin(phi), z)));
      }
    }
  } else if (pattern == "grid") {
    const double vol = 4.0 / 3.0 * M_PI * (r_max * r_max * r_max - r_min * r_min * r_min);
    const double h = std::cbrt(vol / points);
    const int n = static_cast<int>(std::ceil(r_max / h));
    for (int i = -n; i <= n; ++i)
      for (int j = -n; j <= n; ++j)
        for (int k = -n; k <= n; ++k) {
          const Eigen::Vector3d p(i * h, j * h, k * h);
          if (p.norm() >= r_min && p.norm() <= r_max) pos.push_back(p);
        }
  } else {
    for (int k = 0; k < points; ++k)
      pos.push_back(r_min * std::pow(r_max / r_min, rng.uniform()) * random_unit(rng));
  }

  calib::BenchSession session;
  session.has_rotation = rotate;
  std::vector<Eigen::Vector3d> truth;
  const size_t report = std::max<size_t>(1, pos.size() / 10);
  for (size_t i = 0; i < pos.size(); ++i) {
    calib::BenchPoint bp;
    bp.pos_m = pos[i];
    bp.samples = samples;
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    if (rotate) {
      const Eigen::AngleAxisd aa(rng.uniform(0.0, M_PI), random_unit(rng));
      R = aa.toRotationMatrix();
      bp.rotvec_rad = aa.angle() * aa.axis();
    }
    const Eigen::Vector3d actual = pos[i] + rig_sigma * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    const Eigen::Vector3d field_sensor = R * true_magnet_field(actual) + earth_uT;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int s = 0; s < samples; ++s) sum += sensor.measure(field_sensor, rng);
    bp.field_uT = sum / samples;
    truth.push_back(sensor.soft_iron() * (R * true_magnet_field(pos[i]) + earth_uT) + sensor.hard_iron_uT());
    session.points.push_back(bp);
    if (!quiet && (i + 1) % report == 0)
      std::fprintf(stderr, "magstride-bench-sim: %zu/%zu positions\n", i + 1, pos.size());
  }
  if (!calib::write_bench_csv(out_path, session, error, &truth)) die(error);
  if (!quiet)
    std::fprintf(stderr, "magstride-bench-sim: wrote %s (%zu positions, %llu saturated readings, moment %.3f A m^2)\n",
                 out_path.c_str(), pos.size(), static_cast<unsigned long long>(sensor.saturated_samples()),
                 magnet.moment_Am2());
  return 0;
}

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
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Geometry>

#include "calib/bench_data.h"
#include "tools/common/cli_number.h"
#include "tools/common/params_file.h"
#include "tools/sim/magnetics.h"
#include "tools/sim/sensor_models.h"

#ifndef MAGSTRIDE_SOURCE_DIR
#define MAGSTRIDE_SOURCE_DIR "."
#endif

using namespace magstride;
using namespace magstride::sim;

namespace {

const char* kDescription =
    "magstride-bench-sim: simulates a bench calibration session of the boot magnet: positions of\n"
    "the magnetometer relative to the magnet (magnet frame) and the averaged raw readings, as\n"
    "calib/ reads them. Extra columns true_bx_uT.. hold the noiseless reading at the logged\n"
    "position (what a perfect model would predict).";

struct Options {
  std::string output_path, pattern = "shells";
  std::string mag_path = std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/params/lis3mdl.params";
  int points = 3000, samples = 256;
  double r_min_m = 0.05, r_max_m = 0.60, rig_sigma_m = 2e-4, mount_offset_m = 5e-4, tilt_deg = 1.0;
  bool rotate = false, quiet = false;
  uint64_t seed = 1;
};

[[noreturn]] void die(const std::string& msg) {
  std::fprintf(stderr, "magstride-bench-sim: %s\n", msg.c_str());
  std::exit(2);
}

void add_options(CLI::App& app, Options& o) {
  // A repeated option: the last one counts.
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.add_option("-o,--output", o.output_path, "output CSV (written atomically)")->required()->type_name("FILE");
  cli::add_count(app, "--points", o.points, "number of positions, at least 4 (default 3000)");
  app.add_option("--pattern", o.pattern,
                 "shells (default): log-spaced shells, Fibonacci points;\n"
                 "grid: a cubic grid; random: log-uniform radius")
      ->check(CLI::IsMember({"shells", "grid", "random"}))->type_name("P");
  cli::add_number(app, "--r-min", o.r_min_m, "smallest distance, m (default 0.05)")->type_name("M");
  cli::add_number(app, "--r-max", o.r_max_m, "largest distance, m (default 0.60)")->type_name("M");
  cli::add_count(app, "--samples", o.samples, "readings averaged per position (default 256: 1.7 s at 155 Hz)");
  cli::add_number(app, "--rig-sigma-m", o.rig_sigma_m, "gantry position error, 1-sigma per axis (default 2e-4)")
      ->type_name("S");
  cli::add_number(app, "--mount-offset-m", o.mount_offset_m, "magnet centre off the rig's origin (default 5e-4)")
      ->type_name("S");
  cli::add_number(app, "--mount-tilt-deg", o.tilt_deg, "magnet axis tilt from the rig's z (default 1)")
      ->type_name("D");
  app.add_flag("--rotate", o.rotate,
               "turn the magnet to a random orientation at each position\n(writes rx_rad,ry_rad,rz_rad)");
  app.add_option("--mag", o.mag_path, "magnetometer parameters (default tools/params/lis3mdl.params)")
      ->type_name("FILE");
  cli::add_seed(app, o.seed, "random seed (default 1)");
  app.add_flag("--quiet", o.quiet, "no progress on stderr");
}

// Returns -1 to go on, else the exit status (0 after --help, 2 on bad input).
int parse_command_line(int argc, char** argv, Options& o) {
  CLI::App app{kDescription, "magstride-bench-sim"};
  add_options(app, o);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "magstride-bench-sim: %s (see --help)\n", e.what());
    return 2;
  }
  if (o.points < 4) die("--points must be at least 4");
  if (o.samples < 1) die("--samples must be at least 1");
  if (!(o.r_min_m > 0.0 && o.r_max_m > o.r_min_m)) die("need 0 < --r-min < --r-max");
  return -1;
}

Eigen::Vector3d random_unit(Rng& rng) {
  Eigen::Vector3d v(rng.normal(), rng.normal(), rng.normal());
  return v.normalized();
}

// Log-spaced shells of Fibonacci points, each shell turned at random so that
// the shells do not line up.
std::vector<Eigen::Vector3d> shell_positions(const Options& o, Rng& rng) {
  std::vector<Eigen::Vector3d> pos;
  const double r_min = o.r_min_m, r_max = o.r_max_m;
  const int shells =
      std::max(2, static_cast<int>(std::lround(2.0 * std::log(r_max / r_min) / std::log(1.25) / 2.0)) + 1);
  const int per = std::max(1, o.points / shells);
  for (int s = 0; s < shells && static_cast<int>(pos.size()) < o.points; ++s) {
    const double r = r_min * std::pow(r_max / r_min, double(s) / double(shells - 1));
    const Eigen::Matrix3d turn =
        Eigen::Quaterniond(Eigen::Vector4d(rng.normal(), rng.normal(), rng.normal(), rng.normal()).normalized())
            .toRotationMatrix();
    const int count = s + 1 == shells ? o.points - static_cast<int>(pos.size()) : per;
    for (int k = 0; k < count; ++k) {
      const double z = 1.0 - (2.0 * k + 1.0) / count;
      const double phi = k * M_PI * (3.0 - std::sqrt(5.0));
      const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
      pos.push_back(r * (turn * Eigen::Vector3d(rho * std::cos(phi), rho * std::sin(phi), z)));
    }
  }
  return pos;
}

// A cubic grid clipped to the shell between r_min and r_max, spaced for about
// `points` positions.
std::vector<Eigen::Vector3d> grid_positions(const Options& o) {
  std::vector<Eigen::Vector3d> pos;
  const double r_min = o.r_min_m, r_max = o.r_max_m;
  const double vol = 4.0 / 3.0 * M_PI * (r_max * r_max * r_max - r_min * r_min * r_min);
  const double h = std::cbrt(vol / o.points);
  const int n = static_cast<int>(std::ceil(r_max / h));
  for (int i = -n; i <= n; ++i)
    for (int j = -n; j <= n; ++j)
      for (int k = -n; k <= n; ++k) {
        const Eigen::Vector3d p(i * h, j * h, k * h);
        if (p.norm() >= r_min && p.norm() <= r_max) pos.push_back(p);
      }
  return pos;
}

std::vector<Eigen::Vector3d> positions(const Options& o, Rng& rng) {
  if (o.pattern == "shells") return shell_positions(o, rng);
  if (o.pattern == "grid") return grid_positions(o);
  std::vector<Eigen::Vector3d> pos;
  for (int k = 0; k < o.points; ++k)
    pos.push_back(o.r_min_m * std::pow(o.r_max_m / o.r_min_m, rng.uniform()) * random_unit(rng));
  return pos;
}

// How the magnet actually sits on the rig, and the Earth's field in the
// sensor's frame (the sensor does not move).
struct Rig {
  Rig(const Options& o, Rng& rng)
      : mount_centre_m(o.mount_offset_m * random_unit(rng)),
        mount_R(Eigen::AngleAxisd(o.tilt_deg * M_PI / 180.0,
                                  random_unit(rng).cross(Eigen::Vector3d::UnitZ()).normalized())
                    .toRotationMatrix()),
        earth_uT(49.0 * random_unit(rng)) {
    magnet.build();
  }
  Eigen::Vector3d magnet_field_uT(const Eigen::Vector3d& p_m) const {
    return Eigen::Vector3d(mount_R * magnet.field_uT(mount_R.transpose() * (p_m - mount_centre_m)));
  }
  CylinderMagnet magnet;
  Eigen::Vector3d mount_centre_m;
  Eigen::Matrix3d mount_R;
  Eigen::Vector3d earth_uT;
};

// One logged position: the gantry's error, the magnet's turn if any, and the
// averaged readings; `truth` gets the noiseless reading at the logged position.
calib::BenchPoint measure_point(const Options& o, const Rig& rig, const Eigen::Vector3d& pos_m,
                                MagnetometerModel& sensor, Rng& rng, Eigen::Vector3d& truth) {
  calib::BenchPoint bp;
  bp.pos_m = pos_m;
  bp.samples = o.samples;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  if (o.rotate) {
    const Eigen::AngleAxisd aa(rng.uniform(0.0, M_PI), random_unit(rng));
    R = aa.toRotationMatrix();
    bp.rotvec_rad = aa.angle() * aa.axis();
  }
  const Eigen::Vector3d actual = pos_m + o.rig_sigma_m * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
  const Eigen::Vector3d field_sensor = R * rig.magnet_field_uT(actual) + rig.earth_uT;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int s = 0; s < o.samples; ++s) sum += sensor.measure(field_sensor, rng);
  bp.field_uT = sum / o.samples;
  truth = sensor.soft_iron() * (R * rig.magnet_field_uT(pos_m) + rig.earth_uT) + sensor.hard_iron_uT();
  return bp;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (const int status = parse_command_line(argc, argv, o); status >= 0) return status;
  std::string error;
  ParamsFile mag_params;
  if (!mag_params.load(o.mag_path, error)) die(error);
  MagSpec spec;
  try {
    spec = MagSpec::from_params(mag_params);
  } catch (const std::exception& e) {
    die(e.what());
  }
  Rng rng(o.seed);
  MagnetometerModel sensor(spec, false, rng);
  const Rig rig(o, rng);
  const std::vector<Eigen::Vector3d> pos = positions(o, rng);

  calib::BenchSession session;
  session.has_rotation = o.rotate;
  std::vector<Eigen::Vector3d> truth(pos.size());
  const size_t report = std::max<size_t>(1, pos.size() / 10);
  for (size_t i = 0; i < pos.size(); ++i) {
    session.points.push_back(measure_point(o, rig, pos[i], sensor, rng, truth[i]));
    if (!o.quiet && (i + 1) % report == 0)
      std::fprintf(stderr, "magstride-bench-sim: %zu/%zu positions\n", i + 1, pos.size());
  }
  if (!calib::write_bench_csv(o.output_path, session, error, &truth)) die(error);
  if (!o.quiet)
    std::fprintf(stderr, "magstride-bench-sim: wrote %s (%zu positions, %llu saturated readings, moment %.3f A m^2)\n",
                 o.output_path.c_str(), pos.size(), static_cast<unsigned long long>(sensor.saturated_samples()),
                 rig.magnet.moment_Am2());
  return 0;
}

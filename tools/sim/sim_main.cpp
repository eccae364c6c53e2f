// magstride-sim: two-foot gait and sensor simulator with ground truth.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/nav/earth.h"
#include "host/recording/recording.h"
#include "tools/common/cli_number.h"
#include "tools/sim/gait.h"
#include "tools/sim/heel_strike.h"
#include "tools/sim/magnetics.h"
#include "tools/sim/sensor_models.h"

#ifndef MAGSTRIDE_SOURCE_DIR
#define MAGSTRIDE_SOURCE_DIR "."
#endif

using namespace magstride;
using namespace magstride::sim;

namespace {

const char* kDescription =
    "magstride-sim: simulates a two-foot walk (IMU on each boot, magnet on the left boot, a\n"
    "magnetometer on the right) and writes the sensor streams with the ground truth as CSV\n"
    "(docs/recording-format.md), plus OUT.json beside it with every parameter drawn.";

struct Options {
  std::string scenario, output_path;
  std::string imu_path = std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/params/adis16470.params";
  std::string mag_path = std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/params/lis3mdl.params";
  uint64_t seed = 1;
  bool ideal = false, quiet = false, heading_given = false;
  double stance_roll_rad = GaitParams().stance_roll_rad;
  double heel_rise_exit_factor = GaitParams().heel_rise_exit_factor;
  double rate_hz = 0.0;  // 0: the scenario's
  double anomaly_lo_uT = 5.0, anomaly_hi_uT = 20.0;
  double latitude_deg = 52.23, heading_deg = 0.0;
};

[[noreturn]] void die(const std::string& msg) {
  std::fprintf(stderr, "magstride-sim: %s\n", msg.c_str());
  std::exit(2);
}

std::string scenario_dir() { return std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/scenarios"; }

std::string resolve_scenario(const std::string& arg) {
  if (arg.find('/') != std::string::npos || arg.find(".scn") != std::string::npos) return arg;
  return scenario_dir() + "/" + arg + ".scn";
}

// Read from the tree, so that --help never names a scenario that is not there.
std::string scenario_names() {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(scenario_dir(), ec))
    if (e.path().extension() == ".scn") names.push_back(e.path().stem().string());
  std::sort(names.begin(), names.end());
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
  return list.empty() ? "none found in " + scenario_dir() : list;
}

constexpr double kAnyFinite = std::numeric_limits<double>::max();

void add_options(CLI::App& app, Options& o) {
  // A repeated option: the last one counts.
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.add_option("--scenario", o.scenario,
                 "a scenario file, or the name of one in tools/scenarios/:\n" + scenario_names())
      ->required()->type_name("NAME|FILE");
  app.add_option("-o,--output", o.output_path, "output CSV (written atomically; the sidecar OUT.json beside it)")
      ->required()->type_name("FILE");
  cli::add_seed(app, o.seed, "random seed (default 1): gait variation, sensor errors,\n"
                             "anomalies, initial heading");
  app.add_flag("--ideal", o.ideal,
               "noise-free sensors: no noise, bias, scale, quantisation,\n"
               "saturation, jitter or heel-strike transient");
  cli::add_number(app, "--rate", o.rate_hz, "IMU sample rate, 50 to 4000 Hz (default: the scenario's, else 400)",
                  50.0, 4000.0)->type_name("HZ");
  cli::add_number(app, "--stance-roll-rad", o.stance_roll_rad,
                  "the foot's toe-down roll over each rest before the heel rise,\n"
                  "0 to 0.3 rad (default 0.043, the real loops' median;\n"
                  "0: a stance that is still until the heel rise)", 0.0, 0.3)->type_name("R");
  cli::add_number(app, "--heel-rise-exit-factor", o.heel_rise_exit_factor,
                  "the heel rise ends turning at F x its mean rate, the push-off\n"
                  "starting at that rate, 0 to 3 (default 0: the foot stops an\n"
                  "instant between heel rise and toe-off)", 0.0, 3.0)->type_name("F");
  app.add_option("--imu", o.imu_path, "IMU parameter file (default tools/params/adis16470.params)")->type_name("FILE");
  app.add_option("--mag", o.mag_path, "magnetometer parameter file (default tools/params/lis3mdl.params)")
      ->type_name("FILE");
  app.add_option_function<std::vector<std::string>>(
         "--anomaly-uT",
         [&o](const std::vector<std::string>& v) {
           if (v.size() != 2) throw CLI::ValidationError("--anomaly-uT", "needs two values, LO HI");
           o.anomaly_lo_uT = cli::finite_number("--anomaly-uT", v[0], -kAnyFinite, kAnyFinite);
           o.anomaly_hi_uT = cli::finite_number("--anomaly-uT", v[1], -kAnyFinite, kAnyFinite);
           if (o.anomaly_lo_uT < 0 || o.anomaly_hi_uT < o.anomaly_lo_uT)
             throw CLI::ValidationError("--anomaly-uT", "needs 0 <= LO <= HI");
         },
         "indoor anomaly peak range at the foot, LO HI in uT\n(default 5 20; 0 0: none)")
      ->expected(2)->type_name("UT");
  cli::add_number(app, "--latitude-deg", o.latitude_deg, "latitude for gravity and Earth rotation (default 52.23)",
                  -90.0, 90.0)->type_name("DEG");
  cli::add_number(app, "--heading-deg", o.heading_deg, "initial walking direction, deg from east (default: random)")
      ->type_name("DEG");
  app.add_flag("--quiet", o.quiet, "no progress on stderr");
}

// Returns -1 to go on, else the exit status (0 after --help, 2 on bad input).
int parse_command_line(int argc, char** argv, Options& o) {
  CLI::App app{kDescription, "magstride-sim"};
  add_options(app, o);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "magstride-sim: %s (see --help)\n", e.what());
    return 2;
  }
  o.heading_given = app.count("--heading-deg") > 0;
  return -1;
}

Eigen::Matrix3d small_rotation(Rng& rng, double sigma_rad) {
  const Eigen::Vector3d rv(rng.normal(sigma_rad), rng.normal(sigma_rad), rng.normal(sigma_rad));
  return Eigen::AngleAxisd(rv.norm(), rv.norm() > 0 ? rv.normalized() : Eigen::Vector3d::UnitZ())
      .toRotationMatrix();
}

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

// The seed's independent streams. Each fork advances the master, so the
// order here (declaration order) is part of what a seed means.
struct RandomStreams {
  explicit RandomStreams(uint64_t seed)
      : master(seed),
        gait(master.fork(1)),
        imu{master.fork(2), master.fork(3)},
        mag(master.fork(4)),
        world(master.fork(5)),
        mount(master.fork(6)),
        time(master.fork(7)),
        heel_strike(master.fork(8)) {}
  Rng master, gait;
  std::array<Rng, 2> imu;
  Rng mag, world, mount, time, heel_strike;
};

// Where the sensors and the magnet sit on the boots (foot frame: x forward
// from the heel, y left, z up; the others in the IMU's body frame).
struct BootLayout {
  Eigen::Vector3d imu_in_foot_m{0.12, 0.0, 0.07};              // on the instep
  Eigen::Vector3d mag_from_imu_body_m{0.0, -0.03, 0.0};        // right boot, medial side of the board
  Eigen::Vector3d magnet_from_imu_body_m{0.0, -0.04, -0.02};   // left boot, medial side
  Eigen::Vector3d magnet_axis_body{0.0, -1.0, 0.0};            // pointing at the other foot
};

struct ColumnLayout {
  std::vector<std::string> names;
  std::vector<int> decimals;
  void add(const std::string& name, int digits) {
    names.push_back(name);
    decimals.push_back(digits);
  }
};

const char* const kFootPrefix[2] = {"l_", "r_"};

// docs/recording-format.md: time, both IMUs, the magnetometer, then the truth.
ColumnLayout csv_columns() {
  ColumnLayout c;
  c.add("t_s", 6);
  for (const char* foot : kFootPrefix) {
    for (const char* axis : {"ax_mps2", "ay_mps2", "az_mps2"}) c.add(std::string(foot) + axis, 6);
    for (const char* axis : {"gx_radps", "gy_radps", "gz_radps"}) c.add(std::string(foot) + axis, 7);
  }
  for (const char* axis : {"r_mx_uT", "r_my_uT", "r_mz_uT"}) c.add(axis, 4);
  for (const char* foot : kFootPrefix) {
    for (const char* axis : {"gt_x_m", "gt_y_m", "gt_z_m"}) c.add(std::string(foot) + axis, 6);
    for (const char* part : {"gt_qw", "gt_qx", "gt_qy", "gt_qz"}) c.add(std::string(foot) + part, 9);
    c.add(std::string(foot) + "gt_stance", 0);
  }
  for (const char* axis : {"gt_magnet_x_uT", "gt_magnet_y_uT", "gt_magnet_z_uT"}) c.add(axis, 4);
  c.add("r_mag_t_s", 6);  // the magnetometer sample's own instant (data-ready capture)
  // Last, so that the columns before it are where they were: the route
  // command in progress (MotionCode; the sidecar's motion_codes names them).
  c.add("gt_motion", 0);
  return c;
}

// The magnetometer's reading, when one fell due since the previous row.
struct MagnetometerSample {
  Eigen::Vector3d reading_uT = Eigen::Vector3d::Constant(NAN);
  double t_s = NAN;
};

class Simulation {
 public:
  Simulation(const Options& options, const Scenario& scenario, const ImuSpec& imu_spec, const MagSpec& mag_spec);
  // Writes every sample to `path`; false and `error` when it cannot.
  bool write_csv(const std::string& path, std::string& error);
  // Everything a consumer needs to interpret or reproduce the run.
  nlohmann::json sidecar(const std::string& scenario_name) const;

 private:
  MagnetometerSample sample_magnetometer(double t_s);
  // The IMU's six readings for one foot, into row[0..5].
  void sample_imu(int foot, const FootPose& pose, double t_s, double* row);
  void write_truth(const FootPose (&pose)[2], const MagnetometerSample& mag, double t_s, double* row) const;
  nlohmann::json imu_json() const;
  nlohmann::json magnetics_json() const;

  const Options& options_;
  const ImuSpec imu_spec_;
  const MagSpec mag_spec_;
  const BootLayout boot_;
  RandomStreams rng_;
  double heading_deg_, gravity_mps2_;
  Eigen::Vector3d earth_rate_n_radps_;
  GaitParams gait_;
  double foot_length_nominal_m_;
  std::unique_ptr<GaitPlan> plan_;
  std::array<Eigen::Matrix3d, 2> mount_;
  CylinderMagnet magnet_;
  Eigen::Matrix3d R_magnet_from_body_;
  MagneticWorld world_;
  std::array<TriadModel, 2> accel_, gyro_;
  MagnetometerModel magnetometer_;
  HeelStrikeTransient heel_strike_;
  double clock_factor_, dt_s_;
  double next_mag_t_s_ = 0.0;
  Eigen::Vector3d last_magnet_field_uT_ = Eigen::Vector3d::Constant(NAN);
  size_t n_samples_ = 0;
};

// The draws happen in this order; a stream's draws after its first use must
// stay in the same order for a seed to give the same walk.
Simulation::Simulation(const Options& o, const Scenario& scenario, const ImuSpec& imu_spec, const MagSpec& mag_spec)
    : options_(o),
      imu_spec_(imu_spec),
      mag_spec_(mag_spec),
      rng_(o.seed),
      heading_deg_(o.heading_given ? o.heading_deg : rng_.gait.uniform(0.0, 360.0)),
      gravity_mps2_(EarthModel::normal_gravity_mps2(o.latitude_deg * M_PI / 180.0, 0.0)),
      earth_rate_n_radps_(EarthModel::earth_rate_n_radps(o.latitude_deg * M_PI / 180.0)),
      accel_{TriadModel(imu_spec.accel, o.ideal, rng_.imu[0]), TriadModel(imu_spec.accel, o.ideal, rng_.imu[1])},
      gyro_{TriadModel(imu_spec.gyro, o.ideal, rng_.imu[0]), TriadModel(imu_spec.gyro, o.ideal, rng_.imu[1])},
      magnetometer_(mag_spec, o.ideal, rng_.mag),
      heel_strike_(imu_spec),
      clock_factor_(o.ideal ? 1.0 : 1.0 + rng_.time.normal(imu_spec.clock_error_ppm * 1e-6)),
      dt_s_(clock_factor_ / o.rate_hz) {
  gait_.stance_roll_rad = o.stance_roll_rad;
  gait_.heel_rise_exit_factor = o.heel_rise_exit_factor;
  // The wearer's boot size (both boots alike): it places the forefoot the
  // heel rises about. The estimator knows only the boot design's nominal
  // figure (written to the sidecar), so its rocker lever is off by the
  // draw. 1.5 cm at 1 sigma spans about EU sizes 40 to 46 at 2 sigma. Its
  // own fork: the draw leaves every other stream of a seed as it was.
  foot_length_nominal_m_ = gait_.foot_length_m;
  Rng boot_rng = rng_.master.fork(9);
  gait_.foot_length_m = std::clamp(foot_length_nominal_m_ + boot_rng.normal(0.015), 0.22, 0.30);
  // The firefighter motions' draws (run, crawl, ladder, kneel) have their own fork, after every
  // other: walks without them are as they were.
  plan_ = std::make_unique<GaitPlan>(scenario, gait_, heading_deg_ * M_PI / 180.0, rng_.gait, rng_.master.fork(10));

  for (auto& m : mount_) m = o.ideal ? Eigen::Matrix3d::Identity() : small_rotation(rng_.mount, 2.0 * M_PI / 180.0);
  magnet_.build();
  R_magnet_from_body_ =
      Eigen::Quaterniond::FromTwoVectors(boot_.magnet_axis_body, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  world_.set_earth(50.0, 67.5, 6.0);  // central Poland (IGRF, 2025): ~50 uT, I 67.5, D 6 E
  std::vector<Eigen::Vector3d> floor;
  for (const auto& m : plan_->motions(1)) floor.push_back(m.heel_to_m);
  if (o.anomaly_hi_uT > 0) world_.add_anomalies(floor, 2.0, o.anomaly_lo_uT, o.anomaly_hi_uT, rng_.world);
}

// Evaluated at the magnetometer's own instant, the magnet's field on its own
// kept for the truth columns.
MagnetometerSample Simulation::sample_magnetometer(double t_s) {
  MagnetometerSample s;
  if (t_s < next_mag_t_s_) return s;
  const double tm = next_mag_t_s_;
  s.t_s = std::round(tm * 1e6) * 1e-6;  // a timer capture on the data-ready line: the instant, to 1 us
  next_mag_t_s_ += magnetometer_.period_s();
  const FootPose pl = plan_->pose(0, tm, boot_.imu_in_foot_m, mount_[0]);
  const FootPose pr = plan_->pose(1, tm, boot_.imu_in_foot_m, mount_[1]);
  const Eigen::Vector3d p_sensor = pr.pos_m + pr.R_world_from_body * boot_.mag_from_imu_body_m;
  const Eigen::Vector3d p_magnet = pl.pos_m + pl.R_world_from_body * boot_.magnet_from_imu_body_m;
  const Eigen::Matrix3d R_world_from_magnet = pl.R_world_from_body * R_magnet_from_body_.transpose();
  const Eigen::Vector3d b_magnet_world =
      R_world_from_magnet * magnet_.field_uT(R_world_from_magnet.transpose() * (p_sensor - p_magnet));
  const Eigen::Vector3d b_world = world_.ambient_uT(p_sensor) + b_magnet_world;
  last_magnet_field_uT_ = pr.R_world_from_body.transpose() * b_magnet_world;
  s.reading_uT = magnetometer_.measure(pr.R_world_from_body.transpose() * b_world, rng_.mag);
  return s;
}

void Simulation::sample_imu(int foot, const FootPose& pose, double t_s, double* row) {
  Eigen::Vector3d a_world = pose.accel_mps2;
  if (!options_.ideal)
    a_world.z() +=
        heel_strike_.vertical_accel_mps2(foot, pose.heel_strike_time_s, t_s, rng_.heel_strike, pose.heel_strike_scale);
  const Eigen::Matrix3d Rt = pose.R_world_from_body.transpose();
  const Eigen::Vector3d f_b = Rt * (a_world + Eigen::Vector3d(0, 0, gravity_mps2_));
  const Eigen::Vector3d w_b = pose.omega_b_radps + Rt * earth_rate_n_radps_;
  const Eigen::Vector3d fm = accel_[foot].measure(f_b, dt_s_, rng_.imu[foot]);
  const Eigen::Vector3d wm = gyro_[foot].measure(w_b, dt_s_, rng_.imu[foot]);
  for (int i = 0; i < 3; ++i) row[i] = fm(i);
  for (int i = 0; i < 3; ++i) row[3 + i] = wm(i);
}

void Simulation::write_truth(const FootPose (&pose)[2], const MagnetometerSample& mag, double t_s,
                             double* row) const {
  size_t c = 0;
  for (const FootPose& p : pose) {
    const Eigen::Quaterniond q(p.R_world_from_body);
    for (int i = 0; i < 3; ++i) row[c++] = p.pos_m(i);
    row[c++] = q.w();
    row[c++] = q.x();
    row[c++] = q.y();
    row[c++] = q.z();
    row[c++] = p.still ? 1.0 : 0.0;
  }
  const bool has_mag = !std::isnan(mag.reading_uT(0));
  for (int i = 0; i < 3; ++i) row[c++] = has_mag ? last_magnet_field_uT_(i) : NAN;
  row[c++] = has_mag ? mag.t_s : NAN;
  row[c++] = plan_->motion_code(t_s);
}

bool Simulation::write_csv(const std::string& path, std::string& error) {
  const ColumnLayout columns = csv_columns();
  rec::CsvWriter out;
  if (!out.open(path, columns.names, columns.decimals, error)) return false;
  std::vector<double> row(columns.names.size());
  const double duration_s = plan_->duration_s();
  n_samples_ = size_t(duration_s / dt_s_) + 1;
  const size_t progress_step = std::max<size_t>(1, n_samples_ / 10);
  for (size_t k = 0; k < n_samples_; ++k) {
    const double t = double(k) * dt_s_;
    const double latency_s =
        options_.ideal ? 0.0 : 20e-6 + std::fabs(rng_.time.normal(imu_spec_.timestamp_jitter_s));
    row[0] = std::round((t + latency_s) * 1e6) * 1e-6;
    const MagnetometerSample mag = sample_magnetometer(t);
    FootPose pose[2];
    for (int f = 0; f < 2; ++f) {
      pose[f] = plan_->pose(f, t, boot_.imu_in_foot_m, mount_[f]);
      sample_imu(f, pose[f], t, &row[1 + 6 * f]);
    }
    for (int i = 0; i < 3; ++i) row[13 + i] = mag.reading_uT(i);
    write_truth(pose, mag, t, &row[16]);
    out.row(row.data());
    if (!options_.quiet && k % progress_step == 0)
      std::fprintf(stderr, "magstride-sim: %3d%% (%.0f of %.0f s)\r", int(100 * k / n_samples_), t, duration_s);
  }
  if (!out.close(error)) return false;
  if (!options_.quiet)
    std::fprintf(stderr, "magstride-sim: 100%%, %zu samples, %.1f s, route %.1f m -> %s\n", n_samples_, duration_s,
                 plan_->route_length_m(), path.c_str());
  return true;
}

nlohmann::json Simulation::imu_json() const {
  nlohmann::json js = {{"part", imu_spec_.part}, {"datasheet", imu_spec_.datasheet},
                       {"params_file", options_.imu_path}, {"clock_factor", clock_factor_}};
  for (int f = 0; f < 2; ++f) {
    js[kFootPrefix[f]] = {{"accel_turn_on_bias_mps2", vec(accel_[f].turn_on_bias())},
                          {"gyro_turn_on_bias_radps", vec(gyro_[f].turn_on_bias())},
                          {"accel_saturated_samples", accel_[f].saturated_samples()},
                          {"gyro_saturated_samples", gyro_[f].saturated_samples()}};
  }
  return js;
}

nlohmann::json Simulation::magnetics_json() const {
  nlohmann::json js;
  js["magnetometer"] = {{"part", mag_spec_.part}, {"datasheet", mag_spec_.datasheet},
                        {"foot", "right"}, {"odr_hz", 1.0 / magnetometer_.period_s()},
                        {"position_in_imu_body_m", vec(boot_.mag_from_imu_body_m)},
                        {"hard_iron_uT", vec(magnetometer_.hard_iron_uT())},
                        {"saturated_samples", magnetometer_.saturated_samples()}};
  js["magnet"] = {{"model", "cylinder as a sum of dipoles"}, {"foot", "left"},
                  {"diameter_m", magnet_.diameter_m}, {"height_m", magnet_.height_m},
                  {"remanence_T", magnet_.remanence_T}, {"moment_Am2", magnet_.moment_Am2()},
                  {"dipoles", magnet_.dipole_count()},
                  {"position_in_imu_body_m", vec(boot_.magnet_from_imu_body_m)},
                  {"axis_in_imu_body", vec(boot_.magnet_axis_body)}};
  js["magnetic_world"] = {{"earth_enu_uT", vec(world_.earth_enu_uT)},
                          {"anomalies", world_.anomalies.size()},
                          {"anomaly_peak_uT", {options_.anomaly_lo_uT, options_.anomaly_hi_uT}}};
  return js;
}

nlohmann::json Simulation::sidecar(const std::string& scenario_name) const {
  nlohmann::json js = magnetics_json();
  js["name"] = scenario_name;
  js["set"] = "sim";
  js["split"] = "simulated";
  js["seed"] = options_.seed;
  js["ideal"] = options_.ideal;
  js["n_samples"] = n_samples_;
  js["duration_s"] = double(n_samples_ - 1) * dt_s_;
  js["rate_hz"] = options_.rate_hz;
  js["route_length_m"] = plan_->route_length_m();
  js["initial_heading_deg"] = heading_deg_;
  js["latitude_deg"] = options_.latitude_deg;
  js["gravity_mps2"] = gravity_mps2_;
  js["gait"] = {{"stance_roll_rad", gait_.stance_roll_rad},
                {"stance_roll_max_s", gait_.stance_roll_max_s},
                {"heel_rise_pitch_rad", gait_.heel_rise_pitch_rad},
                {"heel_rise_s", gait_.heel_rise_s},
                {"heel_rise_exit_factor", gait_.heel_rise_exit_factor}};
  js["motion_codes"] = nlohmann::json::object();
  for (int c = 0; c < kMotionCodeCount; ++c) js["motion_codes"][std::to_string(c)] = motion_name(c);
  const MotionDraws& d = plan_->draws();
  js["motion_draws"] = {{"run_speed_mps", d.run_speed_mps}, {"run_cadence_hz", d.run_cadence_hz},
                        {"run_rest_s", d.run_rest_s}, {"run_strike_scale", d.run_strike_scale},
                        {"run_forefoot", d.run_forefoot}, {"crawl_speed_mps", d.crawl_speed_mps},
                        {"crawl_knee_step_m", d.crawl_knee_step_m}, {"crawl_tilt_rad", d.crawl_tilt_rad},
                        {"crawl_roll_rad", d.crawl_roll_rad}, {"ladder_incline_rad", d.ladder_incline_rad},
                        {"ladder_period_s", d.ladder_period_s}, {"ladder_ball_fraction", d.ladder_ball_fraction},
                        {"ladder_pitch_rad", d.ladder_pitch_rad}, {"kneel_pitch_rad", d.kneel_pitch_rad},
                        {"kneel_foot", d.kneel_foot == 0 ? "left" : "right"}};
  const Eigen::Vector3d p0 = 0.5 * (plan_->rest_heel(0) + plan_->rest_heel(1));
  Eigen::Vector3d p1 = p0;
  const auto& ml = plan_->motions(0);
  const auto& mr = plan_->motions(1);
  if (!ml.empty() && !mr.empty()) p1 = 0.5 * (ml.back().heel_to_m + mr.back().heel_to_m);
  const bool loop = (p1 - p0).norm() < 0.05;
  js["ground_truth"] = {{"kind", "per-sample pose of both IMUs (simulator)"}, {"loop", loop},
                        {"end_minus_start_m", vec(p1 - p0)}};
  js["imu"] = imu_json();
  // The boot as designed: from the IMU to the forefoot's ground contact at
  // the nominal size, in the foot frame (the IMU's own mounting tilt unknown).
  js["boot"] = {{"forefoot_in_imu_body_m", vec(Eigen::Vector3d(foot_length_nominal_m_, 0.0, 0.0) - boot_.imu_in_foot_m)},
                {"nominal_foot_length_m", foot_length_nominal_m_},
                {"truth_foot_length_m", gait_.foot_length_m}};
  js["columns"] = csv_columns().names;
  return js;
}

// OUT.json beside OUT.csv, written atomically as the CSV is.
void write_sidecar(const std::string& csv_path, const nlohmann::json& js) {
  std::string side = csv_path;
  const auto dot = side.rfind(".csv");
  side = (dot == std::string::npos ? side : side.substr(0, dot)) + ".json";
  std::ofstream sj(side + ".partial");
  sj << js.dump(2) << "\n";
  sj.close();
  if (!sj || std::rename((side + ".partial").c_str(), side.c_str()) != 0) die(side + ": write failed");
}

void load_sensor_specs(const Options& o, ImuSpec& imu_spec, MagSpec& mag_spec) {
  std::string error;
  ParamsFile imu_params, mag_params;
  if (!imu_params.load(o.imu_path, error) || !mag_params.load(o.mag_path, error)) die(error);
  try {
    imu_spec = ImuSpec::from_params(imu_params);
    mag_spec = MagSpec::from_params(mag_params);
  } catch (const std::exception& e) {
    die(e.what());
  }
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  if (const int status = parse_command_line(argc, argv, options); status >= 0) return status;
  Scenario scenario;
  std::string error;
  if (!parse_scenario(resolve_scenario(options.scenario), scenario, error)) die(error);
  if (options.rate_hz <= 0) options.rate_hz = scenario.rate_hz;
  ImuSpec imu_spec;
  MagSpec mag_spec;
  load_sensor_specs(options, imu_spec, mag_spec);

  Simulation simulation(options, scenario, imu_spec, mag_spec);
  if (!simulation.write_csv(options.output_path, error)) die(error);
  write_sidecar(options.output_path, simulation.sidecar(scenario.name));
  return 0;
}

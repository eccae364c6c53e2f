// magstride-sil-pack: a recording (CSV + sidecar) to the SIL stream that the
// firmware's posix port and its Cortex-M7 image in QEMU read
// (common/protocol/sil_stream.h).
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "common/protocol/sil_stream.h"
#include "host/recording/recording.h"
#include "tools/eval/evaluation.h"

using namespace magstride;

namespace {

const char* kUsage = R"(usage: magstride-sil-pack RECORDING.csv -o STREAM.bin [options]

Packs a recording into the firmware's SIL stream: header (rate, latitude,
correction mode, magnet geometry from the sidecar, the rocker ZUPT's forefoot
lever and the clip repair as magstride-eval takes them: the sidecar's boot,
then the sensor's .nav in tools/params/nav), then one 72-byte record per
sample with both IMUs and the magnetometer.

  -o, --output FILE   output stream (written atomically)
  --mode M            classical | patent | fused | chain (default fused; needs the
                      sidecar's magnet geometry unless classical)
  --fit-delay N       samples between a stance end and its correction
                      (default 80: 200 ms at 400 Hz, the MCU's fit budget)
  --seconds S         only the first S seconds
  --latitude-deg D    latitude (default 52.23, as magstride-eval)
  --start-us T        the first record's time [us] (default: the recording's);
                      the rest keep their intervals (tools/soak joins walks
                      into one stream with it)
  --drop-left D       the left (remote) IMU's link lost for D seconds at a
                      time (flags bit 1: no left sample); 0: never (default)
  --drop-every M      ... about every M minutes (default 5): each outage
                      starts a uniform 0.5 M .. 1.5 M minutes after the last
                      one began (the first after the recording's start)
  --drop-seed N       the outages' random seed (default 1); same seed, same times
  -h, --help          this text
)";

[[noreturn]] void die(const std::string& m, int code = 2) {
  std::fprintf(stderr, "magstride-sil-pack: %s\n", m.c_str());
  std::exit(code);
}

}  // namespace

int main(int argc, char** argv) {
  std::string in_path, out_path, mode = "fused";
  int delay = 80;
  double seconds = -1, lat_deg = 52.23, drop_s = 0, drop_every_min = 5;
  long long start_us = -1;
  unsigned long drop_seed = 1;
  auto number = [](const std::string& opt, const std::string& v) {
    char* end = nullptr;
    const double x = std::strtod(v.c_str(), &end);
    if (v.empty() || *end || !std::isfinite(x)) die(opt + " " + v + ": not a number");
    return x;
  };
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) die("missing value after " + a);
      return argv[++i];
    };
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a == "-o" || a == "--output") out_path = next();
    else if (a == "--mode") mode = next();
    else if (a == "--fit-delay") delay = std::atoi(next().c_str());
    else if (a == "--seconds") seconds = std::atof(next().c_str());
    else if (a == "--latitude-deg") lat_deg = std::atof(next().c_str());
    else if (a == "--start-us") {
      const double v = number(a, next());
      if (v < 0 || v > 9e15) die("--start-us must be 0..9e15");
      start_us = static_cast<long long>(v);
    } else if (a == "--drop-left") {
      drop_s = number(a, next());
      if (drop_s < 0 || drop_s > 3600) die("--drop-left must be 0..3600 s");
    } else if (a == "--drop-every") {
      drop_every_min = number(a, next());
      if (!(drop_every_min > 0) || drop_every_min > 1e4) die("--drop-every must be > 0 minutes");
    } else if (a == "--drop-seed") drop_seed = static_cast<unsigned long>(number(a, next()));
    else if (!a.empty() && a[0] == '-') die("unknown option '" + a + "' (see --help)");
    else in_path = a;
  }
  if (in_path.empty() || out_path.empty()) die("need RECORDING.csv and -o STREAM.bin; see --help");
  if (delay < 0 || delay > 65535) die("--fit-delay must be 0..65535");
  rec::Recording r;
  std::string err;
  if (!rec::load_recording(in_path, r, err)) die(err, 1);
  SilHeader h;
  if (mode == "classical") h.mode = 0;
  else if (mode == "patent") h.mode = 1;
  else if (mode == "fused") h.mode = 2;
  else if (mode == "chain") h.mode = 3;
  else die("--mode must be classical, patent, fused or chain");
  h.feet_present = static_cast<uint8_t>((r.feet[0].present ? 1 : 0) | (r.feet[1].present ? 2 : 0));
  if (h.feet_present == 0) die(in_path + ": no IMU columns", 1);
  // The rate as magstride-eval takes it (the median interval).
  const double dt_s = eval::median_dt_s(r.time_us);
  if (!(dt_s > 0)) die(in_path + ": fewer than two increasing timestamps", 1);
  const double rate_hz = 1.0 / dt_s;
  h.rate_hz = static_cast<float>(rate_hz);
  h.latitude_rad = static_cast<float>(lat_deg * M_PI / 180.0);
  h.fit_delay_samples = static_cast<uint16_t>(delay);
  if (h.mode != 0) {
    RelPoseConfig<double> g;
    if (!r.has_sidecar || !eval::relpose_geometry_from_sidecar(r.sidecar, g, err)) die(in_path + ": " + err, 1);
    const Eigen::Vector3d axis = g.C_left_body_from_magnet.col(2);
    for (int i = 0; i < 3; ++i) {
      h.magnet_pos_left_body_m[i] = static_cast<float>(g.magnet_pos_left_body_m(i));
      h.magnet_axis_left_body[i] = static_cast<float>(axis(i));
      h.magnetometer_pos_right_body_m[i] = static_cast<float>(g.magnetometer_pos_right_body_m(i));
    }
    h.magnet_moment_Am2 = static_cast<float>(g.magnet_moment_Am2);
  }
  {
    // The boot's lever for the rocker ZUPT and the clip repair, as
    // magstride-eval takes them: the sidecar's boot, then the sensor's
    // parameter set (a later one wins; eval::param_value_ok has checked the
    // clip levels' signs).
    std::vector<std::pair<std::string, double>> params;
    std::string nav_path;
    if (!eval::recording_params(r, std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/params/nav", params, nav_path, err))
      die(err, 1);
    // Through eval's own configuration (its parameter names, its order,
    // its rate in double for the longest clipped run: never 0 in the
    // header, which would leave the firmware to convert the default from
    // the float rate).
    eval::EvalOptions opt;
    opt.params = params;
    const FootNavConfig<double>& foot = eval::default_config(opt, rate_hz).foot[0];
    for (int i = 0; i < 3; ++i) {
      h.forefoot_lever_b_m[i] = static_cast<float>(foot.forefoot_lever_b_m(i));
      h.accel_clip_mps2[i] = static_cast<float>(foot.clip.accel_mps2(i));
    }
    h.gyro_clip_radps = static_cast<float>(foot.clip.gyro_radps);
    h.clip_max_run = static_cast<uint16_t>(foot.clip.max_run);
    const auto finite = [](const float* v, int k) {
      for (int i = 0; i < k; ++i)
        if (!std::isfinite(v[i])) return false;
      return true;
    };
    if (!finite(h.forefoot_lever_b_m, 3) || !finite(&h.gyro_clip_radps, 1) || !finite(h.accel_clip_mps2, 3))
      die((nav_path.empty() ? in_path : nav_path) + ": a lever or clip level beyond a float's range", 1);
  }
  std::vector<uint8_t> body;
  size_t skipped = 0, dropped = 0, outages = 0;
  const int64_t t0 = r.time_us.empty() ? 0 : r.time_us.front();
  const int64_t shift_us = start_us >= 0 ? start_us - t0 : 0;
  // Outage starts on the recording's own clock (from its first sample), so
  // a seed says the same times whatever --start-us.
  std::mt19937_64 drop_rng(drop_seed);
  std::uniform_real_distribution<double> drop_gap(0.5, 1.5);
  double next_drop_s = drop_s > 0 ? drop_gap(drop_rng) * drop_every_min * 60.0 : HUGE_VAL, drop_end_s = -1;
  for (size_t k = 0; k < r.time_us.size(); ++k) {
    const double t_s = double(r.time_us[k] - t0) * 1e-6;
    if (seconds > 0 && t_s > seconds) break;
    PipelineInput<float> in;
    in.time_us = r.time_us[k] + shift_us;
    if (t_s >= next_drop_s) {
      drop_end_s = next_drop_s + drop_s;
      next_drop_s += drop_gap(drop_rng) * drop_every_min * 60.0;
      ++outages;
    }
    if (t_s < drop_end_s) {
      in.imu_valid[kLeftFoot] = false;
      ++dropped;
    }
    bool ok = true;
    for (int f = 0; f < kFootCount; ++f) {
      if (!r.feet[f].present) continue;
      in.imu[f].time_us = in.time_us;
      if (!in.imu_valid[f]) continue;  // zeros: no reading came
      in.imu[f].accel_b_mps2 = r.feet[f].accel_mps2[k].cast<float>();
      in.imu[f].gyro_b_radps = r.feet[f].gyro_radps[k].cast<float>();
      ok = ok && in.imu[f].accel_b_mps2.allFinite() && in.imu[f].gyro_b_radps.allFinite();
    }
    if (!ok) {
      ++skipped;
      continue;
    }
    if (r.feet[1].has_mag && r.feet[1].mag_uT[k].allFinite()) {
      in.mag_uT = r.feet[1].mag_uT[k].cast<float>();
      in.mag_valid = true;
      in.mag_age_us = rec::mag_age_us(r, k);
    }
    uint8_t rec_bytes[SilHeader::kRecordBytes];
    encode_sil_record(in, rec_bytes);
    body.insert(body.end(), rec_bytes, rec_bytes + sizeof rec_bytes);
  }
  h.records = static_cast<uint32_t>(body.size() / SilHeader::kRecordBytes);
  uint8_t hb[SilHeader::kBytes];
  encode_sil_header(h, hb);
  const std::string tmp = out_path + ".partial";
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) die(tmp + ": cannot open (" + std::strerror(errno) + ")", 1);
  bool ok = std::fwrite(hb, 1, sizeof hb, f) == sizeof hb && std::fwrite(body.data(), 1, body.size(), f) == body.size();
  ok = std::fclose(f) == 0 && ok;
  if (!ok || std::rename(tmp.c_str(), out_path.c_str()) != 0) {
    std::remove(tmp.c_str());
    die(out_path + ": write failed", 1);
  }
  std::fprintf(stderr,
               "magstride-sil-pack: %u records at %.1f Hz, mode %s, fit delay %d, clip repair gyro %g rad/s, "
               "accelerometer %g %g %g m/s^2 (0: off) (%zu NaN rows skipped); left IMU lost %zu times, "
               "%zu records\n",
               h.records, double(h.rate_hz), mode.c_str(), delay, double(h.gyro_clip_radps),
               double(h.accel_clip_mps2[0]), double(h.accel_clip_mps2[1]), double(h.accel_clip_mps2[2]), skipped,
               outages, dropped);
  return 0;
}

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

#include <CLI/CLI.hpp>

#include "common/protocol/sil_stream.h"
#include "host/recording/recording.h"
#include "tools/eval/evaluation.h"

using namespace magstride;

namespace {

struct PackOptions {
  std::string in_path, out_path, mode = "fused";
  int fit_delay_samples = 80;
  double seconds = -1, latitude_deg = 52.23;
  double start_us = -1;  // < 0: the recording's own times
  double drop_s = 0, drop_every_min = 5;
  unsigned long drop_seed = 1;
};

[[noreturn]] void die(const std::string& m, int code = 2) {
  std::fprintf(stderr, "magstride-sil-pack: %s\n", m.c_str());
  std::exit(code);
}

// A finite number in [lo, hi] ((lo, hi] if lo_open); CLI11's own Range
// lets a NaN through and prints its bounds in full.
CLI::Validator finite_in(double lo, double hi, bool lo_open = false) {
  char range[64];
  std::snprintf(range, sizeof range, "%s%g, %g]", lo_open ? "(" : "[", lo, hi);
  return CLI::Validator(
      [=](std::string& v) {
        char* end = nullptr;
        const double x = std::strtod(v.c_str(), &end);
        if (v.empty() || *end || !std::isfinite(x)) return v + " is not a finite number";
        const bool inside = (lo_open ? x > lo : x >= lo) && x <= hi;
        return inside ? std::string() : v + " is outside " + range;
      },
      range);
}

// Exits with 0 after --help, 2 on bad usage.
PackOptions parse_options(int argc, char** argv) {
  CLI::App app{
      "Packs a recording into the firmware's SIL stream: header (rate, latitude,\n"
      "correction mode, magnet geometry from the sidecar, the rocker ZUPT's forefoot\n"
      "lever and the clip repair as magstride-eval takes them: the sidecar's boot,\n"
      "then the sensor's .nav in tools/params/nav), then one 72-byte record per\n"
      "sample with both IMUs and the magnetometer.",
      "magstride-sil-pack"};
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.get_formatter()->column_width(22);
  PackOptions o;
  app.add_option("recording", o.in_path, "the recording (CSV with its sidecar)")->type_name("RECORDING.csv")->required();
  app.add_option("-o,--output", o.out_path, "output stream (written atomically)")->type_name("FILE")->required();
  app.add_option("--mode", o.mode,
                 "classical | patent | fused | chain (default fused; needs the\n"
                 "sidecar's magnet geometry unless classical)")
      ->type_name("M")
      ->check(CLI::IsMember({"classical", "patent", "fused", "chain"}));
  app.add_option("--fit-delay", o.fit_delay_samples,
                 "samples between a stance end and its correction\n"
                 "(default 80: 200 ms at 400 Hz, the MCU's fit budget)")
      ->type_name("N")
      ->check(CLI::Range(0, 65535));
  app.add_option("--seconds", o.seconds, "only the first S seconds")->type_name("S");
  app.add_option("--latitude-deg", o.latitude_deg, "latitude (default 52.23, as magstride-eval)")
      ->type_name("D")
      ->check(finite_in(-90, 90));
  app.add_option("--start-us", o.start_us,
                 "the first record's time [us] (default: the recording's);\n"
                 "the rest keep their intervals (tools/soak joins walks\n"
                 "into one stream with it)")
      ->type_name("T")
      ->check(finite_in(0, 9e15));
  app.add_option("--drop-left", o.drop_s,
                 "the left (remote) IMU's link lost for D seconds at a\n"
                 "time (flags bit 1: no left sample); 0: never (default)")
      ->type_name("D")
      ->check(finite_in(0, 3600));
  app.add_option("--drop-every", o.drop_every_min,
                 "... about every M minutes (default 5): each outage\n"
                 "starts a uniform 0.5 M .. 1.5 M minutes after the last\n"
                 "one began (the first after the recording's start)")
      ->type_name("M")
      ->check(finite_in(0, 1e4, true));
  app.add_option("--drop-seed", o.drop_seed, "the outages' random seed (default 1); same seed, same times")
      ->type_name("N");
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help
    std::exit(app.exit(e));
  } catch (const CLI::ParseError& e) {
    die(std::string(e.what()) + " (see --help)");
  }
  return o;
}

uint8_t mode_number(const std::string& mode) {
  if (mode == "classical") return 0;
  if (mode == "patent") return 1;
  if (mode == "fused") return 2;
  return 3;  // chain (parse_options let no other name through)
}

// The magnet and magnetometer geometry from the sidecar (any mode but classical).
void set_geometry(const rec::Recording& r, const std::string& in_path, SilHeader& h) {
  RelPoseConfig<double> g;
  std::string err;
  if (!r.has_sidecar || !eval::relpose_geometry_from_sidecar(r.sidecar, g, err)) die(in_path + ": " + err, 1);
  const Eigen::Vector3d axis = g.C_left_body_from_magnet.col(2);
  for (int i = 0; i < 3; ++i) {
    h.magnet_pos_left_body_m[i] = static_cast<float>(g.magnet_pos_left_body_m(i));
    h.magnet_axis_left_body[i] = static_cast<float>(axis(i));
    h.magnetometer_pos_right_body_m[i] = static_cast<float>(g.magnetometer_pos_right_body_m(i));
  }
  h.magnet_moment_Am2 = static_cast<float>(g.magnet_moment_Am2);
}

// The boot's lever for the rocker ZUPT and the clip repair, as magstride-eval
// takes them: the sidecar's boot, then the sensor's parameter set (a later
// one wins; eval::check_param has checked the clip levels' signs).
void set_lever_and_clip(const rec::Recording& r, const std::string& in_path, double rate_hz, SilHeader& h) {
  std::vector<std::pair<std::string, double>> params;
  std::string nav_path, err;
  if (!eval::recording_params(r, std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/params/nav", params, nav_path, err))
    die(err, 1);
  // Through eval's own configuration (its parameter names, its order, its
  // rate in double for the longest clipped run: never 0 in the header,
  // which would leave the firmware to convert the default from the float
  // rate).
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

SilHeader make_header(const rec::Recording& r, const PackOptions& o) {
  SilHeader h;
  h.mode = mode_number(o.mode);
  h.feet_present = static_cast<uint8_t>((r.feet[0].present ? 1 : 0) | (r.feet[1].present ? 2 : 0));
  if (h.feet_present == 0) die(o.in_path + ": no IMU columns", 1);
  // The rate as magstride-eval takes it (the median interval).
  const double dt_s = eval::median_dt_s(r.time_us);
  if (!(dt_s > 0)) die(o.in_path + ": fewer than two increasing timestamps", 1);
  const double rate_hz = 1.0 / dt_s;
  h.rate_hz = static_cast<float>(rate_hz);
  h.latitude_rad = static_cast<float>(o.latitude_deg * M_PI / 180.0);
  h.fit_delay_samples = static_cast<uint16_t>(o.fit_delay_samples);
  if (h.mode != 0) set_geometry(r, o.in_path, h);
  set_lever_and_clip(r, o.in_path, rate_hz, h);
  return h;
}

struct PackCounts {
  size_t skipped = 0, dropped = 0, outages = 0;
};

// One record per sample (NaN rows skipped), the left IMU's simulated
// outages applied.
std::vector<uint8_t> pack_records(const rec::Recording& r, const PackOptions& o, PackCounts& n) {
  std::vector<uint8_t> body;
  const int64_t t0 = r.time_us.empty() ? 0 : r.time_us.front();
  const int64_t shift_us = o.start_us >= 0 ? static_cast<long long>(o.start_us) - t0 : 0;
  // Outage starts on the recording's own clock (from its first sample), so
  // a seed says the same times whatever --start-us.
  std::mt19937_64 drop_rng(o.drop_seed);
  std::uniform_real_distribution<double> drop_gap(0.5, 1.5);
  double next_drop_s = o.drop_s > 0 ? drop_gap(drop_rng) * o.drop_every_min * 60.0 : HUGE_VAL, drop_end_s = -1;
  for (size_t k = 0; k < r.time_us.size(); ++k) {
    const double t_s = double(r.time_us[k] - t0) * 1e-6;
    if (o.seconds > 0 && t_s > o.seconds) break;
    PipelineInput<float> in;
    in.time_us = r.time_us[k] + shift_us;
    if (t_s >= next_drop_s) {
      drop_end_s = next_drop_s + o.drop_s;
      next_drop_s += drop_gap(drop_rng) * o.drop_every_min * 60.0;
      ++n.outages;
    }
    if (t_s < drop_end_s) {
      in.imu_valid[kLeftFoot] = false;
      ++n.dropped;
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
      ++n.skipped;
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
  return body;
}

// Atomically: a partial stream never carries the final name.
void write_stream(const std::string& out_path, const SilHeader& h, const std::vector<uint8_t>& body) {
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
}

}  // namespace

int main(int argc, char** argv) {
  const PackOptions o = parse_options(argc, argv);
  rec::Recording r;
  std::string err;
  if (!rec::load_recording(o.in_path, r, err)) die(err, 1);
  SilHeader h = make_header(r, o);
  PackCounts n;
  const std::vector<uint8_t> body = pack_records(r, o, n);
  h.records = static_cast<uint32_t>(body.size() / SilHeader::kRecordBytes);
  write_stream(o.out_path, h, body);
  std::fprintf(stderr,
               "magstride-sil-pack: %u records at %.1f Hz, mode %s, fit delay %d, clip repair gyro %g rad/s, "
               "accelerometer %g %g %g m/s^2 (0: off) (%zu NaN rows skipped); left IMU lost %zu times, "
               "%zu records\n",
               h.records, double(h.rate_hz), o.mode.c_str(), o.fit_delay_samples, double(h.gyro_clip_radps),
               double(h.accel_clip_mps2[0]), double(h.accel_clip_mps2[1]), double(h.accel_clip_mps2[2]), n.skipped,
               n.outages, n.dropped);
  return 0;
}

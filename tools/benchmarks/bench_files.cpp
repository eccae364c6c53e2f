// magstride-bench-files: host throughput of the navigation on recordings.
// Loads every recording first (not timed), then times NavPipeline<float> over
// all of them, best of N repetitions, and prints samples per second (and the
// ratio to a reference throughput, e.g. a peer's, when given).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <dirent.h>
#include <string>
#include <sys/stat.h>
#include <vector>

#include <CLI/CLI.hpp>

#include "common/pipeline/pipeline_defaults.h"
#include "host/recording/recording.h"
#include "tools/eval/evaluation.h"

using namespace magstride;

namespace {
void collect(const std::string& path, std::vector<std::string>& out) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) {
    std::fprintf(stderr, "magstride-bench-files: no such file or folder: %s\n", path.c_str());
    std::exit(2);
  }
  if (!S_ISDIR(st.st_mode)) {
    out.push_back(path);
    return;
  }
  DIR* d = opendir(path.c_str());
  std::vector<std::string> names;
  while (dirent* e = readdir(d)) {
    const std::string n = e->d_name;
    if (n.size() > 4 && n.compare(n.size() - 4, 4, ".csv") == 0 &&
        !(n.size() > 7 && n.compare(n.size() - 7, 7, "_zv.csv") == 0))
      names.push_back(path + "/" + n);
  }
  closedir(d);
  std::sort(names.begin(), names.end());
  out.insert(out.end(), names.begin(), names.end());
}
[[noreturn]] void die(const std::string& msg) {
  std::fprintf(stderr, "magstride-bench-files: %s\n", msg.c_str());
  std::exit(2);
}

struct BenchOptions {
  std::vector<std::string> paths;
  int reps = 3;
  double reference = 0.0;
  bool json = false;
};

// Exits with 0 after --help, 2 on bad usage.
BenchOptions parse_options(int argc, char** argv) {
  CLI::App app{"Times the float navigation over recordings (loading not timed), best of N.", "magstride-bench-files"};
  BenchOptions o;
  app.add_option("--reps", o.reps, "repetitions; the best one counts (default 3)")->check(CLI::PositiveNumber);
  app.add_option("--reference", o.reference, "a reference throughput [samples/s] to compare with, e.g. a peer's")
      ->type_name("SAMPLES_PER_S");
  app.add_flag("--json", o.json, "one JSON object on stdout");
  app.add_option("paths", o.paths, "recordings (CSV with sidecar), or folders of them (their *.csv but *_zv.csv)")
      ->type_name("FILE|DIR");
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help
    std::exit(app.exit(e));
  } catch (const CLI::ParseError& e) {
    die(std::string(e.what()) + " (see --help)");
  }
  return o;
}

// The evaluation's own configuration (its rate from the median interval,
// adaptive detector, fast-gait window, the sensor's .nav: the GX5-25's
// gyro clip repair), in the firmware's float; set up before the clock.
PipelineConfig<float> eval_config(const rec::Recording& rc) {
  eval::EvalOptions opt;
  std::string nav_path, err;
  if (!eval::recording_params(rc, std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/params/nav", opt.params, nav_path, err))
    die(err);
  const double dt = eval::median_dt_s(rc.time_us);
  const double rate = dt > 0 ? std::min(1.0 / dt, 1000.0) : 1000.0;
  PipelineConfig<float> cfg = cast_config<float>(eval::default_config(opt, rate));
  for (int f = 0; f < kFootCount; ++f) cfg.foot_present[f] = rc.feet[f].present;
  return cfg;
}

// The best wall time [s] of `reps` runs over every recording.
double best_time_s(const std::vector<rec::Recording>& recs, const std::vector<PipelineConfig<float>>& cfgs, int reps) {
  double best = 1e300;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    double sink = 0.0;
    for (size_t i = 0; i < recs.size(); ++i) {
      const auto& rc = recs[i];
      const PipelineConfig<float>& cfg = cfgs[i];
      NavPipeline<float> nav(cfg);
      PipelineInput<float> in;
      for (size_t k = 0; k < rc.rows; ++k) {
        for (int f = 0; f < kFootCount; ++f) {
          if (!rc.feet[f].present) continue;
          in.imu[f].time_us = rc.time_us[k];
          in.imu[f].accel_b_mps2 = rc.feet[f].accel_mps2[k].cast<float>();
          in.imu[f].gyro_b_radps = rc.feet[f].gyro_radps[k].cast<float>();
        }
        const auto o = nav.step(in);
        sink += double(o.foot[1].state.pos_n_m.x());
      }
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    best = std::min(best, s);
    if (sink == 12345.678) std::puts("");  // keep the work observable
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  const BenchOptions o = parse_options(argc, argv);
  std::vector<std::string> files;
  for (const std::string& p : o.paths) collect(p, files);
  if (files.empty()) die("no recordings given (see --help)");
  std::vector<rec::Recording> recs(files.size());
  std::vector<PipelineConfig<float>> cfgs;
  size_t samples = 0;
  for (size_t i = 0; i < files.size(); ++i) {
    std::string err;
    if (!rec::load_recording(files[i], recs[i], err)) die(err);
    for (const auto& f : recs[i].feet) samples += f.present ? recs[i].rows : 0;
  }
  for (const auto& rc : recs) cfgs.push_back(eval_config(rc));
  const double best = best_time_s(recs, cfgs, o.reps);
  const double rate = double(samples) / best;
  if (o.json) {
    std::printf("{\"files\": %zu, \"foot_samples\": %zu, \"seconds\": %.4f, \"samples_per_s\": %.0f, \"ratio_to_reference\": %s}\n",
                files.size(), samples, best, rate, o.reference > 0 ? std::to_string(rate / o.reference).c_str() : "null");
  } else {
    std::printf("%zu recordings, %zu foot-samples, best of %d: %.3f s, %.0f samples/s", files.size(), samples, o.reps,
                best, rate);
    if (o.reference > 0) std::printf(", %.0fx the reference %.0f samples/s", rate / o.reference, o.reference);
    std::printf("\n");
  }
  return 0;
}

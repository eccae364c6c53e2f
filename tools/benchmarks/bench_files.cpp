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
}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> files;
  int reps = 3;
  double reference = 0.0;
  bool json = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::puts("usage: magstride-bench-files [--reps N] [--reference SAMPLES_PER_S] [--json] FILE|DIR...\n"
                "Times the float navigation over recordings (loading not timed), best of N.");
      return 0;
    } else if (a == "--reps" && i + 1 < argc) {
      reps = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--reference" && i + 1 < argc) {
      reference = std::atof(argv[++i]);
    } else if (a == "--json") {
      json = true;
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "magstride-bench-files: unknown option '%s'\n", a.c_str());
      return 2;
    } else {
      collect(a, files);
    }
  }
  if (files.empty()) {
    std::fputs("magstride-bench-files: no recordings given (see --help)\n", stderr);
    return 2;
  }
  std::vector<rec::Recording> recs(files.size());
  std::string err;
  size_t samples = 0;
  for (size_t i = 0; i < files.size(); ++i) {
    if (!rec::load_recording(files[i], recs[i], err)) {
      std::fprintf(stderr, "magstride-bench-files: %s\n", err.c_str());
      return 2;
    }
    for (const auto& f : recs[i].feet) samples += f.present ? recs[i].rows : 0;
  }
  // The evaluation's own configuration (its rate from the median interval,
  // adaptive detector, fast-gait window, the sensor's .nav: the GX5-25's
  // gyro clip repair), in the firmware's float; set up before the clock.
  std::vector<PipelineConfig<float>> cfgs;
  for (const auto& rc : recs) {
    eval::EvalOptions opt;
    std::string nav_path;
    if (!eval::recording_params(rc, std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/params/nav", opt.params, nav_path,
                                err)) {
      std::fprintf(stderr, "magstride-bench-files: %s\n", err.c_str());
      return 2;
    }
    const double dt = eval::median_dt_s(rc.time_us);
    const double rate = dt > 0 ? std::min(1.0 / dt, 1000.0) : 1000.0;
    cfgs.push_back(cast_config<float>(eval::default_config(opt, rate)));
    for (int f = 0; f < kFootCount; ++f) cfgs.back().foot_present[f] = rc.feet[f].present;
  }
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
  const double rate = double(samples) / best;
  if (json) {
    std::printf("{\"files\": %zu, \"foot_samples\": %zu, \"seconds\": %.4f, \"samples_per_s\": %.0f, \"ratio_to_reference\": %s}\n",
                files.size(), samples, best, rate, reference > 0 ? std::to_string(rate / reference).c_str() : "null");
  } else {
    std::printf("%zu recordings, %zu foot-samples, best of %d: %.3f s, %.0f samples/s", files.size(), samples, reps, best, rate);
    if (reference > 0) std::printf(", %.0fx the reference %.0f samples/s", rate / reference, reference);
    std::printf("\n");
  }
  return 0;
}

// Host time per sample of the two-foot navigation (Google Benchmark).
// Input: a realistic simulated walk generated in memory (no file I/O timed).
#include <vector>

#include <benchmark/benchmark.h>

#include "common/pipeline/nav_pipeline.h"
#include "tools/eval/evaluation.h"
#include "tools/sim/gait.h"
#include "tools/sim/random.h"

namespace {

using namespace magstride;

template <typename T>
std::vector<PipelineInput<T>> make_walk(double rate_hz) {
  sim::Scenario sc;
  std::string err;
  sim::parse_scenario_text("speed 1.35\nstand 3\nwalk 59\nstand 2\n", "bench", sc, err);
  sim::GaitPlan plan(sc, sim::GaitParams(), 0.3, sim::Rng(1));
  sim::Rng rng(2);
  const Eigen::Vector3d r_imu(0.12, 0, 0.07);
  std::vector<PipelineInput<T>> out;
  const size_t n = size_t(plan.duration_s() * rate_hz);
  for (size_t k = 0; k < n; ++k) {
    const double t = double(k) / rate_hz;
    PipelineInput<T> in;
    in.time_us = int64_t(t * 1e6);
    for (int f = 0; f < 2; ++f) {
      const sim::FootPose p = plan.pose(f, t, r_imu, Eigen::Matrix3d::Identity());
      const Eigen::Matrix3d Rt = p.R_world_from_body.transpose();
      const Eigen::Vector3d acc = Rt * (p.accel_mps2 + Eigen::Vector3d(0, 0, 9.81));
      in.imu[f].time_us = in.time_us;
      for (int i = 0; i < 3; ++i) {
        in.imu[f].accel_b_mps2(i) = T(acc(i) + rng.normal(0.012));
        in.imu[f].gyro_b_radps(i) = T(p.omega_b_radps(i) + rng.normal(0.002));
      }
    }
    out.push_back(in);
  }
  return out;
}

template <typename T>
void BM_TwoFootNavigation(benchmark::State& state) {
  const auto walk = make_walk<T>(400.0);
  const auto cfg_d = eval::default_config(eval::EvalOptions(), 400.0);
  PipelineConfig<T> cfg;  // defaults of common/, gravity to match the walk
  for (auto& f : cfg.foot) {
    f.strapdown.gravity_mps2 = T(9.81);
    f.detector.gravity_mps2 = T(9.81);
    f.detector.window = cfg_d.foot[0].detector.window;
  }
  size_t samples = 0;
  for (auto _ : state) {
    NavPipeline<T> nav(cfg);
    for (const auto& in : walk) benchmark::DoNotOptimize(nav.step(in));
    samples += walk.size();
  }
  // Seconds per two-foot sample (printed with an SI prefix: 5.5u = 5.5 us).
  state.counters["s_per_sample"] =
      benchmark::Counter(double(samples), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["samples_per_s"] = benchmark::Counter(double(samples), benchmark::Counter::kIsRate);
}
BENCHMARK_TEMPLATE(BM_TwoFootNavigation, float)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_TwoFootNavigation, double)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

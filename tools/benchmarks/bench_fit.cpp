// magstride-bench-fit: cost of one T_c/C_c fit at the maximum segment length
// (SegmentBuffer<float>::kCapacity samples), float as on the MCU, for both
// segment kinds: step 3 (the magnet swinging past the still sensor) and step
// 4 (the sensor swinging past the still magnet, ambient R_s' e + o).
//   magstride-bench-fit                 wall time per fit (best of many), both kinds
//   magstride-bench-fit --once [step4]  one fit, for valgrind --tool=callgrind
//                                       --toggle-collect='magstride::RelPoseFit<float>::fit(...)'
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>

#include "common/relpose/relpose_fit.h"
#include "tools/sim/magnetics.h"

using namespace magstride;

namespace {

// A full-length segment of either kind with a small known error in it.
SegmentBuffer<float> make_segment(const sim::CylinderMagnet& cyl, bool step4) {
  SegmentBuffer<float> seg(step4 ? SegmentKind::kSensorMoving : SegmentKind::kSensorStill);
  const int n = SegmentBuffer<float>::kCapacity;
  const Eigen::Matrix3d Cm = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Vector3d earth(2, 19, -46);
  for (int i = 0; i < n; ++i) {
    const double s = double(i) / (n - 1);
    const Eigen::Vector3d swing(-0.45 + 0.9 * s, -0.2, 0.05 + 0.08 * std::sin(M_PI * s));
    RelPoseSample<float> smp;
    if (!step4) {
      const Eigen::Vector3d sensor(0, 0, 0.07);
      smp.sensor_pos_n_m = sensor.cast<float>();
      smp.magnet_pos_n_m = (swing + Eigen::Vector3d(0.02, -0.01, 0.01)).cast<float>();
      smp.C_nav_from_magnet = Cm.cast<float>();
      smp.field_uT = (Cm * cyl.field_uT(Cm.transpose() * (sensor - swing)) + Eigen::Vector3d(10, -40, 20)).cast<float>();
    } else {
      const Eigen::Vector3d magnet(0.0, -0.2, 0.03), sensor = swing + Eigen::Vector3d(0, 0.2, 0.02);
      const Eigen::Matrix3d Cs = Eigen::AngleAxisd(0.7 * std::sin(2 * M_PI * s), Eigen::Vector3d::UnitY()).toRotationMatrix();
      smp.sensor_pos_n_m = (sensor + Eigen::Vector3d(0.02, -0.01, 0.01)).cast<float>();
      smp.C_nav_from_sensor = Cs.cast<float>();
      smp.magnet_pos_n_m = magnet.cast<float>();
      smp.C_nav_from_magnet = Cm.cast<float>();
      smp.field_uT = (Cs.transpose() * (Cm * cyl.field_uT(Cm.transpose() * (sensor - magnet)) + earth) +
                      Eigen::Vector3d(10, -40, 20)).cast<float>();
    }
    seg.push(smp);
  }
  return seg;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Cost of one T_c/C_c fit at the maximum segment length, float as on the MCU: wall time per fit\n"
               "(best of 200) for both segment kinds, or one fit for callgrind (--once).",
               "magstride-bench-fit"};
  bool once = false;
  std::string kind;
  CLI::Option* once_opt = app.add_flag("--once", once, "run one fit only (for valgrind --tool=callgrind)");
  app.add_option("kind", kind, "with --once: step4 for the sensor-moving segment (default the step-3 one)")
      ->check(CLI::IsMember({"step4"}))
      ->needs(once_opt);
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "magstride-bench-fit: %s (see --help)\n", e.what());
    return 2;
  }
  const bool once_step4 = kind == "step4";
  sim::CylinderMagnet cyl;
  cyl.build();
  const RelPoseFit<float> fit(RelPoseFitConfig<float>(),
                              DipoleField<float>(Eigen::Vector3f(0, 0, float(cyl.moment_Am2())), Eigen::Vector3f::Zero()));
  if (once) {
    const SegmentBuffer<float> seg = make_segment(cyl, once_step4);
    const auto r = fit.fit(seg);
    std::printf("one %s fit over %d samples: status %d, %d iterations\n", once_step4 ? "step-4" : "step-3", seg.size(),
                int(r.status), r.iterations);
    return 0;
  }
  for (const bool step4 : {false, true}) {
    const SegmentBuffer<float> seg = make_segment(cyl, step4);
    double best = 1e9;
    int status = -1;
    for (int rep = 0; rep < 200; ++rep) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto r = fit.fit(seg);
      best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      status = int(r.status);
    }
    std::printf("one %s fit over %d samples (max segment), float: %.1f us on this host (best of 200), status %d\n",
                step4 ? "step-4" : "step-3", seg.size(), best * 1e6, status);
  }
  return 0;
}

// magstride-bench-fit: cost of one T_c/C_c fit at the maximum segment length
// (SegmentBuffer<float>::kCapacity samples), float as on the MCU.
//   magstride-bench-fit           wall time per fit (best of many)
//   magstride-bench-fit --once    one fit, for valgrind --tool=callgrind
//                                 --toggle-collect='magstride::RelPoseFit<float>::fit*'
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "common/relpose/relpose_fit.h"
#include "tools/sim/magnetics.h"

using namespace magstride;

int main(int argc, char** argv) {
  const bool once = argc > 1 && std::strcmp(argv[1], "--once") == 0;
  if (argc > 1 && !once) {
    std::puts("usage: magstride-bench-fit [--once]");
    return std::strcmp(argv[1], "--help") == 0 ? 0 : 2;
  }
  sim::CylinderMagnet cyl;
  cyl.build();
  SegmentBuffer<float> seg;
  const int n = SegmentBuffer<float>::kCapacity;
  const Eigen::Vector3d sensor(0, 0, 0.07);
  for (int i = 0; i < n; ++i) {
    const double s = double(i) / (n - 1);
    const Eigen::Vector3d p(-0.45 + 0.9 * s, -0.2, 0.05 + 0.08 * std::sin(M_PI * s));
    const Eigen::Matrix3d Cm = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    RelPoseSample<float> smp;
    smp.sensor_pos_n_m = sensor.cast<float>();
    smp.magnet_pos_n_m = (p + Eigen::Vector3d(0.02, -0.01, 0.01)).cast<float>();
    smp.C_nav_from_magnet = Cm.cast<float>();
    smp.field_uT = (Cm * cyl.field_uT(Cm.transpose() * (sensor - p)) + Eigen::Vector3d(10, -40, 20)).cast<float>();
    seg.push(smp);
  }
  const RelPoseFit<float> fit(RelPoseFitConfig<float>(),
                              DipoleField<float>(Eigen::Vector3f(0, 0, float(cyl.moment_Am2())), Eigen::Vector3f::Zero()));
  if (once) {
    const auto r = fit.fit(seg);
    std::printf("one fit over %d samples: status %d, %d iterations\n", seg.size(), int(r.status), r.iterations);
    return 0;
  }
  double best = 1e9;
  int status = -1;
  for (int rep = 0; rep < 200; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto r = fit.fit(seg);
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    status = int(r.status);
  }
  std::printf("one fit over %d samples (max segment), float: %.1f us on this host (best of 200), status %d\n",
              seg.size(), best * 1e6, status);
  return 0;
}

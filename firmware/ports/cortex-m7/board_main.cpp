// The boot's image: the three parts through the real drivers on the SPI
// controllers (board_spi.h: the right IMU and the magnetometer on SSP0, the
// magnet boot's IMU on SSP1 over the wired link), the navigation
// configuration from the shared defaults, the frames as candump lines on
// UART0. It links no emulator and reads no SIL stream (the QEMU board,
// qemu_main.cpp, does both; tests/build/check_board_image.sh holds the image
// to that). The STM32F7's own SPI, CAN and memory map are not written: this
// board is the mps2 the port's linker script, watchdog and peripherals are
// for, so the image is the boot's in what it links, not yet in its pins.
#include <cstddef>
#include <cstdint>
#include <new>

#include "common/pipeline/pipeline_defaults.h"
#include "common/protocol/candump_log.h"
#include "firmware/app/nav_app.h"
#include "firmware/app/sensor_io.h"
#include "firmware/ports/cortex-m7/board_spi.h"
#include "firmware/ports/cortex-m7/cortex_m7.h"
#include "firmware/ports/cortex-m7/cycle_loop.h"

using namespace magstride;

namespace {

constexpr float kRateHz = 400.f;
constexpr uint32_t kPeriodUs = 2500u;
constexpr uint16_t kAdisDecRate = 4;  // 2000 Hz / (4 + 1) = 400 Hz
// The site's latitude (Earth rate in the filter) until the calibration blob
// carries it: the equator's, where that rate has no vertical part.
constexpr double kLatitudeRad = 0.0;
constexpr uintptr_t kSsp0 = 0x40020000u, kSsp1 = 0x40021000u;

// CMSDK UART0 at 921,600 baud (25 MHz / 27): a candump line (~40 bytes)
// takes 0.43 ms of the 2.5 ms cycle. Each byte's wait is bounded; a line the
// UART does not take is cut, never waited for.
class UartCandumpSink : public FrameSink {
 public:
  void init() {
    kBaudDiv.write(27u);
    kCtrl.write(1u);  // transmit enable
  }
  void send(const CanFrame& f, int64_t time_us) override {
    char line[128];
    const size_t n = format_candump_line(f, time_us, "can0", line, sizeof line);
    for (size_t i = 0; i < n; ++i) {
      int polls = 0;
      while ((kState.read() & 1u) && polls < kPollLimit) ++polls;  // transmit buffer full
      if (polls >= kPollLimit) return;
      kData.write(static_cast<uint8_t>(line[i]));
    }
  }

 private:
  static constexpr m7::Reg32 kData{0x40004000u}, kState{0x40004004u}, kCtrl{0x40004008u}, kBaudDiv{0x40004010u};
  static constexpr int kPollLimit = 4000;  // one byte is ~11 us: ~300 polls
};

m7::Pl022Spi g_right_spi(kSsp0, 0), g_mag_spi(kSsp0, 1), g_left_spi(kSsp1, 2);
Adis16470 g_left(g_left_spi), g_right(g_right_spi);
Lis3mdl g_mag(g_mag_spi);
UartCandumpSink g_sink;
alignas(SensorIo) unsigned char g_io_storage[sizeof(SensorIo)];
alignas(NavApp) unsigned char g_app_storage[sizeof(NavApp)];

}  // namespace

// Called by Reset_Handler (C++ forbids calling main itself).
extern "C" int magstride_main() {
  g_sink.init();
  g_right_spi.init();
  g_mag_spi.init();
  g_left_spi.init();
  PipelineConfig<float> cfg = cast_config<float>(default_pipeline_config(kRateHz, kLatitudeRad));
  SensorIo::configure_screen(cfg);
  cfg.relpose.fit_in_step = false;  // thread mode runs it (cycle_loop.h)
  auto* io = new (g_io_storage) SensorIo(g_left, g_right, g_mag, kPeriodUs, &g_sink);
  AppOptions opt;
  opt.hardware_id = 0x4D530000u + opt.node;
  opt.sample_rate_hz = kRateHz;
  NavApp* app = new (g_app_storage) NavApp(cfg, opt, io);
  app->set_fault(io->init(kAdisDecRate));
  if (m7::take_watchdog_reset()) app->set_fault(kFaultWatchdog);
  m7::run_cycles(*app, kRateHz, m7::InjectedFaults());
  return 0;
}

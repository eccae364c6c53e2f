// Writes the fuzz targets' seed corpora (tests/fuzz/corpus/<target>/): real
// candump lines, every message type encoded by can::encode, and receiver
// programs that reach each class; SIL streams made by encode_sil_header and
// encode_sil_record, calibration blobs by encode_calibration, and the
// recording and bench CSVs' corner cases. `scripts/run-fuzz --write-seeds`
// builds and runs it; rerun it when a format or fuzz_input.h's layouts change.
// Kept by hand beside these: regression inputs a fuzzer found (regress-*) and
// excerpts of real files (data-*: the first rows of ../shared/data
// recordings, magstride-sim and magstride-bench-sim output).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include "common/field/calibration_blob.h"
#include "common/protocol/can_protocol.h"
#include "common/protocol/candump_log.h"
#include "common/protocol/sil_stream.h"
#include "tests/fuzz/fuzz_input.h"

namespace can = magstride::can;
using magstride::CanFrame;

namespace {

std::string g_root;

void write_file(const std::string& target, const std::string& name, const std::vector<uint8_t>& bytes) {
  const std::string path = g_root + "/" + target + "/" + name;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr || std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size() || std::fclose(f) != 0) {
    std::fprintf(stderr, "%s:%d: cannot write %s\n", __FILE__, __LINE__, path.c_str());
    std::exit(1);
  }
}
void write_text(const std::string& target, const std::string& name, const std::string& s) {
  write_file(target, name, std::vector<uint8_t>(s.begin(), s.end()));
}

// One message of each type (Identity: each page), with signals that are not 0.
std::vector<std::pair<std::string, can::Message>> sample_messages() {
  std::vector<std::pair<std::string, can::Message>> out;
  for (const can::MsgInfo& info : can::kMsgTable) {
    const int pages = info.type == can::MsgType::kIdentity ? can::kIdentityPages : 1;
    for (int page = 0; page < pages; ++page) {
      can::Message m;
      m.type = info.type;
      m.node = 5;
      m.counter = static_cast<uint8_t>(3 + page);
      m.position = {12345, -67890};
      m.body_height = {-1500, 1024, 37};
      m.foot_height = {250, 3071, can::FootHeightSignals::kAligned | can::FootHeightSignals::kInStance};
      m.step = {123456, 321, 1, 0};
      m.status = {987654, magstride::kFaultMag};
      m.health = {2, 4000, 1, 2, 3, 1};
      m.identity.page = static_cast<uint8_t>(page);
      m.identity.protocol_version = can::kProtocolVersion;
      m.identity.firmware_major = 0;
      m.identity.firmware_minor = 9;
      m.identity.firmware_patch = 1;
      m.identity.hardware_id = 0x1A2B3C4Du;
      m.identity.calibration_crc = 0xCBF43926u;
      std::string name = info.name;
      if (pages > 1) name += "-page" + std::to_string(page);
      out.emplace_back(name, m);
    }
  }
  return out;
}

std::string candump_line(const CanFrame& f, int64_t time_us) {
  char line[128];
  const size_t n = magstride::format_candump_line(f, time_us, "can0", line, sizeof line);
  return std::string(line, n);
}

void candump_seeds() {
  const std::string t = "candump_line";
  int64_t time_us = 1765700000123456;
  // A few of the types: the line's layout does not depend on which.
  for (const auto& [name, m] : sample_messages())
    if (name == "BodyPosition" || name == "Step" || name == "Health" || name == "Identity-page1")
      write_text(t, name, candump_line(can::encode(m), time_us += 100000));
  // What else a bus and can-utils put in a log: extended, remote, error and FD
  // frames, cansend's dots, candump -x's trailing words, CRLF, a short
  // fraction, a blank line.
  write_text(t, "extended", "(1765700000.500000) can1 1ABCDE12#DEADBEEF\n");
  write_text(t, "remote", "(1765700000.600000) vcan0 123#R\n");
  write_text(t, "remote-dlc", "(1765700000.600001) vcan0 00000123#R4\n");
  write_text(t, "error-frame", "(1765700000.700000) can0 20000004#0004000000000000\n");
  write_text(t, "fd", "(1765700000.800000) can0 045##10102030405060708090A0B0C\n");
  write_text(t, "dotted", "(0.5) can0 045#01.02.03\n");
  write_text(t, "candump-x", "(1765700000.900000) can0 045#0102030405060708 R\r\n");
  write_text(t, "empty", "  \n");
}

void frame_seeds() {
  const std::string t = "frame_decode";
  uint8_t b[magstride::fuzz::kFrameBytes];
  for (const auto& [name, m] : sample_messages()) {
    magstride::fuzz::frame_to_bytes(can::encode(m), b);
    write_file(t, name, std::vector<uint8_t>(b, b + sizeof b));
  }
  can::Message m;
  m.version = 2;
  magstride::fuzz::frame_to_bytes(can::encode(m), b);
  write_file(t, "version2", std::vector<uint8_t>(b, b + sizeof b));
}

// Receiver programs in fuzz_input.h's op layout.
struct Program {
  std::vector<uint8_t> bytes;
  explicit Program(uint64_t start_us) { u64(start_us); }
  void u8(uint8_t v) { bytes.push_back(v); }
  void u16(uint16_t v) { u8(static_cast<uint8_t>(v)); u8(static_cast<uint8_t>(v >> 8)); }
  void u32(uint32_t v) { u16(static_cast<uint16_t>(v)); u16(static_cast<uint16_t>(v >> 16)); }
  void u64(uint64_t v) { u32(static_cast<uint32_t>(v)); u32(static_cast<uint32_t>(v >> 32)); }
  void frame(int dt_ms, can::MsgType type, int node, int counter, uint8_t spoil = 0, uint32_t signal = 0x123456u) {
    u8(magstride::fuzz::kOpFrame);
    u16(static_cast<uint16_t>(dt_ms));
    u8(static_cast<uint8_t>(type));
    u8(static_cast<uint8_t>(node));
    u8(static_cast<uint8_t>(counter));
    u8(spoil);
    u32(signal);
  }
  void raw(int dt_ms, const CanFrame& f) {
    u8(magstride::fuzz::kOpRawFrame);
    u16(static_cast<uint16_t>(dt_ms));
    uint8_t b[magstride::fuzz::kFrameBytes];
    magstride::fuzz::frame_to_bytes(f, b);
    bytes.insert(bytes.end(), b, b + sizeof b);
  }
  void stale(int dt_ms) { u8(magstride::fuzz::kOpStale); u16(static_cast<uint16_t>(dt_ms)); }
  void jump(int32_t dt_us) { u8(magstride::fuzz::kOpJump); u32(static_cast<uint32_t>(dt_us)); }
  void reset() { u8(magstride::fuzz::kOpReset); }
};

void receiver_seeds() {
  const std::string t = "e2e_receiver";
  {  // 10 Hz body positions, a wrap of the counter, then silence: stale once.
    Program p(1765700000000000);
    for (int k = 0; k < 20; ++k) p.frame(100, can::MsgType::kBodyPosition, 1, k & 15);
    p.stale(200);
    p.stale(200);
    p.stale(1000);
    write_file(t, "steady-then-stale", p.bytes);
  }
  {  // Lost frames (1, 15), repeats, a frame after the stale report re-arms it.
    Program p(0);
    p.frame(0, can::MsgType::kLeftFootHeight, 7, 0);
    p.frame(200, can::MsgType::kLeftFootHeight, 7, 2);
    p.frame(200, can::MsgType::kLeftFootHeight, 7, 2);
    p.frame(200, can::MsgType::kLeftFootHeight, 7, 1);
    p.stale(700);
    p.frame(10, can::MsgType::kLeftFootHeight, 7, 3);
    p.stale(700);
    write_file(t, "lost-repeated-rearm", p.bytes);
  }
  {  // Every type of one node (Step: no timeout), then each timeout in turn.
    Program p(42);
    for (const can::MsgInfo& info : can::kMsgTable) p.frame(1, info.type, 63, 9, 0, 0xA5A5A5A5u);
    p.stale(301);
    p.stale(300);
    p.stale(2400);
    p.stale(12000);
    write_file(t, "all-types-timeouts", p.bytes);
  }
  {  // Each way a frame is spoiled, a raw extended frame, time backwards, reset.
    Program p(5000000);
    for (uint8_t spoil = 1; spoil <= 5; ++spoil) p.frame(5, can::MsgType::kHealth, 2, spoil, spoil, 0x0Fu);
    CanFrame ext;
    ext.id = 0x1ABCDE12u;
    ext.flags = CanFrame::kExtended;
    ext.len = 8;
    p.raw(1, ext);
    p.frame(1, can::MsgType::kStatus, 2, 0);
    p.jump(-2000000);
    p.stale(0);
    p.jump(4000000);
    p.stale(0);
    p.reset();
    p.frame(1, can::MsgType::kStatus, 2, 0);
    write_file(t, "spoiled-backwards-reset", p.bytes);
  }
}

// A SIL stream: the header, then `records` records of a boot standing still
// (gravity on z, a small gyro bias), one swing of 0.3 s once the 1 s
// alignment is done (at low rates: within the 48 records run-fuzz allows),
// still again.
// With drop_every > 0 every so many records the left IMU's sample is missing
// (flags bit 1: the link lost) and the one after carries a NaN, which the
// pipeline's screen drops.
std::vector<uint8_t> sil_stream(const magstride::SilHeader& h, int records, int64_t start_us, int drop_every = 0) {
  std::vector<uint8_t> out(magstride::SilHeader::kBytes);
  magstride::encode_sil_header(h, out.data());
  const double dt_s = 1.0 / double(h.rate_hz);
  for (int k = 0; k < records; ++k) {
    magstride::PipelineInput<float> in;
    in.time_us = start_us + int64_t(std::llround(k * dt_s * 1e6));
    const double t_s = k * dt_s;
    const bool swing = t_s > 1.5 && t_s < 1.8;
    for (int f = 0; f < magstride::kFootCount; ++f) {
      const float a = swing ? float(6.0 * std::sin((t_s - 1.5) / 0.3 * 6.2832)) : 0.f;
      const float w = swing ? float(4.0 * std::sin((t_s - 1.5) / 0.3 * 3.1416)) : 0.f;
      in.imu[f].accel_b_mps2 = magstride::Vec3<float>(0.02f + a, -0.01f, 9.81f + 0.5f * a);
      in.imu[f].gyro_b_radps = magstride::Vec3<float>(0.001f, w, -0.0005f);
    }
    in.mag_valid = k % 3 != 2;  // 155 Hz under 400 Hz: two samples in three
    in.mag_uT = magstride::Vec3<float>(-20.7f + 0.1f * float(k % 7), -83.3f, -58.7f);
    in.mag_age_us = in.mag_valid ? 400 * (k % 5) : 0;
    if (drop_every > 0 && k % drop_every == drop_every - 1) in.imu_valid[magstride::kLeftFoot] = false;
    if (drop_every > 0 && k % drop_every == 0 && k > 0) in.imu[magstride::kRightFoot].gyro_b_radps.y() = NAN;
    uint8_t r[magstride::SilHeader::kRecordBytes];
    magstride::encode_sil_record(in, r);
    out.insert(out.end(), r, r + sizeof r);
  }
  return out;
}

void sil_seeds() {
  const std::string t = "sil_stream";
  // As magstride-sil-pack writes a simulated two-foot walk (fused mode, the
  // boot's geometry, the ADIS16470's clip levels), at 400 Hz: 48 records are
  // all within the detector's and clip repair's look-ahead.
  magstride::SilHeader h;
  h.rate_hz = 400.f;
  h.latitude_rad = 0.9116f;
  h.mode = 2;
  h.feet_present = 3;
  h.fit_delay_samples = 12;
  const float magnet_pos[3] = {0.05f, 0.02f, -0.03f}, axis[3] = {0.f, 1.f, 0.f}, mag_pos[3] = {0.04f, -0.02f, -0.03f};
  for (int i = 0; i < 3; ++i) {
    h.magnet_pos_left_body_m[i] = magnet_pos[i];
    h.magnet_axis_left_body[i] = axis[i];
    h.magnetometer_pos_right_body_m[i] = mag_pos[i];
    h.accel_clip_mps2[i] = 392.f;
  }
  h.magnet_moment_Am2 = 3.3f;
  h.records = 32;
  h.forefoot_lever_b_m[0] = 0.14f;
  h.forefoot_lever_b_m[2] = -0.04f;
  h.gyro_clip_radps = 34.9f;
  h.clip_max_run = 32;
  write_file(t, "two-feet-fused", sil_stream(h, 48, 25));
  // The same at 20 Hz, shortest clip run: aligned, a stance, a swing and a
  // stance of both feet, the magnetometer in every second record.
  magstride::SilHeader slow = h;
  slow.rate_hz = 20.f;
  slow.clip_max_run = 1;
  slow.fit_delay_samples = 2;
  slow.records = 48;
  write_file(t, "two-feet-fused-20hz", sil_stream(slow, 48, 25));
  write_file(t, "two-feet-20hz-dropped-nan", sil_stream(slow, 48, 25, 7));
  // One foot (a development recording's: the right boot), classical.
  magstride::SilHeader one;
  one.rate_hz = 25.f;
  one.feet_present = 2;
  one.records = 48;
  write_file(t, "right-foot-25hz", sil_stream(one, 48, 1765700000000000));
  // The other modes, a long fit delay, and a header alone.
  magstride::SilHeader patent = h;
  patent.mode = 1;
  patent.fit_delay_samples = 200;
  write_file(t, "patent-delay200", sil_stream(patent, 16, 0));
  magstride::SilHeader chain = h;
  chain.mode = 3;
  chain.feet_present = 1;
  chain.rate_hz = 30.f;
  chain.clip_max_run = 4;
  write_file(t, "chain-left-30hz", sil_stream(chain, 48, -1000));
  write_file(t, "header-only", sil_stream(h, 0, 0));
}

void blob_seeds() {
  const std::string t = "calibration_blob";
  auto write_blob = [&](const std::string& name, const magstride::FieldCalibration& c) {
    std::vector<uint8_t> buf(magstride::encoded_size(c));
    size_t n = 0;
    if (magstride::encode_calibration(c, buf.data(), buf.size(), &n) != magstride::BlobStatus::kOk) {
      std::fprintf(stderr, "%s:%d: cannot encode seed %s\n", __FILE__, __LINE__, name.c_str());
      std::exit(1);
    }
    write_file(t, name, buf);
  };
  // Static: 62 kB each.
  static magstride::FieldCalibration c;
  c.calibration_id = 0x00C0FFEEu;
  c.dipole_count = 1;
  c.dipoles[0].moment_Am2[2] = 3.3f;
  write_blob("one-dipole", c);
  // What the bench exports: two dipoles and the smallest grid there is
  // (2 x 2 x 3), then a larger one.
  c.dipole_count = 2;
  c.dipoles[0].moment_Am2[2] = 3.1f;
  c.dipoles[1].moment_Am2[0] = 0.05f;
  c.dipoles[1].moment_Am2[2] = 0.2f;
  c.dipoles[1].centre_m[2] = 0.004f;
  c.n_r = 2;
  c.n_theta = 2;
  c.n_phi = 3;
  c.r_min_m = 0.05f;
  c.r_max_m = 0.6f;
  for (int n = 0; n < c.grid_nodes(); ++n)
    for (int i = 0; i < 3; ++i) c.grid_uT_m3[n][i] = 1e-3f * float((n * 3 + i) % 7) - 3e-3f;
  write_blob("two-dipoles-grid-2x2x3", c);
  c.n_r = 4;
  c.n_theta = 5;
  c.n_phi = 6;
  c.r_min_m = 0.03f;
  c.r_max_m = 0.4f;
  for (int n = 0; n < c.grid_nodes(); ++n)
    for (int i = 0; i < 3; ++i) c.grid_uT_m3[n][i] = 2e-3f * std::sin(0.37f * float(n * 3 + i));
  write_blob("two-dipoles-grid-4x5x6", c);
  // A grid alone (no dipoles), and every dipole the firmware holds.
  c.dipole_count = 0;
  write_blob("grid-only", c);
  c.n_r = c.n_theta = c.n_phi = 0;
  c.dipole_count = magstride::FieldCalibration::kMaxDipoles;
  for (int d = 0; d < c.dipole_count; ++d) {
    c.dipoles[d].moment_Am2[2] = 3.3f / float(c.dipole_count);
    c.dipoles[d].centre_m[2] = 0.002f * float(d - 4);
  }
  write_blob("eight-dipoles", c);
}

// The recording reader's corner cases (real excerpts are the data-* files).
void recording_seeds() {
  const std::string t = "recording";
  const std::string sep(1, magstride::fuzz::kSidecarSeparator);
  write_text(t, "one-foot-quirks",
             "t_s,ax_mps2,ay_mps2,az_mps2,gx_radps,gy_radps,gz_radps\n"
             "0,-3.6,3.3,8.4,0.004,-0.004,0.003\n"
             "0,-3.6,3.3,8.4,0.004,-0.004,0.003\n"   // repeated
             "0.0075,nan,3.3,8.4,0.004,-0.004,0.003\n"
             "0.0070,-3.5,3.3,8.4,0.004,-0.004,0.003\n"  // backwards
             "\n"
             "0.0150,-3.5,3.2,8.5,0.005,-0.004,0.002\n");
  write_text(t, "one-foot-mag-truth-crlf",
             "t_s,ax_mps2,ay_mps2,az_mps2,gx_radps,gy_radps,gz_radps,mx_uT,my_uT,mz_uT,gt_x_m,gt_y_m,gt_z_m\r\n"
             "0.000000,-1.03,1.55,9.70,0.005,-0.012,0.001,-12.29,-1.06,-46.05,0.1,0.2,0.0\r\n"
             "0.004165,-1.03,1.56,9.72,0.006,-0.009,0.010,nan,nan,nan,0.1,0.2,0.0\r\n"
             "0.008330,-1.04,1.57,9.71,0.006,-0.009,0.010,-12.01,-1.10,-46.07,0.1,0.2,0.0\r\n" +
                 sep + "{\"name\": \"seed\", \"sensor\": {\"model\": \"x\"}, \"rate_hz\": 240.0}");
  write_text(t, "left-foot-only",
             "t_s,l_ax_mps2,l_ay_mps2,l_az_mps2,l_gx_radps,l_gy_radps,l_gz_radps,l_gt_qw,l_gt_qx,l_gt_qy,l_gt_qz,"
             "l_gt_stance\n"
             "0.000025,0.46,-0.25,9.79,-0.008,-0.001,0.0,1,0,0,0,1\n"
             "0.010021,0.47,-0.24,9.79,-0.005,-0.001,-0.001,1,0,0,0,0.4\n"
             "0.020034,0.46,-0.24,9.80,-0.006,-0.0,-0.001,0.99,0.1,0,0,0\n");
  write_text(t, "mag-time",
             "t_s,r_ax_mps2,r_ay_mps2,r_az_mps2,r_gx_radps,r_gy_radps,r_gz_radps,r_mx_uT,r_my_uT,r_mz_uT,r_mag_t_s\n"
             "1.000000,0,0,9.8,0,0,0,-20,-83,-58,0.999000\n"
             "1.002500,0,0,9.8,0,0,0,nan,nan,nan,nan\n"
             "1.005000,0,0,9.8,0,0,0,-20,-83,-58,0.904000\n"  // older than 65535 us: clamped
             "1.007500,0,0,9.8,0,0,0,-20,-83,-58,1.009000\n");  // after its row: 0
  write_text(t, "nan-time", "t_s,ax_mps2,ay_mps2,az_mps2,gx_radps,gy_radps,gz_radps\n0,1,2,3,4,5,6\nnan,1,2,3,4,5,6\n");
  write_text(t, "bad-sidecar",
             "t_s,ax_mps2,ay_mps2,az_mps2,gx_radps,gy_radps,gz_radps\n0,1,2,3,4,5,6\n1,1,2,3,4,5,6\n" + sep +
                 "{\"name\": \"cut");
  write_text(t, "bad-field", "t_s,a\n0,1\n1,2x\n");
}

// The bench reader's corner cases (magstride-bench-sim's output is data-*).
void bench_seeds() {
  const std::string t = "bench_csv";
  std::string rows;
  for (int k = 0; k < 22; ++k) {
    // Points on a shell of 0.1..0.3 m, the field of a 3.3 A m^2 dipole on z
    // (enough for a plausible-looking file; the fuzzer needs no physics).
    const double th = 0.3 + 0.11 * k, ph = 0.7 * k, r = 0.1 + 0.01 * k;
    const double x = r * std::sin(th) * std::cos(ph), y = r * std::sin(th) * std::sin(ph), z = r * std::cos(th);
    const double k_uT = 0.1 * 3.3 / (r * r * r);
    char line[160];
    std::snprintf(line, sizeof line, "%.6f,%.6f,%.6f,%.4f,%.4f,%.4f,%d\n", x, y, z, 3 * k_uT * z * x / (r * r),
                  3 * k_uT * z * y / (r * r), k_uT * (3 * z * z / (r * r) - 1), 256);
    rows += line;
  }
  const std::string header = "x_m,y_m,z_m,bx_uT,by_uT,bz_uT,samples\n";
  write_text(t, "shell-22", header + rows);
  write_text(t, "saturated-and-close", header + rows + "0.03,0,0,1600.0,0,0,1\n0.01,0,0,1,1,1,1\n");
  write_text(t, "duplicate", header + rows + rows.substr(0, rows.find('\n') + 1));
  write_text(t, "rotation-partial", "x_m,y_m,z_m,bx_uT,by_uT,bz_uT,rx_rad\n0.1,0,0,1,2,3,0.5\n");
  write_text(t, "rotation-truth",
             "x_m,y_m,z_m,bx_uT,by_uT,bz_uT,rx_rad,ry_rad,rz_rad,samples,true_bx_uT,true_by_uT,true_bz_uT\n"
             "0.1,0,0,1,2,3,0,0,0,1,1,2,3\n0.1,0,0,1,2,3,0,0,3.14159,1,1,2,3\n0,0.2,0,4,5,6,1e-16,0,0,2,4,5,6\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::printf("usage: make_seed_corpus DIR\nwrites DIR/candump_line, DIR/frame_decode, DIR/e2e_receiver, "
                "DIR/recording, DIR/sil_stream, DIR/calibration_blob, DIR/bench_csv (the directories must exist)\n");
    return argc == 2 ? 0 : 2;
  }
  g_root = argv[1];
  candump_seeds();
  frame_seeds();
  receiver_seeds();
  sil_seeds();
  blob_seeds();
  recording_seeds();
  bench_seeds();
  return 0;
}

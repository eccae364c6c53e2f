// The bootloader's logic (firmware/bootloader/) driven by hand-made frames on
// a simulated NOR flash (SimFlash: bits only go 1 -> 0, erase = 0xFF), with
// images signed here by libsodium with the committed development key.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <sodium.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "common/field/calibration_blob.h"
#include "common/protocol/boot_protocol.h"
#include "common/protocol/firmware_image.h"
#include "common/protocol/little_endian.h"
#include "firmware/bootloader/bootloader.h"
#include "firmware/bootloader/signing_public_key.h"
#include "firmware/bootloader/file_flash.h"
#include "firmware/bootloader/image_check.h"
#include "firmware/bootloader/journal.h"
#include "firmware/bootloader/sim_flash.h"

namespace magstride::boot {
namespace {

constexpr int kNode = 5;
constexpr uint32_t kHardwareId = 0x4D530005u;
const std::string kKeyDir = std::string(MAGSTRIDE_SOURCE_DIR) + "/firmware/bootloader/keys/";

std::vector<uint8_t> read_hex_file(const std::string& path) {
  std::ifstream in(path);
  std::string hex;
  in >> hex;
  std::vector<uint8_t> out;
  for (size_t i = 0; i + 1 < hex.size(); i += 2) out.push_back(static_cast<uint8_t>(std::stoul(hex.substr(i, 2), nullptr, 16)));
  return out;
}

const std::vector<uint8_t>& secret_key() {
  static const std::vector<uint8_t> k = read_hex_file(kKeyDir + "dev-ed25519.secret");
  return k;
}

struct ImageSpec {
  uint32_t payload_bytes = 5001;  // not a multiple of the word, nor of 7, nor of the segment
  uint8_t version[3] = {1, 0, 0};
  uint32_t hardware_id = kHardwareId;
  ImageTarget target = ImageTarget::kApplication;
  uint64_t seed = 1;
};

// Header + payload (given, or s.payload_bytes seeded bytes), signed with the dev key.
std::vector<uint8_t> make_image(const ImageSpec& spec, const std::vector<uint8_t>* payload = nullptr) {
  ImageSpec s = spec;
  if (payload) s.payload_bytes = static_cast<uint32_t>(payload->size());
  std::vector<uint8_t> img(image::kHeaderBytes + s.payload_bytes);
  std::mt19937_64 rng(s.seed);
  for (uint32_t i = 0; i < s.payload_bytes; ++i) {
    img[image::kHeaderBytes + i] = payload ? (*payload)[i] : static_cast<uint8_t>(rng());
  }
  image::Header h;
  h.hardware_id = s.hardware_id;
  h.target = static_cast<uint8_t>(s.target);
  std::memcpy(h.version, s.version, 3);
  h.payload_bytes = s.payload_bytes;
  h.payload_crc32 = crc32_ieee(img.data() + image::kHeaderBytes, s.payload_bytes);
  crypto_hash_sha256(h.payload_sha256, img.data() + image::kHeaderBytes, s.payload_bytes);
  image::write_header(h, img.data());
  crypto_sign_ed25519_detached(img.data() + image::kSignatureOffset, nullptr, img.data(), image::kSignedBytes,
                               secret_key().data());
  return img;
}

uint32_t tag_of(const std::vector<uint8_t>& img) {
  return static_cast<uint32_t>(img[32]) | (static_cast<uint32_t>(img[33]) << 8) | (static_cast<uint32_t>(img[34]) << 16);
}

struct RecordingCan final : BootCan {
  bool send(const CanFrame& f) override {
    sent.push_back(f);
    return true;
  }
  std::vector<CanFrame> sent;
};

// A host made of hand-written frames around one Bootloader.
class Rig {
 public:
  explicit Rig(SimFlash& flash) : flash_(flash) { reset(); }

  Bootloader& bl() { return *bl_; }
  RecordingCan& can() { return can_; }
  uint32_t now = 1000;

  // A new Bootloader on the same flash bytes (a reset).
  BootDecision reset(bool boot_select = true) {
    flash_.revive();
    can_.sent.clear();
    bl_ = std::make_unique<Bootloader>(flash_, can_, BootConfig{kNode, kHardwareId, kSigningPublicKey});
    return bl_->at_reset(boot_select, now);
  }

  bool last_reply(Reply* r) const {
    for (auto it = can_.sent.rbegin(); it != can_.sent.rend(); ++it) {
      if (decode_reply(*it, kNode, r)) return true;
    }
    return false;
  }
  int replies() const {
    int n = 0;
    Reply r;
    for (const auto& f : can_.sent) n += decode_reply(f, kNode, &r) ? 1 : 0;
    return n;
  }

  Reply request(const Request& q) {
    can_.sent.clear();
    bl_->on_frame(encode_request(q, kNode), now);
    Reply r;
    r.status = BootStatus::kBadRequest;
    r.op = q.op;
    EXPECT_TRUE(last_reply(&r)) << "no reply to opcode " << static_cast<int>(q.op);
    return r;
  }
  Reply simple(Opcode op) {
    Request q;
    q.op = op;
    return request(q);
  }
  Reply begin(const std::vector<uint8_t>& img, ImageTarget t = ImageTarget::kApplication) {
    Request q;
    q.op = Opcode::kBegin;
    q.target = t;
    q.image_bytes = static_cast<uint32_t>(img.size());
    q.image_tag = tag_of(img);
    return request(q);
  }
  // kSegment then its data frames; corrupt_at: a byte index flipped in transit;
  // skip_frame: a frame index left out.
  Reply segment(const std::vector<uint8_t>& img, uint32_t offset, int corrupt_at = -1, int skip_frame = -1) {
    const uint32_t n = segment_length(offset, static_cast<uint32_t>(img.size()));
    Request q;
    q.op = Opcode::kSegment;
    q.offset = offset;
    q.crc32 = crc32_ieee(img.data() + offset, n);
    can_.sent.clear();
    bl_->on_frame(encode_request(q, kNode), now);
    for (int i = 0; i < frames_for(n) && replies() == 0; ++i) {
      if (i == skip_frame) continue;
      uint8_t bytes[7] = {};
      for (uint32_t j = 0; j < 7 && 7u * i + j < n; ++j) bytes[j] = img[offset + 7u * i + j];
      if (corrupt_at >= 7 * i && corrupt_at < 7 * i + 7) bytes[corrupt_at - 7 * i] ^= 0x40u;
      now += 1;
      bl_->on_frame(encode_data(static_cast<uint8_t>(i), bytes, 7, kNode), now);
    }
    Reply r;
    r.status = BootStatus::kBadRequest;
    EXPECT_TRUE(last_reply(&r));
    return r;
  }
  // Segments from `from` to the end (or `until`).
  void send_all(const std::vector<uint8_t>& img, uint32_t from = 0, uint32_t until = 0xFFFFFFFFu) {
    for (uint32_t off = from; off < img.size() && off < until; off += kSegmentBytes) {
      const Reply r = segment(img, off);
      ASSERT_EQ(r.status, BootStatus::kOk) << "segment at " << off;
      ASSERT_EQ(r.offset, std::min<uint32_t>(off + kSegmentBytes, static_cast<uint32_t>(img.size())));
    }
  }
  // begin, every segment, verify, install: all kOk.
  void flash_image(const std::vector<uint8_t>& img) {
    ASSERT_EQ(begin(img).status, BootStatus::kOk);
    send_all(img, 0);
    ASSERT_EQ(simple(Opcode::kVerify).status, BootStatus::kOk);
    ASSERT_EQ(simple(Opcode::kInstall).status, BootStatus::kOk);
  }

 private:
  SimFlash& flash_;
  RecordingCan can_;
  std::unique_ptr<Bootloader> bl_;
};

bool slot_holds(const SimFlash& flash, const Region& slot, const std::vector<uint8_t>& img) {
  return std::equal(img.begin(), img.end(), flash.bytes().begin() + slot.offset);
}

class BootloaderTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { ASSERT_GE(sodium_init(), 0); }
  SimFlash flash{kBoardLayout};
};

TEST(BootloaderKeys, CompiledInKeyIsTheDevKeyFilesOne) {
  const auto pub = read_hex_file(kKeyDir + "dev-ed25519.public");
  ASSERT_EQ(pub.size(), 32u);
  EXPECT_EQ(0, std::memcmp(pub.data(), kSigningPublicKey, 32));
  ASSERT_EQ(secret_key().size(), 64u);
  EXPECT_EQ(0, std::memcmp(secret_key().data() + 32, kSigningPublicKey, 32));  // seed || public key
}

TEST_F(BootloaderTest, BlankFlashWaitsAndSaysHelloEveryPeriod) {
  Rig rig(flash);
  EXPECT_EQ(rig.reset(false), BootDecision::kWait);
  ASSERT_EQ(rig.can().sent.size(), 1u);
  Hello h;
  ASSERT_TRUE(decode_hello(rig.can().sent[0], kNode, &h));
  EXPECT_EQ(h.version, kBootProtocolVersion);
  EXPECT_EQ(h.hardware_id, kHardwareId);
  EXPECT_EQ(h.reason, WaitReason::kNoValidApplication);
  EXPECT_EQ(h.flags, 0);
  rig.can().sent.clear();
  for (uint32_t t = 10; t <= 1000; t += 10) rig.bl().poll(rig.now + t);
  int hellos = 0;
  for (const auto& f : rig.can().sent) hellos += decode_hello(f, kNode, &h) ? 1 : 0;
  EXPECT_EQ(hellos, static_cast<int>(1000 / kHelloPeriodMs));
}

TEST_F(BootloaderTest, FullTransferVerifiesInstallsAndStarts) {
  Rig rig(flash);
  const auto img = make_image({});
  const Reply b = rig.begin(img);
  EXPECT_EQ(b.status, BootStatus::kOk);
  EXPECT_EQ(b.offset, 0u);
  rig.send_all(img);
  EXPECT_EQ(rig.simple(Opcode::kVerify).status, BootStatus::kOk);
  EXPECT_EQ(rig.simple(Opcode::kInstall).status, BootStatus::kOk);
  EXPECT_TRUE(slot_holds(flash, kBoardLayout.application, img));
  Request q;
  q.op = Opcode::kQuery;
  q.page = QueryPage::kApplication;
  const Reply v = rig.request(q);
  EXPECT_EQ(v.version[0], 1);
  EXPECT_EQ(v.flags & kHelloAppValid, kHelloAppValid);
  EXPECT_EQ(rig.simple(Opcode::kStart).status, BootStatus::kOk);
  EXPECT_TRUE(rig.bl().start_requested());
  // The next reset without BOOT starts it, with no frame on the bus.
  EXPECT_EQ(rig.reset(false), BootDecision::kStartApplication);
  EXPECT_TRUE(rig.can().sent.empty());
  // With BOOT held it waits, and says why.
  EXPECT_EQ(rig.reset(true), BootDecision::kWait);
  Hello h;
  ASSERT_TRUE(decode_hello(rig.can().sent.at(0), kNode, &h));
  EXPECT_EQ(h.reason, WaitReason::kBootSelect);
  EXPECT_EQ(h.flags & kHelloAppValid, kHelloAppValid);
}

TEST_F(BootloaderTest, JournalWordsAreAsDocumented) {
  Rig rig(flash);
  const auto img = make_image({});
  rig.begin(img);
  rig.send_all(img, 0, 2 * kSegmentBytes);
  const uint8_t* j = flash.bytes().data() + kBoardLayout.journal.offset;
  EXPECT_EQ(le::get_u32(j + 0), kStagingRecordMark);
  EXPECT_EQ(le::get_u32(j + 4), 1u);
  EXPECT_EQ(le::get_u32(j + 8), img.size());
  EXPECT_EQ(le::get_u32(j + 12), tag_of(img));
  EXPECT_EQ(le::get_u32(j + 16), crc32_ieee(j, 16));
  EXPECT_EQ(le::get_u32(j + 20), kErasedWord);
  EXPECT_EQ(le::get_u32(j + 4 * kFirstMarkWord), kSegmentDoneMark | 0u);
  EXPECT_EQ(le::get_u32(j + 4 * (kFirstMarkWord + 1)), kSegmentDoneMark | 1u);
  EXPECT_EQ(le::get_u32(j + 4 * (kFirstMarkWord + 2)), kErasedWord);
  Request q;
  q.op = Opcode::kQuery;
  q.page = QueryPage::kStaging;
  const Reply s = rig.request(q);
  EXPECT_EQ(s.offset, 2 * kSegmentBytes);
  EXPECT_EQ(s.target, ImageTarget::kApplication);
}

TEST_F(BootloaderTest, TransferResumesAfterACutAtEverySegment) {
  const auto img = make_image({});
  const uint32_t segments = (static_cast<uint32_t>(img.size()) + kSegmentBytes - 1) / kSegmentBytes;
  for (uint32_t k = 0; k < segments; ++k) {
    SimFlash f(kBoardLayout);
    Rig rig(f);
    ASSERT_EQ(rig.begin(img).status, BootStatus::kOk);
    rig.send_all(img, 0, k * kSegmentBytes);
    // Power lost in the middle of segment k's program: a part of its words written.
    f.arm_cut(2, k);
    rig.segment(img, k * kSegmentBytes);
    EXPECT_TRUE(f.dead());
    rig.reset();
    const Reply b = rig.begin(img);
    ASSERT_EQ(b.status, BootStatus::kOk);
    EXPECT_EQ(b.offset, k * kSegmentBytes) << "segment " << k;
    rig.send_all(img, b.offset);
    EXPECT_EQ(rig.simple(Opcode::kVerify).status, BootStatus::kOk) << "segment " << k;
  }
}

TEST_F(BootloaderTest, AnotherImageStartsAfresh) {
  Rig rig(flash);
  const auto a = make_image({});
  ImageSpec sb;
  sb.seed = 2;
  const auto b = make_image(sb);
  rig.begin(a);
  rig.send_all(a, 0, 3 * kSegmentBytes);
  const Reply r = rig.begin(b);
  EXPECT_EQ(r.status, BootStatus::kOk);
  EXPECT_EQ(r.offset, 0u);
  rig.send_all(b);
  EXPECT_EQ(rig.simple(Opcode::kVerify).status, BootStatus::kOk);
}

TEST_F(BootloaderTest, CrcMismatchAndMissingDataAskForTheSegmentAgain) {
  Rig rig(flash);
  const auto img = make_image({});
  rig.begin(img);
  Reply r = rig.segment(img, 0, /*corrupt_at=*/100);
  EXPECT_EQ(r.status, BootStatus::kCrcMismatch);
  EXPECT_EQ(r.offset, 0u);
  r = rig.segment(img, 0, -1, /*skip_frame=*/3);
  EXPECT_EQ(r.status, BootStatus::kMissingData);
  EXPECT_EQ(r.offset, 0u);
  // A segment whose frames stop: poll drops it after the gap timeout.
  Request q;
  q.op = Opcode::kSegment;
  q.offset = 0;
  q.crc32 = crc32_ieee(img.data(), kSegmentBytes);
  rig.can().sent.clear();
  rig.bl().on_frame(encode_request(q, kNode), rig.now);
  rig.bl().on_frame(encode_data(0, img.data(), 7, kNode), rig.now);
  rig.bl().poll(rig.now + kSegmentGapTimeoutMs);
  EXPECT_EQ(rig.replies(), 0);
  rig.bl().poll(rig.now + kSegmentGapTimeoutMs + 1);
  ASSERT_TRUE(rig.last_reply(&r));
  EXPECT_EQ(r.op, Opcode::kSegment);
  EXPECT_EQ(r.status, BootStatus::kMissingData);
  // The segment then goes through; nothing of the failed ones was written.
  r = rig.segment(img, 0);
  EXPECT_EQ(r.status, BootStatus::kOk);
  EXPECT_EQ(r.offset, kSegmentBytes);
}

TEST_F(BootloaderTest, SegmentOffsetMustBeTheStagedPrefix) {
  Rig rig(flash);
  const auto img = make_image({});
  EXPECT_EQ(rig.segment(img, 0).status, BootStatus::kBadRequest);  // no kBegin yet
  rig.begin(img);
  rig.send_all(img, 0, 2 * kSegmentBytes);
  for (uint32_t off : {0u, kSegmentBytes, 3 * kSegmentBytes}) {
    const Reply r = rig.segment(img, off);
    EXPECT_EQ(r.status, BootStatus::kBadRequest) << off;
    EXPECT_EQ(r.offset, 2 * kSegmentBytes) << off;
  }
  EXPECT_EQ(rig.simple(Opcode::kVerify).status, BootStatus::kNotComplete);
  EXPECT_EQ(rig.simple(Opcode::kInstall).status, BootStatus::kNotComplete);
}

TEST_F(BootloaderTest, BeginRefusesWhatDoesNotFit) {
  Rig rig(flash);
  Request q;
  q.op = Opcode::kBegin;
  q.target = ImageTarget::kApplication;
  q.image_bytes = kBoardLayout.application.bytes + 1;
  EXPECT_EQ(rig.request(q).status, BootStatus::kTooLarge);
  q.target = ImageTarget::kCalibration;
  q.image_bytes = kBoardLayout.calibration.bytes + 1;
  EXPECT_EQ(rig.request(q).status, BootStatus::kTooLarge);
  q.image_bytes = 100;
  EXPECT_EQ(rig.request(q).status, BootStatus::kBadRequest);
}

// Each wrong image is refused at kVerify, cannot be installed, leaves the old
// application starting, and the next kBegin of its size and tag starts afresh.
void expect_refused(SimFlash& flash, const std::vector<uint8_t>& bad, BootStatus want) {
  Rig rig(flash);
  const auto old = make_image({});
  rig.flash_image(old);
  ASSERT_EQ(rig.begin(bad).status, BootStatus::kOk);
  rig.send_all(bad);
  EXPECT_EQ(rig.simple(Opcode::kVerify).status, want);
  // A retry (its first answer lost) hears the same refusal, not not_complete.
  EXPECT_EQ(rig.simple(Opcode::kVerify).status, want);
  EXPECT_EQ(rig.simple(Opcode::kInstall).status, BootStatus::kNotComplete);
  EXPECT_TRUE(slot_holds(flash, kBoardLayout.application, old));
  EXPECT_EQ(rig.reset(false), BootDecision::kStartApplication);
  rig.reset();
  EXPECT_EQ(rig.begin(bad).offset, 0u);
}

TEST_F(BootloaderTest, WrongHardwareIdIsRefused) {
  ImageSpec s;
  s.hardware_id = kHardwareId + 1;
  s.version[0] = 2;
  expect_refused(flash, make_image(s), BootStatus::kWrongHardware);
}

TEST_F(BootloaderTest, BadSignatureIsRefused) {
  ImageSpec s;
  s.version[0] = 2;
  auto img = make_image(s);
  img[image::kSignatureOffset + 10] ^= 1u;
  expect_refused(flash, img, BootStatus::kBadSignature);
  // A header changed after signing (the version) fails the signature too.
  SimFlash f2(kBoardLayout);
  auto img2 = make_image(s);
  img2[16] = 9;
  expect_refused(f2, img2, BootStatus::kBadSignature);
}

TEST_F(BootloaderTest, DigestMismatchIsRefused) {
  ImageSpec s;
  s.version[0] = 2;
  auto img = make_image(s);
  img[image::kHeaderBytes + 4000] ^= 0x80u;
  expect_refused(flash, img, BootStatus::kDigestMismatch);
}

TEST_F(BootloaderTest, BadHeaderIsRefused) {
  ImageSpec s;
  auto img = make_image(s);
  img[0] ^= 1u;  // magic
  expect_refused(flash, img, BootStatus::kBadHeader);
  SimFlash f2(kBoardLayout);
  s.target = ImageTarget::kCalibration;  // a calibration image sent as an application
  expect_refused(f2, make_image(s), BootStatus::kBadHeader);
}

TEST_F(BootloaderTest, CorruptedApplicationIsNeverStarted) {
  const auto img = make_image({});
  const uint32_t app = kBoardLayout.application.offset;
  // A payload byte (digest), a header byte (signature), the signature itself, the magic.
  for (uint32_t at : {app + image::kHeaderBytes + 17u, app + 18u, app + image::kSignatureOffset + 3u, app + 1u}) {
    SimFlash f(kBoardLayout);
    Rig rig(f);
    rig.flash_image(img);
    f.bytes()[at] ^= 1u;  // one bit flipped (a worn cell, a stray write)
    EXPECT_EQ(rig.reset(false), BootDecision::kWait) << at;
    Hello h;
    ASSERT_TRUE(decode_hello(rig.can().sent.at(0), kNode, &h));
    EXPECT_EQ(h.reason, WaitReason::kNoValidApplication);
    EXPECT_EQ(h.flags & kHelloAppValid, 0);
    EXPECT_EQ(rig.simple(Opcode::kStart).status, BootStatus::kNoValidImage);
    EXPECT_FALSE(rig.bl().start_requested());
  }
}

// The install cut at each of its flash operations (the install record's
// erase and words, the slot's erase, every chunk of the copy and its read
// back, the slot check, the done mark): the next reset starts the old or the
// new image, whole, and once the install record is in, always the new one.
TEST_F(BootloaderTest, InstallCutAtEveryStepIsFinishedAtReset) {
  const auto v1 = make_image({});
  ImageSpec s2;
  s2.version[0] = 2;
  s2.seed = 7;
  s2.payload_bytes = 9000;
  const auto v2 = make_image(s2);
  Rig base_rig(flash);
  base_rig.flash_image(v1);
  ASSERT_EQ(base_rig.begin(v2).status, BootStatus::kOk);
  base_rig.send_all(v2);
  ASSERT_EQ(base_rig.simple(Opcode::kVerify).status, BootStatus::kOk);
  const std::vector<uint8_t> before = flash.bytes();

  // How many flash operations a whole install takes.
  flash.clear_log();
  ASSERT_EQ(base_rig.simple(Opcode::kInstall).status, BootStatus::kOk);
  const uint64_t install_ops = flash.ops();
  ASSERT_GT(install_ops, 50u);
  int finished = 0;
  bool seen_new = false;
  for (uint64_t cut = 0; cut < install_ops; ++cut) {
    SimFlash f(kBoardLayout);
    f.bytes() = before;
    Rig rig(f);  // a reset on the verified staging (the verify is RAM state: redo it)
    ASSERT_EQ(rig.begin(v2).offset, v2.size());
    ASSERT_EQ(rig.simple(Opcode::kVerify).status, BootStatus::kOk);
    f.arm_cut(cut, cut);
    rig.simple(Opcode::kInstall);
    ASSERT_TRUE(f.dead()) << cut;
    ASSERT_EQ(rig.reset(false), BootDecision::kStartApplication) << "cut at operation " << cut;
    const bool is_new = slot_holds(f, kBoardLayout.application, v2);
    EXPECT_TRUE(is_new || slot_holds(f, kBoardLayout.application, v1)) << cut;
    EXPECT_TRUE(is_new || !seen_new) << "the old image back after a later cut: " << cut;
    seen_new = seen_new || is_new;
    finished += rig.bl().install_resumed() && is_new ? 1 : 0;
    StagingRecord r;
    Journal j(f);
    EXPECT_NE(j.read_install(&r), InstallState::kPending) << cut;
    // And the boot takes the next update as usual.
    rig.reset();
    const uint32_t from = rig.begin(v2).offset;
    rig.send_all(v2, from);
    EXPECT_EQ(rig.simple(Opcode::kVerify).status, BootStatus::kOk);
    EXPECT_EQ(rig.simple(Opcode::kInstall).status, BootStatus::kOk);
    EXPECT_EQ(rig.simple(Opcode::kInstall).status, BootStatus::kOk);  // repeated: idempotent
  }
  EXPECT_GT(finished, static_cast<int>(install_ops) / 2);  // most cuts land after the record: finished at reset
}

// A reset cut again while it finishes the install: still old or new, and the
// reset after that finishes it.
TEST_F(BootloaderTest, ResetCutWhileFinishingAnInstallFinishesNextTime) {
  const auto v1 = make_image({});
  ImageSpec s2;
  s2.version[0] = 2;
  s2.seed = 9;
  const auto v2 = make_image(s2);
  Rig rig(flash);
  rig.flash_image(v1);
  rig.begin(v2);
  rig.send_all(v2);
  ASSERT_EQ(rig.simple(Opcode::kVerify).status, BootStatus::kOk);
  flash.arm_cut(40, 1);  // into the copy
  rig.simple(Opcode::kInstall);
  const std::vector<uint8_t> cut_once = flash.bytes();
  flash.clear_log();
  rig.reset(false);
  const uint64_t reset_ops = flash.ops();
  for (uint64_t cut = 0; cut < reset_ops; cut += 3) {
    SimFlash f(kBoardLayout);
    Rig r2(f);  // (on an erased flash: only to have a rig)
    f.bytes() = cut_once;
    f.arm_cut(cut, cut);
    r2.reset(false);  // cut
    EXPECT_TRUE(f.dead()) << cut;
    const BootDecision d = r2.reset(false);
    EXPECT_EQ(d, BootDecision::kStartApplication) << cut;
    EXPECT_TRUE(slot_holds(f, kBoardLayout.application, v2)) << cut;
  }
}

TEST_F(BootloaderTest, CalibrationImageInstallsIntoItsSlot) {
  Rig rig(flash);
  ImageSpec s;
  s.target = ImageTarget::kCalibration;
  s.payload_bytes = 3000;
  const auto cal = make_image(s);
  ASSERT_EQ(rig.begin(cal, ImageTarget::kCalibration).status, BootStatus::kOk);
  rig.send_all(cal);
  EXPECT_EQ(rig.simple(Opcode::kVerify).status, BootStatus::kOk);
  EXPECT_EQ(rig.simple(Opcode::kInstall).status, BootStatus::kOk);
  EXPECT_TRUE(slot_holds(flash, kBoardLayout.calibration, cal));
  Request q;
  q.op = Opcode::kQuery;
  q.page = QueryPage::kCalibration;
  EXPECT_EQ(rig.request(q).calibration_crc, crc32_ieee(cal.data() + image::kHeaderBytes, 3000));
  EXPECT_EQ(rig.simple(Opcode::kStart).status, BootStatus::kNoValidImage);  // no application yet
}

TEST_F(BootloaderTest, OtherNodesAndFramesAreIgnored) {
  Rig rig(flash);
  rig.can().sent.clear();
  Request q;
  q.op = Opcode::kQuery;
  rig.bl().on_frame(encode_request(q, kNode + 1), rig.now);
  CanFrame ext = encode_request(q, kNode);
  ext.flags = CanFrame::kExtended;
  rig.bl().on_frame(ext, rig.now);
  EXPECT_TRUE(rig.can().sent.empty());
}

// Installs img into a posix flash file by frames, as a host would.
void install_into_file(const std::string& path, const std::vector<uint8_t>& img) {
  RecordingCan can;
  FileFlash f(kPosixLayout);
  std::string error;
  ASSERT_TRUE(f.open(path, &error)) << error;
  Bootloader bl(f, can, BootConfig{kNode, kHardwareId, kSigningPublicKey});
  EXPECT_EQ(bl.at_reset(true, 0), BootDecision::kWait);
  Request q;
  q.op = Opcode::kBegin;
  q.target = ImageTarget::kApplication;
  q.image_bytes = static_cast<uint32_t>(img.size());
  q.image_tag = tag_of(img);
  bl.on_frame(encode_request(q, kNode), 0);
  for (uint32_t off = 0; off < img.size(); off += kSegmentBytes) {
    const uint32_t n = segment_length(off, static_cast<uint32_t>(img.size()));
    Request s;
    s.op = Opcode::kSegment;
    s.offset = off;
    s.crc32 = crc32_ieee(img.data() + off, n);
    bl.on_frame(encode_request(s, kNode), 0);
    for (int i = 0; i < frames_for(n); ++i) {
      uint8_t b[7] = {};
      for (uint32_t j = 0; j < 7 && 7u * i + j < n; ++j) b[j] = img[off + 7u * i + j];
      bl.on_frame(encode_data(static_cast<uint8_t>(i), b, 7, kNode), 0);
    }
  }
  for (Opcode op : {Opcode::kVerify, Opcode::kInstall}) {
    Request r;
    r.op = op;
    bl.on_frame(encode_request(r, kNode), 0);
    Reply rep;
    ASSERT_TRUE(decode_reply(can.sent.back(), kNode, &rep));
    ASSERT_EQ(rep.status, BootStatus::kOk) << static_cast<int>(op);
  }
}

// The posix port's file flash: an image installed through one FileFlash is
// started by a reset on the file reopened.
TEST_F(BootloaderTest, FileFlashKeepsAnInstallAcrossReopen) {
  const std::string path = ::testing::TempDir() + "bootloader_test_flash.bin";
  std::remove(path.c_str());
  const auto img = make_image({});
  install_into_file(path, img);
  FileFlash f(kPosixLayout);
  std::string error;
  ASSERT_TRUE(f.open(path, &error)) << error;
  RecordingCan can;
  Bootloader bl(f, can, BootConfig{kNode, kHardwareId, kSigningPublicKey});
  EXPECT_EQ(bl.at_reset(false, 0), BootDecision::kStartApplication);
  EXPECT_EQ(bl.application_header().payload_bytes, 5001u);
  EXPECT_TRUE(can.sent.empty());
  std::remove(path.c_str());
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// magstride-boot-posix itself, without SocketCAN: a valid application (here a
// shell script) is written to FLASH.app and exec'd with the arguments after
// --, before any bus is opened; a corrupted one is not started (the process
// then needs its bus to wait, and exits 1 without one).
TEST_F(BootloaderTest, PosixPortStartsTheInstalledApplicationOnly) {
  const std::string dir = ::testing::TempDir() + "boot_posix_test";
  ASSERT_EQ(0, std::system(("rm -rf '" + dir + "' && mkdir -p '" + dir + "'").c_str()));
  const std::string flash_path = dir + "/flash.bin";
  const std::string script = "#!/bin/sh\necho \"started $0 $*\"\n";
  const std::vector<uint8_t> payload(script.begin(), script.end());
  install_into_file(flash_path, make_image({}, &payload));
  const std::string cmd = std::string("'") + MAGSTRIDE_BOOT_POSIX_EXE + "' --flash '" + flash_path +
                          "' --socketcan magstride-no-such-can --node 5 -- one two >'" + dir + "/out' 2>'" + dir +
                          "/err'";
  EXPECT_EQ(0, std::system(cmd.c_str())) << slurp(dir + "/err");
  EXPECT_EQ(slurp(dir + "/out"), "started " + flash_path + ".app one two\n");
  EXPECT_EQ(slurp(flash_path + ".app"), script);

  // One payload byte changed in the slot: not started, the old FLASH.app left unrun.
  ASSERT_EQ(0, std::remove((flash_path + ".app").c_str()));
  {
    std::fstream f(flash_path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(kPosixLayout.application.offset + image::kHeaderBytes + 12);
    f.put('X');
  }
  const int status = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << status;
  EXPECT_EQ(slurp(dir + "/out"), "");
  // No SocketCAN in this kernel, or no such interface: either way it names CAN.
  EXPECT_NE(slurp(dir + "/err").find("CAN"), std::string::npos) << slurp(dir + "/err");
  std::ifstream app(flash_path + ".app");
  EXPECT_FALSE(app.good());
}

}  // namespace
}  // namespace magstride::boot

// BootClient against a scripted boot on the frame level: the fake below
// answers the requests as boot_protocol.h says (staging, segment CRCs, data
// frame order, the gap timeout, resume offsets) on a virtual clock, and can
// drop, corrupt, delay and interleave frames. The real Bootloader meets the
// client in tools/flash-faults and the VM test.
#include <gtest/gtest.h>

#include <cstdint>
#include <deque>
#include <random>
#include <set>
#include <vector>

#include "common/field/calibration_blob.h"
#include "common/protocol/boot_client.h"
#include "common/protocol/firmware_image.h"

namespace magstride::boot {
namespace {

constexpr int kNode = 5;
constexpr uint32_t kHardwareId = 0xB0075EEDu;

class FakeBoot : public BootLink {
 public:
  // Script
  uint32_t up_at_ms = 0;             // the boot runs (hellos, answers) from here
  bool sends_hellos = true;
  std::set<uint32_t> drop_host_frames;     // indices of frames the host sends
  std::set<uint32_t> corrupt_data_frames;  // indices among the host's data frames
  std::set<uint32_t> drop_replies;         // indices of the boot's replies
  std::set<uint32_t> delay_replies;        // these replies come 700 ms late
  uint32_t install_delay_ms = 50;
  uint32_t segment_reply_ms = 1;  // the data frames' time on the bus, roughly
  BootStatus verify_status = BootStatus::kOk;
  uint32_t staged_prefix = 0;  // begin resumes this much of the same image
  bool noise = false;          // other nodes' frames and this node's hellos between replies
  bool application_running = false;

  // Observed
  std::vector<uint8_t> staging;
  uint32_t image_bytes = 0, next = 0, queries = 0, begins = 0, verifies = 0, installs = 0, starts = 0;
  uint32_t segment_requests = 0;
  bool installed = false, started = false;

  bool send(const CanFrame& f) override {
    const uint32_t index = host_frames_++;
    if (noise) push(t_, foreign_frame(index));
    if (drop_host_frames.count(index) || t_ < up_at_ms || application_running) return true;
    Request r;
    uint8_t di = 0, bytes[7];
    if (decode_request(f, kNode, &r)) on_request(r);
    else if (decode_data(f, kNode, &di, bytes)) on_data(di, bytes);
    return true;
  }

  bool receive(CanFrame* out, uint32_t timeout_ms) override {
    const uint32_t until = t_ + timeout_ms;
    schedule_background(until);
    size_t best = queue_.size();
    for (size_t i = 0; i < queue_.size(); ++i)
      if (queue_[i].first <= until && (best == queue_.size() || queue_[i].first < queue_[best].first)) best = i;
    if (best == queue_.size()) {
      t_ = until;
      return false;
    }
    if (queue_[best].first > t_) t_ = queue_[best].first;
    *out = queue_[best].second;
    queue_.erase(queue_.begin() + static_cast<long>(best));
    return true;
  }

  uint32_t now_ms() override { return t_; }

 private:
  void push(uint32_t at, const CanFrame& f) { queue_.emplace_back(at, f); }

  void reply(Reply r) {
    const uint32_t index = replies_++;
    if (drop_replies.count(index)) return;
    const uint32_t delay = r.op == Opcode::kInstall ? install_delay_ms : r.op == Opcode::kSegment ? segment_reply_ms : 1;
    push(t_ + delay + (delay_replies.count(index) ? 700u : 0u), encode_reply(r, kNode));
  }

  CanFrame foreign_frame(uint32_t i) const {
    Reply other;
    other.op = Opcode::kSegment;
    other.status = BootStatus::kOk;
    other.offset = 0x7000;
    Hello h;
    h.hardware_id = 0x1234;
    switch (i % 4) {
      case 0: return encode_reply(other, kNode + 1);  // another boot's reply
      case 1: return encode_hello(h, kNode + 2);
      case 2: {
        CanFrame f;  // an application frame of another node
        f.id = can::can_id(can::MsgType::kStatus, kNode + 3);
        f.len = 8;
        return f;
      }
      default: return encode_hello(hello(), kNode);  // this boot keeps saying hello
    }
  }

  Hello hello() const {
    Hello h;
    h.hardware_id = kHardwareId;
    h.reason = WaitReason::kBootSelect;
    return h;
  }

  // Hellos every kHelloPeriodMs while up; the application's Status frames
  // when it runs; kMissingData when a segment's frames stop.
  void schedule_background(uint32_t until) {
    for (; sends_hellos && !application_running && next_hello_ <= until; next_hello_ += kHelloPeriodMs)
      if (next_hello_ >= up_at_ms) push(next_hello_, encode_hello(hello(), kNode));
    for (; application_running && next_app_ <= until; next_app_ += 100) {
      CanFrame f;
      f.id = can::can_id(can::MsgType::kStatus, kNode);
      f.len = 8;
      push(next_app_, f);
    }
    if (seg_active_ && until >= seg_last_ms_ + kSegmentGapTimeoutMs) {
      const uint32_t saved = t_;
      t_ = seg_last_ms_ + kSegmentGapTimeoutMs;
      segment_reply(BootStatus::kMissingData);
      t_ = saved > t_ ? saved : t_;
    }
  }

  void on_request(const Request& r) {
    Reply a;
    a.op = r.op;
    switch (r.op) {
      case Opcode::kQuery:
        ++queries;
        a.page = r.page;
        a.version[0] = 1;
        a.version[1] = 2;
        a.version[2] = 3;
        if (r.page == QueryPage::kStaging) a.offset = next;
        break;
      case Opcode::kBegin:
        ++begins;
        image_bytes = r.image_bytes;
        next = staged_prefix;
        if (staging.size() != r.image_bytes) {
          staging.assign(r.image_bytes, 0xFF);
          next = 0;
        }
        a.offset = next;
        break;
      case Opcode::kSegment: return start_segment(r);
      case Opcode::kVerify:
        ++verifies;
        a.status = next == image_bytes && image_bytes > 0 ? verify_status : BootStatus::kNotComplete;
        break;
      case Opcode::kInstall:
        ++installs;
        installed = true;
        break;
      case Opcode::kStart:
        ++starts;
        started = true;
        break;
    }
    reply(a);
  }

  void start_segment(const Request& r) {
    ++segment_requests;
    if (image_bytes == 0 || r.offset != next) {
      Reply a;
      a.op = Opcode::kSegment;
      a.status = BootStatus::kBadRequest;
      a.offset = next;
      reply(a);
      return;
    }
    seg_active_ = true;
    seg_offset_ = r.offset;
    seg_crc_ = r.crc32;
    seg_bytes_ = segment_length(r.offset, image_bytes);
    seg_frames_ = 0;
    seg_last_ms_ = t_;
    seg_buf_.assign(seg_bytes_, 0);
  }

  void on_data(uint8_t index, const uint8_t* bytes) {
    const uint32_t data_index = data_frames_++;
    if (!seg_active_) return;
    if (index != seg_frames_) return segment_reply(BootStatus::kMissingData);
    for (int i = 0; i < kDataBytesPerFrame; ++i) {
      const uint32_t at = static_cast<uint32_t>(index) * kDataBytesPerFrame + static_cast<uint32_t>(i);
      if (at < seg_bytes_) seg_buf_[at] = bytes[i] ^ (corrupt_data_frames.count(data_index) && i == 0 ? 0x10 : 0);
    }
    ++seg_frames_;
    seg_last_ms_ = t_;
    if (seg_frames_ < static_cast<uint32_t>(frames_for(seg_bytes_))) return;
    if (crc32_ieee(seg_buf_.data(), seg_buf_.size()) != seg_crc_) return segment_reply(BootStatus::kCrcMismatch);
    std::copy(seg_buf_.begin(), seg_buf_.end(), staging.begin() + seg_offset_);
    next = seg_offset_ + seg_bytes_;
    segment_reply(BootStatus::kOk);
  }

  void segment_reply(BootStatus s) {
    seg_active_ = false;
    Reply a;
    a.op = Opcode::kSegment;
    a.status = s;
    a.offset = s == BootStatus::kOk ? next : seg_offset_;
    reply(a);
  }

  uint32_t t_ = 0, next_hello_ = 0, next_app_ = 0;
  uint32_t host_frames_ = 0, data_frames_ = 0, replies_ = 0;
  std::deque<std::pair<uint32_t, CanFrame>> queue_;
  bool seg_active_ = false;
  uint32_t seg_offset_ = 0, seg_crc_ = 0, seg_bytes_ = 0, seg_frames_ = 0, seg_last_ms_ = 0;
  std::vector<uint8_t> seg_buf_;
};

// A well-formed image (header + payload) of payload_bytes, fixed seed; no
// signature: the client never looks at it.
std::vector<uint8_t> make_image(uint32_t payload_bytes, uint32_t seed = 24) {
  std::vector<uint8_t> img(image::kHeaderBytes + payload_bytes);
  std::mt19937 rng(seed);
  for (uint32_t i = 0; i < payload_bytes; ++i) img[image::kHeaderBytes + i] = static_cast<uint8_t>(rng());
  image::Header h;
  h.hardware_id = kHardwareId;
  h.target = static_cast<uint8_t>(ImageTarget::kApplication);
  h.payload_bytes = payload_bytes;
  for (size_t i = 0; i < image::kDigestBytes; ++i) h.payload_sha256[i] = static_cast<uint8_t>(rng());
  image::write_header(h, img.data());
  return img;
}

struct Progress {
  std::vector<uint32_t> done;
  uint32_t total = 0;
  static void on(void* ctx, uint32_t d, uint32_t t) {
    auto* p = static_cast<Progress*>(ctx);
    p->done.push_back(d);
    p->total = t;
  }
};

StepResult flash(FakeBoot& boot, const std::vector<uint8_t>& img, Progress* p = nullptr, uint32_t* resumed = nullptr) {
  BootClient c(kNode, boot);
  uint32_t r = 0;
  StepResult s = c.flash_image(img.data(), static_cast<uint32_t>(img.size()), p ? &Progress::on : nullptr, p, &r);
  if (resumed) *resumed = r;
  return s;
}

TEST(BootClient, WaitForHelloQueriesUntilTheBootComesUp) {
  FakeBoot boot;
  boot.up_at_ms = 1050;
  BootClient c(kNode, boot);
  Hello h;
  const StepResult s = c.wait_for_hello(3000, &h);
  ASSERT_TRUE(s.ok()) << s.detail;
  EXPECT_EQ(h.hardware_id, kHardwareId);
  EXPECT_GE(boot.now_ms(), 1050u);
  EXPECT_LE(boot.now_ms(), 1050u + kHelloPeriodMs);
  EXPECT_GE(c.frames_sent(), 5u);  // a query each kHelloPeriodMs while nobody answered
}

TEST(BootClient, WaitForHelloWithoutABootIsNoAnswer) {
  FakeBoot boot;
  boot.up_at_ms = 100000;
  BootClient c(kNode, boot);
  Hello h;
  const StepResult s = c.wait_for_hello(2000, &h);
  EXPECT_EQ(s.status, StepStatus::kNoAnswer);
  EXPECT_EQ(boot.now_ms(), 2000u);
  EXPECT_EQ(c.frames_sent(), 10u);
  EXPECT_EQ(c.application_frames_seen(), 0u);
}

TEST(BootClient, WaitForHelloSeesTheRunningApplication) {
  FakeBoot boot;
  boot.application_running = true;
  BootClient c(kNode, boot);
  Hello h;
  const StepResult s = c.wait_for_hello(1000, &h);
  EXPECT_EQ(s.status, StepStatus::kNoAnswer);
  EXPECT_GE(c.application_frames_seen(), 9u);
  EXPECT_STREQ(s.detail, "no hello: this node's application is running");
}

TEST(BootClient, WaitForHelloOfABootThatOnlyAnswersIsBadReply) {
  FakeBoot boot;
  boot.sends_hellos = false;
  BootClient c(kNode, boot);
  Hello h;
  EXPECT_EQ(c.wait_for_hello(1000, &h).status, StepStatus::kBadReply);
}

TEST(BootClient, QueryReturnsTheAskedPage) {
  FakeBoot boot;
  boot.noise = true;
  BootClient c(kNode, boot);
  Reply r;
  ASSERT_TRUE(c.query(QueryPage::kApplication, &r).ok());
  EXPECT_EQ(r.page, QueryPage::kApplication);
  EXPECT_EQ(r.version[0], 1);
  EXPECT_EQ(r.version[2], 3);
  ASSERT_TRUE(c.query(QueryPage::kStaging, &r).ok());
  EXPECT_EQ(r.page, QueryPage::kStaging);
}

TEST(BootClient, FullTransferLandsByteForByte) {
  FakeBoot boot;
  const std::vector<uint8_t> img = make_image(10 * kSegmentBytes + 333);
  Progress p;
  const StepResult s = flash(boot, img, &p);
  ASSERT_TRUE(s.ok()) << step_status_name(s.status) << " " << s.detail;
  EXPECT_EQ(boot.staging, img);
  EXPECT_TRUE(boot.installed);
  EXPECT_EQ(s.retries, 0u);
  EXPECT_EQ(boot.segment_requests, 11u);
  ASSERT_FALSE(p.done.empty());
  EXPECT_EQ(p.done.front(), 0u);
  EXPECT_EQ(p.done.back(), img.size());
  EXPECT_EQ(p.total, img.size());
  for (size_t i = 1; i < p.done.size(); ++i) EXPECT_GT(p.done[i], p.done[i - 1]);
}

TEST(BootClient, ResumesFromTheBootsOffset) {
  FakeBoot boot;
  const std::vector<uint8_t> img = make_image(6 * kSegmentBytes);
  boot.staging = img;  // the first 3 segments survived a cut
  boot.staged_prefix = 3 * kSegmentBytes;
  uint32_t resumed = 0;
  const StepResult s = flash(boot, img, nullptr, &resumed);
  ASSERT_TRUE(s.ok()) << s.detail;
  EXPECT_EQ(resumed, 3 * kSegmentBytes);
  EXPECT_EQ(boot.segment_requests, 4u);  // 3072..6656 in 4 segments (the header makes 6.5)
  EXPECT_EQ(boot.staging, img);
}

TEST(BootClient, CorruptedSegmentIsSentAgain) {
  FakeBoot boot;
  boot.corrupt_data_frames = {200, 201};  // segment 1, then its first retry
  const std::vector<uint8_t> img = make_image(4 * kSegmentBytes);
  const StepResult s = flash(boot, img);
  ASSERT_TRUE(s.ok()) << s.detail;
  EXPECT_EQ(s.retries, 1u);
  EXPECT_EQ(boot.staging, img);
}

TEST(BootClient, LostDataFrameIsSentAgain) {
  FakeBoot boot;
  boot.drop_host_frames = {30, 149 + 148};  // a middle frame of segment 0; the last frame of segment 1
  const std::vector<uint8_t> img = make_image(4 * kSegmentBytes);
  const StepResult s = flash(boot, img);
  ASSERT_TRUE(s.ok()) << s.detail;
  EXPECT_EQ(s.retries, 2u);
  EXPECT_EQ(boot.staging, img);
}

TEST(BootClient, LostReplyIsSentAgainAndTheBootsOffsetFollowed) {
  FakeBoot boot;
  boot.drop_replies = {3};  // begin is reply 0; segment 2's kOk is lost
  boot.noise = true;
  const std::vector<uint8_t> img = make_image(5 * kSegmentBytes);
  const StepResult s = flash(boot, img);
  ASSERT_TRUE(s.ok()) << s.detail;
  EXPECT_EQ(s.retries, 1u);  // the resend is answered kBadRequest, next_offset = segment 3: followed
  EXPECT_EQ(boot.staging, img);
}

TEST(BootClient, LateReplyIsNotTakenForTheNextOne) {
  FakeBoot boot;
  // Segment 1's kOk comes 700 ms late, while the client waits for a later
  // segment's reply (30 ms each): skipped, not taken for that one's.
  boot.delay_replies = {2};
  boot.segment_reply_ms = 30;
  const std::vector<uint8_t> img = make_image(14 * kSegmentBytes);
  const StepResult s = flash(boot, img);
  ASSERT_TRUE(s.ok()) << step_status_name(s.status) << " " << s.detail;
  EXPECT_EQ(s.retries, 1u);
  EXPECT_EQ(boot.staging, img);
  EXPECT_GT(boot.now_ms(), 900u);  // the stale reply (at ~760 ms) came while segments were still going
}

TEST(BootClient, GivesUpAfterThreeRetries) {
  FakeBoot boot;
  for (uint32_t k = 0; k < 4; ++k) boot.corrupt_data_frames.insert(147 * (2 + k));  // segment 2, 4 times
  const std::vector<uint8_t> img = make_image(6 * kSegmentBytes);
  const StepResult s = flash(boot, img);
  EXPECT_EQ(s.status, StepStatus::kBootError);
  EXPECT_EQ(s.boot, BootStatus::kCrcMismatch);
  EXPECT_EQ(s.op, Opcode::kSegment);
  EXPECT_EQ(s.offset, 2 * kSegmentBytes);
  EXPECT_EQ(s.retries, 3u);
  EXPECT_FALSE(boot.installed);
}

TEST(BootClient, SilentBootIsATransferTimeout) {
  FakeBoot boot;
  const std::vector<uint8_t> img = make_image(3 * kSegmentBytes);
  for (uint32_t r = 2; r < 10; ++r) boot.drop_replies.insert(r);  // segment 1 onwards: nothing
  for (uint32_t f = 149; f < 149 * 8; ++f) boot.drop_host_frames.insert(f);
  const StepResult s = flash(boot, img);
  EXPECT_EQ(s.status, StepStatus::kTimeout);
  EXPECT_EQ(s.op, Opcode::kSegment);
  EXPECT_EQ(s.offset, kSegmentBytes);
  EXPECT_EQ(s.retries, 3u);
}

TEST(BootClient, VerifyRefusalCarriesTheBootsStatus) {
  FakeBoot boot;
  boot.verify_status = BootStatus::kBadSignature;
  const StepResult s = flash(boot, make_image(2000));
  EXPECT_EQ(s.status, StepStatus::kBootError);
  EXPECT_EQ(s.op, Opcode::kVerify);
  EXPECT_EQ(s.boot, BootStatus::kBadSignature);
  EXPECT_FALSE(boot.installed);
}

TEST(BootClient, InstallWaitsLong) {
  FakeBoot boot;
  boot.install_delay_ms = 12000;
  const StepResult s = flash(boot, make_image(2000));
  ASSERT_TRUE(s.ok()) << s.detail;
  EXPECT_EQ(boot.installs, 1u);
}

TEST(BootClient, ForeignFramesAreIgnored) {
  FakeBoot boot;
  boot.noise = true;
  const std::vector<uint8_t> img = make_image(7 * kSegmentBytes + 5);
  const StepResult s = flash(boot, img);
  ASSERT_TRUE(s.ok()) << s.detail;
  EXPECT_EQ(s.retries, 0u);
  EXPECT_EQ(boot.staging, img);
}

TEST(BootClient, StartIsAnswered) {
  FakeBoot boot;
  BootClient c(kNode, boot);
  EXPECT_TRUE(c.start().ok());
  EXPECT_TRUE(boot.started);
}

TEST(BootClient, ImageTagIsTheDigestsFirstThreeBytes) {
  const std::vector<uint8_t> img = make_image(100);
  EXPECT_EQ(image_tag(img.data()), uint32_t(img[32]) | uint32_t(img[33]) << 8 | uint32_t(img[34]) << 16);
  EXPECT_EQ(image_target(img.data()), ImageTarget::kApplication);
}

}  // namespace
}  // namespace magstride::boot

// The bootloader's frames and the image header, byte for byte against the
// layouts written in common/protocol/boot_protocol.h and firmware_image.h.
#include <gtest/gtest.h>

#include <cstring>

#include "common/protocol/boot_protocol.h"
#include "common/protocol/firmware_image.h"

using namespace magstride;
using namespace magstride::boot;

namespace {

CanFrame bytes_frame(int type, int node, std::initializer_list<uint8_t> b) {
  CanFrame f;
  f.id = boot_can_id(type, node);
  f.len = 8;
  int i = 0;
  for (uint8_t v : b) f.data[i++] = v;
  return f;
}

void expect_bytes(const CanFrame& f, std::initializer_list<uint8_t> b) {
  ASSERT_EQ(f.len, 8);
  int i = 0;
  for (uint8_t v : b) {
    EXPECT_EQ(f.data[i], v) << "byte " << i;
    ++i;
  }
}

}  // namespace

TEST(BootProtocol, IdentifiersShareTheApplicationsNodeLayout) {
  EXPECT_EQ(boot_can_id(kTypeRequest, 3), 0x403u);
  EXPECT_EQ(boot_can_id(kTypeData, 63), 0x47Fu);
  EXPECT_EQ(boot_can_id(kTypeReply, 0), 0x480u);
  EXPECT_EQ(boot_can_id(kTypeHello, 7), 0x4C7u);
  EXPECT_EQ(can::type_of(boot_can_id(kTypeHello, 7)), kTypeHello);
  EXPECT_EQ(can::node_of(boot_can_id(kTypeHello, 7)), 7);
}

TEST(BootProtocol, RequestBytesAreTheDocumentedLayout) {
  Request b;
  b.op = Opcode::kBegin;
  b.target = ImageTarget::kCalibration;
  b.image_bytes = 0x123456;
  b.image_tag = 0xABCDEF;
  expect_bytes(encode_request(b, 5), {2, 2, 0x56, 0x34, 0x12, 0xEF, 0xCD, 0xAB});
  Request s;
  s.op = Opcode::kSegment;
  s.offset = 0x0C0400;
  s.crc32 = 0xDEADBEEF;
  expect_bytes(encode_request(s, 5), {3, 0x00, 0x04, 0x0C, 0xEF, 0xBE, 0xAD, 0xDE});
  Request q;
  q.op = Opcode::kQuery;
  q.page = QueryPage::kStaging;
  expect_bytes(encode_request(q, 5), {1, 2, 0, 0, 0, 0, 0, 0});
  for (Opcode op : {Opcode::kVerify, Opcode::kInstall, Opcode::kStart}) {
    Request r;
    r.op = op;
    expect_bytes(encode_request(r, 5), {static_cast<uint8_t>(op), 0, 0, 0, 0, 0, 0, 0});
  }
}

TEST(BootProtocol, RequestsRoundTripAndBadOnesAreRefused) {
  Request b;
  b.op = Opcode::kBegin;
  b.target = ImageTarget::kApplication;
  b.image_bytes = 300000;
  b.image_tag = 0x010203;
  Request out;
  ASSERT_TRUE(decode_request(encode_request(b, 9), 9, &out));
  EXPECT_EQ(out.op, Opcode::kBegin);
  EXPECT_EQ(out.target, ImageTarget::kApplication);
  EXPECT_EQ(out.image_bytes, 300000u);
  EXPECT_EQ(out.image_tag, 0x010203u);
  // Another node's, another type, a short or extended frame: not ours.
  EXPECT_FALSE(decode_request(encode_request(b, 9), 8, &out));
  CanFrame f = encode_request(b, 9);
  f.len = 7;
  EXPECT_FALSE(decode_request(f, 9, &out));
  f = encode_request(b, 9);
  f.flags = CanFrame::kExtended;
  EXPECT_FALSE(decode_request(f, 9, &out));
  EXPECT_FALSE(decode_request(bytes_frame(kTypeData, 9, {2, 1}), 9, &out));
  // Unknown opcodes and out-of-range fields.
  for (int op : {0, 7, 255}) EXPECT_FALSE(decode_request(bytes_frame(kTypeRequest, 9, {uint8_t(op)}), 9, &out)) << op;
  EXPECT_FALSE(decode_request(bytes_frame(kTypeRequest, 9, {2, 0}), 9, &out));   // target none
  EXPECT_FALSE(decode_request(bytes_frame(kTypeRequest, 9, {2, 3}), 9, &out));   // target 3
  EXPECT_FALSE(decode_request(bytes_frame(kTypeRequest, 9, {1, 3}), 9, &out));   // page 3
  EXPECT_FALSE(decode_request(bytes_frame(kTypeRequest, 9, {3, 1, 0, 0}), 9, &out));  // offset 1: not a segment start
  EXPECT_TRUE(decode_request(bytes_frame(kTypeRequest, 9, {3, 0, 4, 0}), 9, &out));   // offset 1024
  EXPECT_EQ(out.offset, 1024u);
}

TEST(BootProtocol, DataFramesCarrySevenBytesAfterTheirIndex) {
  const uint8_t bytes[7] = {1, 2, 3, 4, 5, 6, 7};
  expect_bytes(encode_data(146, bytes, 7, 2), {146, 1, 2, 3, 4, 5, 6, 7});
  expect_bytes(encode_data(3, bytes, 2, 2), {3, 1, 2, 0, 0, 0, 0, 0});  // the last frame: zero-padded
  uint8_t index = 0, got[7];
  ASSERT_TRUE(decode_data(encode_data(146, bytes, 7, 2), 2, &index, got));
  EXPECT_EQ(index, 146);
  EXPECT_EQ(0, std::memcmp(got, bytes, 7));
  EXPECT_FALSE(decode_data(encode_data(1, bytes, 7, 2), 3, &index, got));
  EXPECT_EQ(frames_for(kSegmentBytes), kMaxFramesPerSegment);
  EXPECT_EQ(kMaxFramesPerSegment, 147);
  EXPECT_EQ(frames_for(1), 1);
  EXPECT_EQ(frames_for(7), 1);
  EXPECT_EQ(frames_for(8), 2);
  EXPECT_EQ(segment_length(0, 3000), kSegmentBytes);
  EXPECT_EQ(segment_length(2048, 3000), 952u);
  EXPECT_EQ(segment_length(3072, 3000), 0u);
}

TEST(BootProtocol, RepliesRoundTripEveryOpcodeStatusAndPage) {
  for (int op = 1; op <= 6; ++op) {
    for (int st = 0; st < kBootStatusCount; ++st) {
      Reply r;
      r.op = static_cast<Opcode>(op);
      r.status = static_cast<BootStatus>(st);
      r.offset = 0x0ABCDE;
      Reply out;
      ASSERT_TRUE(decode_reply(encode_reply(r, 1), 1, &out));
      EXPECT_EQ(out.op, r.op);
      EXPECT_EQ(out.status, r.status);
      if (r.op == Opcode::kBegin || r.op == Opcode::kSegment) {
        EXPECT_EQ(out.offset, 0x0ABCDEu);
      }
      EXPECT_STRNE(boot_status_name(r.status), "unknown");
    }
  }
  Reply a;
  a.op = Opcode::kQuery;
  a.page = QueryPage::kApplication;
  a.version[0] = 1, a.version[1] = 2, a.version[2] = 3;
  a.flags = kHelloAppValid | kHelloInstallResumed;
  expect_bytes(encode_reply(a, 1), {1, 0, 1, 2, 3, 5, 0, 0});
  Reply c;
  c.op = Opcode::kQuery;
  c.page = QueryPage::kCalibration;
  c.calibration_crc = 0x11223344;
  expect_bytes(encode_reply(c, 1), {1, 0, 0x44, 0x33, 0x22, 0x11, 0, 1});
  Reply s;
  s.op = Opcode::kQuery;
  s.page = QueryPage::kStaging;
  s.offset = 0x000C00;
  s.target = ImageTarget::kApplication;
  expect_bytes(encode_reply(s, 1), {1, 0, 0x00, 0x0C, 0x00, 1, 0, 2});
  for (const Reply& r : {a, c, s}) {
    Reply out;
    ASSERT_TRUE(decode_reply(encode_reply(r, 1), 1, &out));
    EXPECT_EQ(out.page, r.page);
    EXPECT_EQ(0, std::memcmp(out.version, r.page == QueryPage::kApplication ? r.version : Reply{}.version, 3));
    EXPECT_EQ(out.calibration_crc, r.calibration_crc);
    EXPECT_EQ(out.offset, r.offset);
  }
  Reply out;
  EXPECT_FALSE(decode_reply(bytes_frame(kTypeReply, 1, {1, uint8_t(kBootStatusCount)}), 1, &out));
  EXPECT_FALSE(decode_reply(bytes_frame(kTypeReply, 1, {1, 0, 0, 0, 0, 0, 0, 3}), 1, &out));  // page 3
  EXPECT_STREQ(boot_status_name(static_cast<BootStatus>(200)), "unknown");
}

TEST(BootProtocol, HelloCarriesTheBoardAndWhyItWaits) {
  Hello h;
  h.flags = kHelloCalibrationValid;
  h.hardware_id = 0x4D530003;
  h.reason = WaitReason::kNoValidApplication;
  expect_bytes(encode_hello(h, 3), {1, 2, 0x03, 0x00, 0x53, 0x4D, 1, 0});
  Hello out;
  ASSERT_TRUE(decode_hello(encode_hello(h, 3), 3, &out));
  EXPECT_EQ(out.hardware_id, 0x4D530003u);
  EXPECT_EQ(out.reason, WaitReason::kNoValidApplication);
  EXPECT_FALSE(decode_hello(bytes_frame(kTypeHello, 3, {1, 0, 0, 0, 0, 0, 3}), 3, &out));
}

TEST(FirmwareImage, HeaderBytesAreTheDocumentedLayout) {
  image::Header h;
  h.hardware_id = 0x4D537701;
  h.target = 1;
  h.version[0] = 0, h.version[1] = 4, h.version[2] = 2;
  h.payload_bytes = 0x00012345;
  h.payload_crc32 = 0xCAFEF00D;
  for (size_t i = 0; i < image::kDigestBytes; ++i) h.payload_sha256[i] = static_cast<uint8_t>(0xA0 + i);
  for (size_t i = 0; i < image::kSignatureBytes; ++i) h.signature[i] = static_cast<uint8_t>(i + 1);
  uint8_t b[image::kHeaderBytes];
  std::memset(b, 0x5A, sizeof b);
  image::write_header(h, b);
  const uint8_t head[32] = {'M', 'S', 'I', 'M', 1, 0, 0x00, 0x02, 0x01, 0x77, 0x53, 0x4D, 1, 0, 0, 0,
                            0, 4, 2, 0, 0x45, 0x23, 0x01, 0x00, 0x0D, 0xF0, 0xFE, 0xCA, 0, 0, 0, 0};
  EXPECT_EQ(0, std::memcmp(b, head, 32));
  EXPECT_EQ(0, std::memcmp(b + 32, h.payload_sha256, 32));
  EXPECT_EQ(0, std::memcmp(b + 128, h.signature, 64));
  for (uint32_t i = 64; i < 128; ++i) EXPECT_EQ(b[i], 0) << i;
  for (uint32_t i = 192; i < image::kHeaderBytes; ++i) EXPECT_EQ(b[i], 0) << i;
  image::Header out;
  ASSERT_EQ(image::read_header(b, &out), image::HeaderCheck::kOk);
  EXPECT_EQ(out.hardware_id, h.hardware_id);
  EXPECT_EQ(out.payload_bytes, h.payload_bytes);
  EXPECT_EQ(out.payload_crc32, h.payload_crc32);
  EXPECT_EQ(0, std::memcmp(out.version, h.version, 3));
  EXPECT_EQ(0, std::memcmp(out.payload_sha256, h.payload_sha256, 32));
  EXPECT_EQ(0, std::memcmp(out.signature, h.signature, 64));
}

TEST(FirmwareImage, ReadHeaderRefusesEachBrokenField) {
  image::Header h;
  h.target = 2;
  uint8_t good[image::kHeaderBytes];
  image::write_header(h, good);
  image::Header out;
  ASSERT_EQ(image::read_header(good, &out), image::HeaderCheck::kOk);
  struct Case {
    int byte;
    uint8_t value;
    image::HeaderCheck want;
  } cases[] = {{0, 'X', image::HeaderCheck::kBadMagic},  {3, 0, image::HeaderCheck::kBadMagic},
               {4, 2, image::HeaderCheck::kBadVersion},  {6, 1, image::HeaderCheck::kBadSize},
               {7, 1, image::HeaderCheck::kBadSize},     {12, 0, image::HeaderCheck::kBadTarget},
               {12, 3, image::HeaderCheck::kBadTarget}};
  for (const Case& c : cases) {
    uint8_t b[image::kHeaderBytes];
    std::memcpy(b, good, sizeof b);
    b[c.byte] = c.value;
    EXPECT_EQ(image::read_header(b, &out), c.want) << "byte " << c.byte;
  }
}

TEST(FirmwareImage, VersionsCompareMajorMinorPatch) {
  const uint8_t a[3] = {0, 4, 0}, b[3] = {0, 4, 1}, c[3] = {1, 0, 0}, d[3] = {0, 10, 0};
  EXPECT_TRUE(image::version_less(a, b));
  EXPECT_FALSE(image::version_less(b, a));
  EXPECT_FALSE(image::version_less(a, a));
  EXPECT_TRUE(image::version_less(d, c));
  EXPECT_TRUE(image::version_less(a, d));
}

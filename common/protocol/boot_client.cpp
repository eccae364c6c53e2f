#include "common/protocol/boot_client.h"

#include "common/field/calibration_blob.h"

namespace magstride::boot {
namespace {

// Upper bound on frames looked at in one wait: a full 1 Mbit/s bus brings
// ~8,000 frames a second, so this outlasts any timeout used here while
// keeping every loop bounded.
constexpr uint32_t kMaxFramesPerWait = 1u << 22;
constexpr int kMaxDrainFrames = 4096;

StepResult result(StepStatus s, Opcode op, const char* detail) {
  StepResult r;
  r.status = s;
  r.op = op;
  r.detail = detail;
  return r;
}

bool is_segment_boundary(uint32_t offset, uint32_t image_bytes) {
  return offset <= image_bytes && (offset % kSegmentBytes == 0 || offset == image_bytes);
}

// An application frame of this node (types 1..10): the application runs.
bool is_application_frame(const CanFrame& f, int node) {
  if (f.flags != 0) return false;
  const int type = can::type_of(f.id);
  return can::node_of(f.id) == node && type >= 1 && type <= can::kMsgTypeCount;
}

}  // namespace

const char* step_status_name(StepStatus s) {
  switch (s) {
    case StepStatus::kOk: return "ok";
    case StepStatus::kNoAnswer: return "no_answer";
    case StepStatus::kTimeout: return "timeout";
    case StepStatus::kBootError: return "boot_error";
    case StepStatus::kBadReply: return "bad_reply";
    case StepStatus::kLinkError: return "link_error";
  }
  return "unknown";
}

uint32_t image_tag(const uint8_t* header) {
  return static_cast<uint32_t>(header[32]) | (static_cast<uint32_t>(header[33]) << 8) |
         (static_cast<uint32_t>(header[34]) << 16);
}

ImageTarget image_target(const uint8_t* header) {
  if (header[12] == static_cast<uint8_t>(ImageTarget::kApplication)) return ImageTarget::kApplication;
  if (header[12] == static_cast<uint8_t>(ImageTarget::kCalibration)) return ImageTarget::kCalibration;
  return ImageTarget::kNone;
}

bool BootClient::send(const CanFrame& f) {
  if (!link_.send(f)) return false;
  ++frames_sent_;
  return true;
}

void BootClient::drain() {
  CanFrame f;
  for (int i = 0; i < kMaxDrainFrames && link_.receive(&f, 0); ++i) {
  }
}

bool BootClient::wait_reply(Opcode op, QueryPage page, uint32_t timeout_ms, Reply* out) {
  const uint32_t start = link_.now_ms();
  for (uint32_t i = 0; i < kMaxFramesPerWait; ++i) {
    const uint32_t waited = link_.now_ms() - start;
    if (waited >= timeout_ms) return false;
    CanFrame f;
    if (!link_.receive(&f, timeout_ms - waited)) continue;  // the clock decides
    Reply r;
    if (!decode_reply(f, node_, &r) || r.op != op) continue;
    if (op == Opcode::kQuery && r.page != page) continue;
    *out = r;
    return true;
  }
  return false;
}

StepResult BootClient::request(const Request& r, uint32_t timeout_ms, int attempts, Reply* out) {
  for (int a = 0; a < attempts; ++a) {
    drain();
    if (!send(encode_request(r, node_))) return result(StepStatus::kLinkError, r.op, "the link refused a frame");
    if (wait_reply(r.op, r.page, timeout_ms, out)) {
      if (out->status != BootStatus::kOk) {
        StepResult e = result(StepStatus::kBootError, r.op, "the boot refused the request");
        e.boot = out->status;
        return e;
      }
      return result(StepStatus::kOk, r.op, "");
    }
  }
  return result(StepStatus::kTimeout, r.op, "no reply from the boot");
}

StepResult BootClient::wait_for_hello(uint32_t timeout_ms, Hello* out) {
  const uint32_t start = link_.now_ms();
  uint32_t last_query = 0;
  bool queried = false, answered = false;
  app_frames_seen_ = 0;
  Request q;
  q.op = Opcode::kQuery;
  q.page = QueryPage::kApplication;
  for (uint32_t i = 0; i < kMaxFramesPerWait; ++i) {
    const uint32_t now = link_.now_ms();
    if (now - start >= timeout_ms) break;
    if (!queried || now - last_query >= kHelloPeriodMs) {
      if (!send(encode_request(q, node_)))
        return result(StepStatus::kLinkError, Opcode::kQuery, "the link refused a frame");
      queried = true;
      last_query = now;
    }
    const uint32_t until_query = kHelloPeriodMs - (now - last_query);
    const uint32_t left = timeout_ms - (now - start);
    CanFrame f;
    if (!link_.receive(&f, until_query < left ? until_query : left)) continue;
    Hello h;
    Reply r;
    if (decode_hello(f, node_, &h)) {
      *out = h;
      return result(StepStatus::kOk, Opcode::kQuery, "");
    }
    if (decode_reply(f, node_, &r) && r.op == Opcode::kQuery) answered = true;
    if (is_application_frame(f, node_)) ++app_frames_seen_;
  }
  if (answered) return result(StepStatus::kBadReply, Opcode::kQuery, "the boot answers queries but sends no hello");
  return result(StepStatus::kNoAnswer, Opcode::kQuery,
                app_frames_seen_ > 0 ? "no hello: this node's application is running" : "no hello from this node");
}

StepResult BootClient::query(QueryPage page, Reply* out) {
  Request q;
  q.op = Opcode::kQuery;
  q.page = page;
  return request(q, reply_timeout_ms_, kRequestAttempts, out);
}

StepResult BootClient::begin(ImageTarget target, uint32_t image_bytes, uint32_t tag, uint32_t* resume_offset) {
  Request b;
  b.op = Opcode::kBegin;
  b.target = target;
  b.image_bytes = image_bytes;
  b.image_tag = tag & 0xFFFFFFu;
  Reply r;
  StepResult s = request(b, begin_timeout_ms_, kRequestAttempts, &r);
  if (!s.ok()) return s;
  if (!is_segment_boundary(r.offset, image_bytes))
    return result(StepStatus::kBadReply, Opcode::kBegin, "resume offset outside the image or not a segment start");
  *resume_offset = r.offset;
  s.offset = r.offset;
  return s;
}

StepResult BootClient::send_segment(const uint8_t* image, uint32_t image_bytes, uint32_t offset, Reply* out) {
  const uint32_t n = segment_length(offset, image_bytes);
  Request s;
  s.op = Opcode::kSegment;
  s.offset = offset;
  s.crc32 = crc32_ieee(image + offset, n);
  drain();
  ++segments_sent_;
  if (!send(encode_request(s, node_))) return result(StepStatus::kLinkError, Opcode::kSegment, "the link refused a frame");
  const int frames = frames_for(n);
  for (int i = 0; i < frames; ++i) {
    const uint32_t at = static_cast<uint32_t>(i) * kDataBytesPerFrame;
    const uint32_t len = n - at < static_cast<uint32_t>(kDataBytesPerFrame) ? n - at : kDataBytesPerFrame;
    if (!send(encode_data(static_cast<uint8_t>(i), image + offset + at, len, node_)))
      return result(StepStatus::kLinkError, Opcode::kSegment, "the link refused a frame");
  }
  // A late reply to an earlier attempt (kOk, next_offset = this offset) is
  // not this segment's answer: skip it and keep waiting.
  const uint32_t start = link_.now_ms();
  for (int i = 0; i < kMaxDrainFrames; ++i) {
    const uint32_t waited = link_.now_ms() - start;
    if (waited >= reply_timeout_ms_ || !wait_reply(Opcode::kSegment, QueryPage::kApplication,
                                                   reply_timeout_ms_ - waited, out))
      break;
    const bool stale = out->status == BootStatus::kOk && out->offset != offset + n;
    if (!stale) return result(StepStatus::kOk, Opcode::kSegment, "");
  }
  return result(StepStatus::kTimeout, Opcode::kSegment, "no reply to a segment");
}

StepResult BootClient::send_image(const uint8_t* image, uint32_t image_bytes, uint32_t from_offset,
                                  ProgressFn progress, void* context) {
  if (!is_segment_boundary(from_offset, image_bytes))
    return result(StepStatus::kBadReply, Opcode::kSegment, "start offset outside the image or not a segment start");
  uint32_t offset = from_offset, high = from_offset, retries = 0;
  int in_a_row = 0;
  if (progress) progress(context, offset, image_bytes);
  const uint32_t max_sends = (image_bytes / kSegmentBytes + 1) * (kSegmentRetries + 1);
  for (uint32_t k = 0; k < max_sends && offset < image_bytes; ++k) {
    Reply r;
    StepResult s = send_segment(image, image_bytes, offset, &r);
    if (s.status == StepStatus::kLinkError) {
      s.offset = offset;
      s.retries = retries;
      return s;
    }
    const uint32_t end = offset + segment_length(offset, image_bytes);
    bool retry = false;
    if (s.status == StepStatus::kTimeout || r.status == BootStatus::kCrcMismatch ||
        r.status == BootStatus::kMissingData) {
      retry = true;
    } else if (r.status == BootStatus::kOk && r.offset == end) {
      offset = end;
    } else if (r.status == BootStatus::kBadRequest && r.offset > offset && is_segment_boundary(r.offset, image_bytes)) {
      offset = r.offset;  // the boot is ahead (this segment's first reply was lost): follow it
    } else {
      StepResult e = result(r.status == BootStatus::kOk ? StepStatus::kBadReply : StepStatus::kBootError,
                            Opcode::kSegment,
                            r.status == BootStatus::kOk ? "segment reply with a wrong next offset"
                                                        : "the boot refused a segment");
      e.boot = r.status;
      e.offset = offset;
      e.retries = retries;
      return e;
    }
    if (retry) {
      if (in_a_row == kSegmentRetries) {
        const bool timeout = s.status == StepStatus::kTimeout;
        StepResult e = result(timeout ? StepStatus::kTimeout : StepStatus::kBootError, Opcode::kSegment,
                              timeout ? "the boot stopped answering (a segment sent 1 + 3 times)"
                                      : "a segment refused on every retry (sent 1 + 3 times)");
        if (!timeout) e.boot = r.status;
        e.offset = offset;
        e.retries = retries;
        return e;
      }
      ++in_a_row;
      ++retries;
    }
    if (offset > high) {
      high = offset;
      in_a_row = 0;
      if (progress) progress(context, offset, image_bytes);
    }
  }
  StepResult done = result(offset >= image_bytes ? StepStatus::kOk : StepStatus::kTimeout, Opcode::kSegment,
                           offset >= image_bytes ? "" : "the transfer made no progress");
  done.offset = offset;
  done.retries = retries;
  return done;
}

StepResult BootClient::verify() {
  Request v;
  v.op = Opcode::kVerify;
  Reply r;
  return request(v, verify_timeout_ms_, kRequestAttempts, &r);
}

StepResult BootClient::install() {
  Request i;
  i.op = Opcode::kInstall;
  Reply r;
  return request(i, install_timeout_ms_, 2, &r);
}

StepResult BootClient::start() {
  Request s;
  s.op = Opcode::kStart;
  Reply r;
  return request(s, reply_timeout_ms_, kRequestAttempts, &r);
}

StepResult BootClient::flash_image(const uint8_t* image, uint32_t image_bytes, ProgressFn progress, void* context,
                                   uint32_t* resumed_from) {
  if (image_bytes < 512u || image_bytes > kMaxImageBytes)
    return result(StepStatus::kBadReply, Opcode::kBegin, "the image is shorter than its header or too large");
  uint32_t resume = 0;
  StepResult s = begin(image_target(image), image_bytes, image_tag(image), &resume);
  if (resumed_from) *resumed_from = resume;
  if (!s.ok()) return s;
  s = send_image(image, image_bytes, resume, progress, context);
  if (!s.ok()) return s;
  const uint32_t retries = s.retries;
  s = verify();
  if (s.ok()) s = install();
  s.retries = retries;
  s.offset = image_bytes;
  return s;
}

}  // namespace magstride::boot

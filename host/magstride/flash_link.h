// The BootLink of `magstride flash`: a CAN_RAW socket on one interface whose
// kernel filter passes one node's standard frames (its bootloader's replies
// and hellos, and its application's frames, Identity among them).
#pragma once

#include <cstdint>
#include <string>

#include "common/protocol/boot_client.h"

namespace magstride::flash {

class SocketCanLink : public boot::BootLink {
 public:
  SocketCanLink() = default;
  ~SocketCanLink();
  SocketCanLink(const SocketCanLink&) = delete;
  SocketCanLink& operator=(const SocketCanLink&) = delete;

  bool open(const std::string& iface, int node, std::string* error);
  // A full transmit queue (ENOBUFS) is waited out for up to kSendWaitMs.
  bool send(const CanFrame& f) override;
  bool receive(CanFrame* out, uint32_t timeout_ms) override;
  uint32_t now_ms() override;
  const std::string& error() const { return error_; }  // the last send/receive failure

  static constexpr int kSendWaitMs = 1000;

 private:
  int fd_ = -1;
  std::string iface_, error_;
};

}  // namespace magstride::flash

#include "host/magstride/flash_link.h"

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace magstride::flash {

SocketCanLink::~SocketCanLink() {
  if (fd_ >= 0) ::close(fd_);
}

bool SocketCanLink::open(const std::string& iface, int node, std::string* error) {
  iface_ = iface;
  if (iface.empty() || iface.size() >= IFNAMSIZ || iface == "any") {
    *error = "--iface '" + iface + "': one CAN interface name (1 to 15 characters) is needed";
    return false;
  }
  const unsigned ifindex = if_nametoindex(iface.c_str());
  if (ifindex == 0) {
    *error = "--iface " + iface + ": no such network interface (" + std::strerror(errno) +
             "); `ip -details link show type can` (or vcan) lists them";
    return false;
  }
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0) {
    *error = std::string("socket(PF_CAN, CAN_RAW): ") + std::strerror(errno) + " (no SocketCAN? modprobe can-raw)";
    return false;
  }
  // The node's standard data frames only (EFF and RTR in the mask, as
  // host/can/socketcan.cpp explains).
  can_filter f{static_cast<canid_t>(node) & can::kNodeMask, can::kNodeMask | CAN_EFF_FLAG | CAN_RTR_FLAG};
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(ifindex);
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, &f, sizeof f) != 0 ||
      ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    *error = "--iface " + iface + ": " + std::strerror(errno);
    return false;
  }
  return true;
}

bool SocketCanLink::send(const CanFrame& f) {
  can_frame cf{};
  cf.can_id = f.id & CAN_SFF_MASK;
  cf.can_dlc = f.len > 8 ? 8 : f.len;
  std::memcpy(cf.data, f.data, 8);
  const uint32_t start = now_ms();
  for (;;) {
    const ssize_t n = ::write(fd_, &cf, sizeof cf);
    if (n == static_cast<ssize_t>(sizeof cf)) return true;
    if (n < 0 && errno == EINTR) continue;
    // The interface's queue is full: the bus is slower than we write. Wait
    // for room (poll's POLLOUT is not reliable for CAN_RAW: sleep briefly).
    if (n < 0 && (errno == ENOBUFS || errno == EAGAIN) && now_ms() - start < static_cast<uint32_t>(kSendWaitMs)) {
      timespec ts{0, 200000};
      nanosleep(&ts, nullptr);
      continue;
    }
    error_ = iface_ + ": sending a frame: " + (n < 0 ? std::strerror(errno) : "short write");
    return false;
  }
}

bool SocketCanLink::receive(CanFrame* out, uint32_t timeout_ms) {
  const uint32_t start = now_ms();
  for (;;) {
    const uint32_t waited = now_ms() - start;
    pollfd p{fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, waited >= timeout_ms ? 0 : static_cast<int>(timeout_ms - waited));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) {
      if (r < 0) error_ = iface_ + ": " + std::strerror(errno);
      return false;
    }
    can_frame cf;
    const ssize_t n = ::read(fd_, &cf, sizeof cf);
    if (n != static_cast<ssize_t>(sizeof cf)) {
      if (n < 0 && errno == EINTR) continue;
      error_ = iface_ + ": reading: " + (n < 0 ? std::strerror(errno) : "short frame");
      return false;
    }
    CanFrame f;
    f.flags = static_cast<uint8_t>(((cf.can_id & CAN_EFF_FLAG) ? CanFrame::kExtended : 0) |
                                   ((cf.can_id & CAN_RTR_FLAG) ? CanFrame::kRemote : 0) |
                                   ((cf.can_id & CAN_ERR_FLAG) ? CanFrame::kError : 0));
    f.id = cf.can_id & ((cf.can_id & CAN_EFF_FLAG) ? CAN_EFF_MASK : CAN_SFF_MASK);
    f.len = cf.can_dlc;
    std::memcpy(f.data, cf.data, 8);
    *out = f;
    return true;
  }
}

uint32_t SocketCanLink::now_ms() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<uint32_t>(static_cast<uint64_t>(ts.tv_sec) * 1000u + static_cast<uint64_t>(ts.tv_nsec) / 1000000u);
}

}  // namespace magstride::flash

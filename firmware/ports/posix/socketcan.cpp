#include "firmware/ports/posix/socketcan.h"

#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>
#include <linux/can/raw.h>

#include <cerrno>
#include <cstring>

namespace magstride::posix {

int open_socketcan(const std::string& iface, const struct can_filter* filters, int n, std::string* error) {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    *error = std::string("socket(PF_CAN, CAN_RAW): ") + std::strerror(errno);
    return -1;
  }
  auto fail = [&](const std::string& what) {
    *error = what + ": " + std::strerror(errno);
    ::close(fd);
    return -1;
  };
  if (n > 0 && ::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters, sizeof(struct can_filter) * n) != 0)
    return fail("setsockopt(CAN_RAW_FILTER)");
  struct ifreq ifr;
  std::memset(&ifr, 0, sizeof ifr);
  std::strncpy(ifr.ifr_name, iface.c_str(), IFNAMSIZ - 1);
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) < 0) return fail("no CAN interface '" + iface + "'");
  struct sockaddr_can addr;
  std::memset(&addr, 0, sizeof addr);
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (::bind(fd, reinterpret_cast<struct sockaddr*>(&addr), sizeof addr) < 0) return fail("bind(" + iface + ")");
  return fd;
}

}  // namespace magstride::posix

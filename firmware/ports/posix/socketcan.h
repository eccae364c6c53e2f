// A raw SocketCAN socket bound to one interface: the posix ports' CAN (the
// application sends on it, the bootloader also receives its node's
// requests through kernel filters).
#pragma once

#include <string>

#include <linux/can.h>

namespace magstride::posix {

// -1 and *error ("bind(vcan0): No such device") when it fails. filters may be
// null (n 0: every frame).
int open_socketcan(const std::string& iface, const struct can_filter* filters, int n, std::string* error);

}  // namespace magstride::posix

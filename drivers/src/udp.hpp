// Small helpers of the UDP side of the board protocol, shared by the driver and the emulated
// board (private to ups_drivers).
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>

#include <chrono>
#include <string>

namespace ups::rt::udp {

/// An IPv4 address and port; s_addr 0 when `host` is not a dotted IPv4 address.
inline sockaddr_in address_of(const std::string& host, int port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1) a.sin_addr.s_addr = 0;
  return a;
}

inline std::string to_string(const sockaddr_in& a) {
  char buf[INET_ADDRSTRLEN] = "?";
  inet_ntop(AF_INET, &a.sin_addr, buf, sizeof buf);
  return std::string(buf) + ":" + std::to_string(ntohs(a.sin_port));
}

inline bool same_peer(const sockaddr_in& a, const sockaddr_in& b) {
  return a.sin_addr.s_addr == b.sin_addr.s_addr && a.sin_port == b.sin_port;
}

/// Wall-clock seconds (steady, monotonic; no allocation, no system call on Linux).
inline double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

inline std::string at_tick(long tick) { return tick < 0 ? "at the start" : "at tick " + std::to_string(tick); }

}  // namespace ups::rt::udp

// The servo-board protocol's wire format (docs/driver-protocol.md, version 4): explicit
// little-endian fields whatever the host, the CRC-32C that ends every datagram, and the
// quantisation of positions and forces into the protocol's counts. The layouts are stated in
// ups/drivers.hpp, above the declarations. Nothing here allocates except the vector forms
// of encode().
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include "ups/drivers.hpp"

namespace ups::rt {

std::int32_t to_counts(const kin::ActuatorSpec& a, double q) {
  const double c = std::round(q * counts_per_internal(a));
  // Set points are within travel (the planner checks); clamp all the same rather than wrap.
  if (!(c == c)) return 0;
  return static_cast<std::int32_t>(std::clamp(c, -2147483647.0, 2147483647.0));
}

std::int32_t to_counts(const kin::CarriageSpec& spec, double c) {
  const double x = std::round(c * spec.counts_per_unit);
  if (!std::isfinite(x)) return 0;
  return static_cast<std::int32_t>(std::clamp(x, -2147483647.0, 2147483647.0));
}

CarriageDrive carriage_drive(const kin::CarriageSpec& spec) {
  CarriageDrive d;
  d.mass = spec.mass / kin::kGravityInches;   // lbf·s²/in
  d.weight = spec.mass;                       // lbf
  d.force_limit = 2 * (d.weight + d.mass * std::max(spec.amax, spec.dmax));
  d.coulomb = 0.005 * d.weight;
  return d;
}

std::int16_t to_dac(double f, double limit) {
  if (!(limit > 0) || !std::isfinite(f)) return 0;
  return static_cast<std::int16_t>(std::lround(std::clamp(f / limit, -1.0, 1.0) * 32767.0));
}

namespace wire {

namespace {

// CRC-32C, reflected, one table of 256 entries computed at compile time (the
// Castagnoli polynomial 0x1EDC6F41, reversed: 0x82F63B78).
constexpr std::array<std::uint32_t, 256> make_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? (c >> 1) ^ 0x82F63B78u : c >> 1;
    t[i] = c;
  }
  return t;
}
constexpr std::array<std::uint32_t, 256> kTable = make_table();

class Writer {
 public:
  Writer(unsigned char* p, std::size_t cap) : p_(p), cap_(cap) {}
  template <class T>
  void put(T v) {
    using U = std::make_unsigned_t<T>;
    const U u = static_cast<U>(v);
    if (at_ + sizeof(T) > cap_) {
      ok_ = false;
      return;
    }
    for (std::size_t k = 0; k < sizeof(T); ++k) p_[at_ + k] = static_cast<unsigned char>(u >> (8 * k) & 0xffu);
    at_ += sizeof(T);
  }
  /// Appends the CRC-32C of everything written; the datagram's length (0: it did not fit).
  std::size_t finish() {
    if (!ok_) return 0;
    put(crc32c(p_, at_));
    return ok_ ? at_ : 0;
  }

 private:
  unsigned char* p_;
  std::size_t cap_, at_ = 0;
  bool ok_ = true;
};

class Reader {
 public:
  Reader(const unsigned char* p, std::size_t n) : p_(p), n_(n) {}
  template <class T>
  bool get(T& v) {
    if (at_ + sizeof(T) > n_) return false;
    using U = std::make_unsigned_t<T>;
    U u = 0;
    for (std::size_t k = 0; k < sizeof(T); ++k) u = static_cast<U>(u | static_cast<U>(U{p_[at_ + k]} << (8 * k)));
    v = static_cast<T>(u);
    at_ += sizeof(T);
    return true;
  }
  std::size_t left() const { return n_ - at_; }

 private:
  const unsigned char* p_;
  std::size_t n_, at_ = 0;
};

std::uint32_t le32(const unsigned char* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 | std::uint32_t{p[3]} << 24;
}
std::uint16_t le16(const unsigned char* p) { return static_cast<std::uint16_t>(p[0] | p[1] << 8); }

/// The magic, the version and the integrity of any version's datagram: Ok means "intact,
/// of this version, go on parsing". Version 2 had no CRC: a datagram of its exact layout
/// (its axis count at `v2_n_at`, `v2_header` + `v2_per_axis`·n bytes) is recognised as such.
Decoded decode_head(const unsigned char* p, std::size_t n, std::uint32_t magic, std::uint32_t v1_magic,
                    std::uint16_t& version, std::size_t v2_n_at, std::size_t v2_header, std::size_t v2_per_axis) {
  if (n < 6) return n >= 4 && le32(p) == v1_magic ? Decoded::Version1 : Decoded::NotOurs;
  const std::uint32_t m = le32(p);
  if (m == v1_magic) return Decoded::Version1;
  if (m != magic) return Decoded::NotOurs;
  version = le16(p + 4);
  const bool intact = n >= 6 + kCrcBytes && crc32c(p, n - kCrcBytes) == le32(p + n - kCrcBytes);
  if (intact) return version == kVersion ? Decoded::Ok : Decoded::OtherVersion;
  if (version == 2 && n >= v2_n_at + 2 && n == v2_header + v2_per_axis * le16(p + v2_n_at)) return Decoded::OtherVersion;
  return Decoded::Corrupt;
}

}  // namespace

std::string_view reason_name(Reason r) {
  switch (r) {
    case Reason::None: return "none";
    case Reason::Travel: return "a target beyond its travel";
    case Reason::Step: return "a step beyond its speed limit";
    case Reason::Velocity: return "a velocity beyond its speed limit";
    case Reason::Acceleration: return "a change of step beyond its acceleration limit";
    case Reason::Feedforward: return "a feedforward beyond its dynamics";
    case Reason::Pacing: return "set points faster than the board's trajectory period";
    case Reason::Period: return "another trajectory period";
    case Reason::Busy: return "the board still bringing the axes to rest";
    case Reason::CarriageWithArm: return "the carriage moving while an arm axis moves";
  }
  return "an unknown reason";
}

std::uint32_t crc32c_bytewise(const unsigned char* p, std::size_t n) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) c = kTable[(c ^ p[i]) & 0xffu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
namespace {
// SSE 4.2's CRC32 instruction computes exactly this CRC (the Castagnoli polynomial,
// reflected), eight bytes at a time.
__attribute__((target("sse4.2"))) std::uint32_t crc32c_sse42(const unsigned char* p, std::size_t n) {
  std::uint64_t c = 0xFFFFFFFFu;
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, p + i, 8);   // little-endian, as the CRC's bit order wants
    c = __builtin_ia32_crc32di(c, w);
  }
  auto c32 = static_cast<std::uint32_t>(c);
  for (; i < n; ++i) c32 = __builtin_ia32_crc32qi(c32, p[i]);
  return c32 ^ 0xFFFFFFFFu;
}
const bool kHaveSse42 = __builtin_cpu_supports("sse4.2");
}  // namespace
#endif

std::uint32_t crc32c(const unsigned char* p, std::size_t n) {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  if (kHaveSse42) return crc32c_sse42(p, n);
#endif
  return crc32c_bytewise(p, n);
}

std::size_t encode(const Request& r, unsigned char* out, std::size_t capacity) {
  const std::size_t n = r.target.size(), m = r.carriage ? 1 : 0;
  if (n > kMaxAxes || capacity < request_size(n, m)) return 0;
  Writer w(out, capacity);
  w.put(kRequestMagic);
  w.put(r.version);
  w.put(r.flags);
  w.put(r.nonce);
  w.put(r.seq);
  w.put(r.outputs);
  w.put(r.tick);
  w.put(r.period_us);
  w.put(static_cast<std::uint16_t>(n));
  w.put(static_cast<std::uint16_t>(m));   // version 3's reserved field
  for (std::size_t i = 0; i < n; ++i) {
    w.put(r.target[i]);
    w.put(i < r.velocity.size() ? r.velocity[i] : std::int32_t{0});
    w.put(i < r.feedforward.size() ? r.feedforward[i] : std::int16_t{0});
  }
  if (m) {   // the carriage's block: the same as an axis's
    w.put(r.carriage_target);
    w.put(r.carriage_velocity);
    w.put(r.carriage_feedforward);
  }
  return w.finish();
}

std::size_t encode(const Answer& a, unsigned char* out, std::size_t capacity) {
  const std::size_t n = a.measured.size(), m = a.carriage ? 1 : 0;
  if (n > kMaxAxes || capacity < answer_size(n, m)) return 0;
  Writer w(out, capacity);
  w.put(kAnswerMagic);
  w.put(a.version);
  w.put(a.status);
  w.put(a.nonce);
  w.put(a.seq);
  w.put(a.inputs);
  w.put(a.outputs);
  w.put(static_cast<std::uint16_t>(n));
  w.put(a.axis);
  w.put(static_cast<std::uint16_t>(a.reason));
  w.put(static_cast<std::uint16_t>(m));   // version 3's reserved field
  w.put(a.period_us);
  for (std::int32_t x : a.measured) w.put(x);
  if (m) w.put(a.carriage_measured);
  return w.finish();
}

std::vector<unsigned char> encode(const Request& r) {
  std::vector<unsigned char> b(request_size(r.target.size(), r.carriage ? 1 : 0));
  b.resize(encode(r, b.data(), b.size()));
  return b;
}

std::vector<unsigned char> encode(const Answer& a) {
  std::vector<unsigned char> b(answer_size(a.measured.size(), a.carriage ? 1 : 0));
  b.resize(encode(a, b.data(), b.size()));
  return b;
}

Decoded decode(const unsigned char* p, std::size_t n, Request& r) {
  // Version 2's request: 36 + 6n bytes, n at offset 32.
  const Decoded head = decode_head(p, n, kRequestMagic, kV1RequestMagic, r.version, 32, 36, 6);
  if (head != Decoded::Ok) return head;
  Reader in(p, n - kCrcBytes);
  std::uint32_t magic = 0;
  std::uint16_t axes = 0, carriages = 0;
  if (!in.get(magic) || !in.get(r.version) || !in.get(r.flags) || !in.get(r.nonce) || !in.get(r.seq) ||
      !in.get(r.outputs) || !in.get(r.tick) || !in.get(r.period_us) || !in.get(axes) || !in.get(carriages))
    return Decoded::Malformed;
  if (axes > kMaxAxes || carriages > kMaxCarriages || in.left() != 10u * (axes + carriages)) return Decoded::Malformed;
  r.target.resize(axes);
  r.velocity.resize(axes);
  r.feedforward.resize(axes);
  for (std::size_t i = 0; i < axes; ++i) {
    in.get(r.target[i]);
    in.get(r.velocity[i]);
    in.get(r.feedforward[i]);
  }
  r.carriage = carriages == 1;
  r.carriage_target = r.carriage_velocity = 0;
  r.carriage_feedforward = 0;
  if (r.carriage) {
    in.get(r.carriage_target);
    in.get(r.carriage_velocity);
    in.get(r.carriage_feedforward);
  }
  return Decoded::Ok;
}

Decoded decode(const unsigned char* p, std::size_t n, Answer& a) {
  // Version 2's answer: 32 + 4n bytes, n at offset 28.
  const Decoded head = decode_head(p, n, kAnswerMagic, kV1AnswerMagic, a.version, 28, 32, 4);
  if (head != Decoded::Ok) return head;
  Reader in(p, n - kCrcBytes);
  std::uint32_t magic = 0;
  std::uint16_t axes = 0, reason = 0, carriages = 0;
  if (!in.get(magic) || !in.get(a.version) || !in.get(a.status) || !in.get(a.nonce) || !in.get(a.seq) ||
      !in.get(a.inputs) || !in.get(a.outputs) || !in.get(axes) || !in.get(a.axis) || !in.get(reason) ||
      !in.get(carriages) || !in.get(a.period_us))
    return Decoded::Malformed;
  if (axes > kMaxAxes || carriages > kMaxCarriages || in.left() != 4u * (axes + carriages)) return Decoded::Malformed;
  a.reason = static_cast<Reason>(reason);
  a.measured.resize(axes);
  for (auto& x : a.measured) in.get(x);
  a.carriage = carriages == 1;
  a.carriage_measured = 0;
  if (a.carriage) in.get(a.carriage_measured);
  return Decoded::Ok;
}

}  // namespace wire
}  // namespace ups::rt

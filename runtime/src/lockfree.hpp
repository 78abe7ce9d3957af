// The two lock-free pieces between the planning task and the motion core (runtime-private):
//
//   SpscQueue<T>   a fixed-capacity single-producer/single-consumer ring (Lamport's queue with
//                  acquire/release indices): the storage is allocated once, by the constructor,
//                  on the thread that builds the controller; push and pop never allocate, never
//                  block and never free. LinuxCNC's motion queue is the same idea: a
//                  preallocated ring the real-time side reads without waiting.
//   Seqlock<T>     one writer publishes a trivially copyable snapshot that any number of readers
//                  copy without a lock (Lamport's "concurrent reading and writing"; the data is
//                  held in relaxed atomic words so the protocol has no data race in the C++
//                  memory model — H. Boehm, "Can seqlocks get along with programming language
//                  memory models?", 2012). The writer never waits; a reader retries while a
//                  write is in progress (one write per trajectory tick: a retry is rare).
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <thread>
#include <type_traits>
#include <vector>

namespace ups::rt::detail {

template <class T>
class SpscQueue {
  static_assert(std::is_nothrow_move_assignable_v<T> || std::is_trivially_copyable_v<T>);

 public:
  explicit SpscQueue(std::size_t capacity) : slots_(capacity + 1) {}
  SpscQueue(const SpscQueue&) = delete;
  SpscQueue& operator=(const SpscQueue&) = delete;

  std::size_t capacity() const { return slots_.size() - 1; }
  /// Producer only. False when full (nothing is written).
  bool push(const T& v) noexcept {
    const std::size_t t = tail_.load(std::memory_order_relaxed);
    const std::size_t next = t + 1 == slots_.size() ? 0 : t + 1;
    if (next == head_.load(std::memory_order_acquire)) return false;
    slots_[t] = v;
    tail_.store(next, std::memory_order_release);
    return true;
  }
  /// Producer only, in two steps: the free slot (null when full), then commit() publishes
  /// what was written into it.
  T* prepare() noexcept {
    const std::size_t t = tail_.load(std::memory_order_relaxed);
    const std::size_t next = t + 1 == slots_.size() ? 0 : t + 1;
    if (next == head_.load(std::memory_order_acquire)) return nullptr;
    return &slots_[t];
  }
  void commit() noexcept {
    const std::size_t t = tail_.load(std::memory_order_relaxed);
    tail_.store(t + 1 == slots_.size() ? 0 : t + 1, std::memory_order_release);
  }
  /// Consumer only. False when empty.
  bool pop(T& out) noexcept {
    const std::size_t h = head_.load(std::memory_order_relaxed);
    if (h == tail_.load(std::memory_order_acquire)) return false;
    out = slots_[h];
    head_.store(h + 1 == slots_.size() ? 0 : h + 1, std::memory_order_release);
    return true;
  }
  /// Consumer only: the next element without taking it (null when empty).
  const T* peek() const noexcept {
    const std::size_t h = head_.load(std::memory_order_relaxed);
    if (h == tail_.load(std::memory_order_acquire)) return nullptr;
    return &slots_[h];
  }
  /// Either side: how many are queued (a snapshot).
  std::size_t size() const noexcept {
    const std::size_t h = head_.load(std::memory_order_acquire), t = tail_.load(std::memory_order_acquire);
    return t >= h ? t - h : t + slots_.size() - h;
  }

 private:
  std::vector<T> slots_;
  alignas(64) std::atomic<std::size_t> head_{0};   // next to pop (consumer)
  alignas(64) std::atomic<std::size_t> tail_{0};   // next to fill (producer)
};

template <class T>
class Seqlock {
  static_assert(std::is_trivially_copyable_v<T>);
  static constexpr std::size_t kWords = (sizeof(T) + 7) / 8;

 public:
  Seqlock() {
    T zero{};
    write(zero);
  }
  /// The one writer.
  void write(const T& v) noexcept {
    std::uint64_t buf[kWords] = {};
    std::memcpy(buf, &v, sizeof(T));
    const std::uint32_t s = seq_.load(std::memory_order_relaxed);
    seq_.store(s + 1, std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);
    for (std::size_t i = 0; i < kWords; ++i) words_[i].store(buf[i], std::memory_order_relaxed);
    seq_.store(s + 2, std::memory_order_release);
  }
  /// Any thread, any time.
  T read() const noexcept {
    std::uint64_t buf[kWords];
    for (int tries = 1;; ++tries) {
      if (tries % 64 == 0) std::this_thread::yield();   // the writer was preempted mid-write
      const std::uint32_t s0 = seq_.load(std::memory_order_acquire);
      if (s0 & 1u) continue;
      for (std::size_t i = 0; i < kWords; ++i) buf[i] = words_[i].load(std::memory_order_relaxed);
      std::atomic_thread_fence(std::memory_order_acquire);
      if (seq_.load(std::memory_order_relaxed) == s0) break;
    }
    T v;
    std::memcpy(&v, buf, sizeof(T));
    return v;
  }

 private:
  std::atomic<std::uint32_t> seq_{0};
  std::atomic<std::uint64_t> words_[kWords];
};

}  // namespace ups::rt::detail

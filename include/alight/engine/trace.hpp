// Tracing for latency profiling, written as Chrome trace-event JSON (Perfetto and
// chrome://tracing open it).
//
// Each thread that traces owns a bounded SPSC ring of fixed-size events; a writer thread
// drains the rings and streams JSON to the file, so memory stays bounded however long the
// run. A full ring drops the event and counts it: tracing never blocks a stage.
// When tracing is off, every trace point is one test of a thread-local pointer.
//
// Stages may add their own events:
//   ALIGHT_TRACE_INSTANT("bad_frame");
//   ALIGHT_TRACE_COUNTER("points", n);
#pragma once

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "alight/engine/spsc_queue.hpp"
#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::engine {

struct TraceEvent {
  TimeNs ts_ns;
  const char* name;  // must outlive the trace (literals, node names, edge labels)
  std::int64_t arg;
  char phase;  // B E i C s t f
};

struct ThreadTrace {
  explicit ThreadTrace(std::size_t capacity) : ring(capacity) {}
  SpscQueue<TraceEvent> ring;
  std::uint32_t tid = 0;
  std::string name;
  std::atomic<std::uint64_t> dropped{0};
};

// The calling thread's ring, or null when this thread does not trace.
extern thread_local ThreadTrace* t_thread_trace;

TimeNs trace_now_ns();

inline void trace_emit(char phase, const char* name, std::int64_t arg) {
  ThreadTrace* t = t_thread_trace;
  if (__builtin_expect(t == nullptr, 1)) return;
  if (!t->ring.try_push(TraceEvent{trace_now_ns(), name, arg, phase}))
    t->dropped.fetch_add(1, std::memory_order_relaxed);
}
inline void trace_counter(const char* name, std::int64_t value) {
  trace_emit('C', name, value);
}

class Trace {
 public:
  static constexpr std::size_t kRingEvents = 1 << 15;

  Trace() = default;
  ~Trace() { close(); }
  Trace(const Trace&) = delete;
  Trace& operator=(const Trace&) = delete;

  // Opens the file and starts the writer thread.
  Status open(const std::string& path);
  // Call on each thread that should trace, before its work starts (allocates).
  void attach_this_thread(const std::string& name);
  static void detach_this_thread() { t_thread_trace = nullptr; }
  // Drains every ring, closes the JSON and the file, stops the writer. Idempotent.
  void close();

  std::uint64_t events_written() const { return written_.load(); }
  std::uint64_t events_dropped() const;
  const std::string& path() const { return path_; }

 private:
  void writer_loop();
  void drain();
  void write_event(const ThreadTrace& t, const TraceEvent& e);

  std::string path_;
  std::FILE* file_ = nullptr;
  bool first_ = true;
  TimeNs origin_ns_ = 0;
  std::mutex threads_mutex_;  // guards threads_ (attach and the writer; never a stage's hot path)
  std::vector<std::unique_ptr<ThreadTrace>> threads_;
  std::thread writer_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> written_{0};
};

}  // namespace alight::engine

#define ALIGHT_TRACE_INSTANT(name) ::alight::engine::trace_emit('i', name, 0)
#define ALIGHT_TRACE_COUNTER(name, value) ::alight::engine::trace_counter(name, value)

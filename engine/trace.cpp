#include "alight/engine/trace.hpp"

#include <chrono>

#include "alight/engine/clock.hpp"

namespace alight::engine {

thread_local ThreadTrace* t_thread_trace = nullptr;

TimeNs trace_now_ns() {
  return monotonic_now_ns();
}

Status Trace::open(const std::string& path) {
  close();
  file_ = std::fopen(path.c_str(), "w");
  if (!file_)
    return Status::make(StatusCode::kNotFound, "%s: cannot open the trace file for writing",
                        path.c_str());
  path_ = path;
  first_ = true;
  origin_ns_ = monotonic_now_ns();
  std::fputs("{\"displayTimeUnit\":\"ms\",\"traceEvents\":[\n", file_);
  stop_.store(false);
  writer_ = std::thread([this] { writer_loop(); });
  return Status::ok();
}

void Trace::attach_this_thread(const std::string& name) {
  auto t = std::make_unique<ThreadTrace>(kRingEvents);
  t->name = name;
  {
    std::lock_guard<std::mutex> lock(threads_mutex_);
    t->tid = static_cast<std::uint32_t>(threads_.size() + 1);
    t_thread_trace = t.get();
    threads_.push_back(std::move(t));
  }
}

std::uint64_t Trace::events_dropped() const {
  std::uint64_t n = 0;
  for (const auto& t : threads_) n += t->dropped.load();
  return n;
}

void Trace::writer_loop() {
  while (!stop_.load(std::memory_order_acquire)) {
    drain();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

void Trace::drain() {
  std::lock_guard<std::mutex> lock(threads_mutex_);
  for (auto& t : threads_)
    while (TraceEvent* e = t->ring.front()) {
      write_event(*t, *e);
      t->ring.pop();
    }
}

void Trace::write_event(const ThreadTrace& t, const TraceEvent& e) {
  const double ts_us = static_cast<double>(e.ts_ns - origin_ns_) / 1000.0;
  std::fputs(first_ ? "" : ",\n", file_);
  first_ = false;
  switch (e.phase) {
    case 'B':
      std::fprintf(
          file_,
          "{\"name\":\"%s\",\"cat\":\"stage\",\"ph\":\"B\",\"ts\":%.3f,\"pid\":1,\"tid\":%u,"
          "\"args\":{\"seq\":%lld}}",
          e.name, ts_us, t.tid, static_cast<long long>(e.arg));
      break;
    case 'E':
      std::fprintf(file_, "{\"ph\":\"E\",\"ts\":%.3f,\"pid\":1,\"tid\":%u}", ts_us, t.tid);
      break;
    case 'i':
      std::fprintf(file_,
                   "{\"name\":\"%s\",\"ph\":\"i\",\"s\":\"t\",\"ts\":%.3f,\"pid\":1,\"tid\":%u,"
                   "\"args\":{\"value\":%lld}}",
                   e.name, ts_us, t.tid, static_cast<long long>(e.arg));
      break;
    case 'C':
      std::fprintf(file_,
                   "{\"name\":\"%s\",\"ph\":\"C\",\"ts\":%.3f,\"pid\":1,\"tid\":%u,"
                   "\"args\":{\"depth\":%lld}}",
                   e.name, ts_us, t.tid, static_cast<long long>(e.arg));
      break;
    case 's':
    case 't':
    case 'f':
      // One flow per frame: its id is the frame's seq; steps bind to the enclosing slice.
      std::fprintf(file_,
                   "{\"name\":\"frame\",\"cat\":\"frame\",\"ph\":\"%c\",\"id\":%lld,\"ts\":%.3f,"
                   "\"pid\":1,\"tid\":%u%s}",
                   e.phase, static_cast<long long>(e.arg), ts_us, t.tid,
                   e.phase == 's' ? "" : ",\"bp\":\"e\"");
      break;
    default:
      break;
  }
  written_.fetch_add(1, std::memory_order_relaxed);
}

void Trace::close() {
  if (!file_) return;
  stop_.store(true, std::memory_order_release);
  if (writer_.joinable()) writer_.join();
  drain();
  {
    std::lock_guard<std::mutex> lock(threads_mutex_);
    for (const auto& t : threads_) {
      std::fputs(first_ ? "" : ",\n", file_);
      first_ = false;
      std::fprintf(file_,
                   "{\"name\":\"thread_name\",\"ph\":\"M\",\"pid\":1,\"tid\":%u,"
                   "\"args\":{\"name\":\"%s\"}}",
                   t->tid, t->name.c_str());
    }
  }
  std::fputs("\n]}\n", file_);
  std::fclose(file_);
  file_ = nullptr;
}

}  // namespace alight::engine

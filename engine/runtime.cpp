// The scheduler: thread groups, readiness, back-pressure, deadlines and the watchdog.
#include "alight/engine/runtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <exception>
#include <mutex>

#include "alight/engine/alloc_counter.hpp"

namespace alight::engine {

namespace {
// A degraded stage returns to full work after this many calls within its deadline.
constexpr int kDegradeRecoveryCalls = 8;
}  // namespace

bool lock_process_memory(std::string* why) {
#ifdef MCL_ONFAULT
  if (mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) == 0) return true;
  if (why) *why = std::string("mlockall: ") + std::strerror(errno);
#else
  // Locking without MCL_ONFAULT would commit the real-time heap's whole reservation.
  if (why) *why = "mlockall: MCL_ONFAULT is not available on this system";
#endif
  return false;
}

Runtime::~Runtime() {
  request_stop();
  for (auto& ts : thread_states_) ts->group.wake->notify();
  for (auto& t : threads_)
    if (t.joinable()) t.join();
  watchdog_stop_.store(true);
  if (watchdog_.joinable()) watchdog_.join();
}

void Runtime::warn(const std::string& w) {
  std::lock_guard<std::mutex> lock(warn_mutex_);  // setup and watchdog threads only
  warnings_.push_back(w);
  if (!options_.quiet) std::fprintf(stderr, "alight: warning: %s\n", w.c_str());
}

Status Runtime::run(const RunOptions& options, const std::atomic<bool>* external_stop) {
  if (started_) return Status(StatusCode::kFailedPrecondition, "a Runtime runs a graph once");
  started_ = true;
  options_ = options;
  alloc_use_rt_heap(options_.rt_heap);
  const bool replay = options_.deterministic || graph_.clock() == ClockKind::kReplay;
  if (replay)
    clock_ = std::make_unique<ReplayClock>();
  else
    clock_ = std::make_unique<RealtimeClock>();

  // Thread layout: the graph's groups, or everything on one thread.
  if (options_.single_thread) {
    ThreadGroup one;
    one.name = "all";
    one.nodes = graph_.topo_order();
    for (const auto& g : graph_.threads()) {
      one.idle_spin_us = std::max(one.idle_spin_us, g.idle_spin_us);
      one.idle_spin_predicted = one.idle_spin_predicted || g.idle_spin_predicted;
    }
    auto ts = std::make_unique<ThreadState>();
    ts->group = std::move(one);
    thread_states_.push_back(std::move(ts));
  } else {
    for (const auto& g : graph_.threads()) {
      auto ts = std::make_unique<ThreadState>();
      ts->group.name = g.name;
      ts->group.core = g.core;
      ts->group.priority = g.priority;
      ts->group.idle_spin_us = g.idle_spin_us;
      ts->group.idle_spin_predicted = g.idle_spin_predicted;
      ts->group.nodes = g.nodes;
      thread_states_.push_back(std::move(ts));
    }
  }
  std::vector<int> node_group(graph_.nodes().size(), 0);
  for (std::size_t gi = 0; gi < thread_states_.size(); ++gi)
    for (int n : thread_states_[gi]->group.nodes) node_group[n] = static_cast<int>(gi);
  for (std::size_t i = 0; i < graph_.nodes().size(); ++i) {
    Node& n = *graph_.nodes()[i];
    Notifier* own = thread_states_[node_group[i]]->group.wake.get();
    for (auto* in : n.stage->inputs())
      if (in->connected()) in->edge()->consumer_wake = own;
    for (auto* out : n.stage->outputs())
      for (Edge* e : out->edges()) e->producer_wake = own;
  }

  if (std::string why; options_.lock_memory && !lock_process_memory(&why))
    warn("memory not locked: " + why + "; memory may page. Run with CAP_IPC_LOCK to lock it.");

  if (!options_.trace_path.empty()) {
    trace_ = std::make_unique<Trace>();
    ALIGHT_RETURN_IF_ERROR(trace_->open(options_.trace_path));
  }

  // start(): the only place stages allocate. Then the pools, sized from the edges.
  for (int i : graph_.topo_order()) {
    Node& n = *graph_.nodes()[i];
    StartContext sc;
    sc.node_name_ = &n.name;
    sc.deterministic_ = options_.deterministic;
    sc.board_ = &board_;
    Status s = n.stage->start(sc);
    if (!s.is_ok()) {
      for (int j : graph_.topo_order()) {
        if (j == i) break;
        graph_.nodes()[j]->stage->stop();
      }
      if (trace_) trace_->close();
      return Status::make(s.code(), "node '%s' failed to start: %s", n.name.c_str(), s.message());
    }
  }
  for (std::size_t gi = 0; gi < thread_states_.size(); ++gi) {
    for (int i : thread_states_[gi]->group.nodes) {
      Node& n = *graph_.nodes()[i];
      for (auto* out : n.stage->outputs()) {
        std::uint32_t slots = 2;  // being filled + just published
        for (Edge* e : out->edges()) slots += static_cast<std::uint32_t>(e->capacity) + 2;
        out->allocate_pool(slots + 4);
        out->bind_runtime(&thread_states_[gi]->ctx.header(), options_.deterministic, trace_.get());
      }
    }
  }

  stuck_per_node_ = std::vector<std::atomic<std::uint64_t>>(graph_.nodes().size());
  const TimeNs t_start = monotonic_now_ns();
  threads_running_.store(static_cast<int>(thread_states_.size()));
  for (std::size_t gi = 0; gi < thread_states_.size(); ++gi)
    threads_.emplace_back([this, gi] { thread_main(static_cast<int>(gi)); });
  watchdog_ = std::thread([this] { watchdog_main(); });

  bool by_signal = false;
  while (threads_running_.load(std::memory_order_acquire) > 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    const bool timed_out =
        options_.duration_s > 0 &&
        monotonic_now_ns() - t_start > static_cast<TimeNs>(options_.duration_s * 1e9);
    const bool signalled = external_stop && external_stop->load(std::memory_order_acquire);
    if ((timed_out || signalled) && !stop_requested_.load()) {
      by_signal = signalled;
      request_stop();
      for (auto& ts : thread_states_) ts->group.wake->notify();
    }
  }
  for (auto& t : threads_) t.join();
  threads_.clear();
  watchdog_stop_.store(true);
  watchdog_.join();
  const TimeNs wall = monotonic_now_ns() - t_start;

  for (int i : graph_.topo_order()) graph_.nodes()[i]->stage->stop();
  if (trace_) trace_->close();
  build_summary(wall);
  summary_.stopped_by_signal = by_signal;
  return Status::ok();
}

void Runtime::thread_main(int gi) {
  ThreadState& ts = *thread_states_[gi];
  const ThreadGroup& g = ts.group;
  pthread_setname_np(pthread_self(), g.name.substr(0, 15).c_str());
  if (g.core >= 0) {
    const unsigned cpus = std::thread::hardware_concurrency();
    if (static_cast<unsigned>(g.core) < cpus) {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(g.core, &set);
      if (pthread_setaffinity_np(pthread_self(), sizeof(set), &set) != 0)
        warn("thread '" + g.name + "': could not pin to core " + std::to_string(g.core));
    } else {
      warn("thread '" + g.name + "': core " + std::to_string(g.core) + " does not exist (" +
           std::to_string(cpus) + " CPUs); not pinned");
    }
  }
  if (g.priority > 0) {
    sched_param sp{};
    sp.sched_priority = g.priority;
    if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) != 0 &&
        !warned_privilege_.exchange(true))
      warn("SCHED_FIFO needs CAP_SYS_NICE (or root); threads run with normal scheduling");
  }
  if (trace_) trace_->attach_this_thread(g.name);
  ts.ctx.clock_ = clock_.get();
  // The graph's per-thread knob, or the run-wide option when that asks for more.
  const auto spin_ns = static_cast<TimeNs>(std::max(g.idle_spin_us, options_.idle_spin_us) * 1e3);
  const bool predict = g.idle_spin_predicted && spin_ns > 0;
  ArrivalPredictor arrivals;
  bool was_idle = false;
  bool seen_spinning = false;  // the last wait() ended in its spin

  for (;;) {
    const std::uint32_t epoch = g.wake->epoch();
    bool progress = false;
    bool all_done = true;
    TimeNs next_wake = 0;
    for (int i : g.nodes) {
      Node& n = *graph_.nodes()[i];
      if (n.finished.load(std::memory_order_acquire)) continue;
      all_done = false;
      progress |= step(n, ts, &next_wake);
    }
    if (all_done) break;
    if (progress) {
      // The context holds the header of the last frame this thread handled.
      if (predict && was_idle)
        arrivals.on_arrival(monotonic_now_ns(), ts.ctx.header().origin_mono_ns, seen_spinning);
      was_idle = false;
      continue;
    }
    was_idle = true;
    if (!predict) {
      g.wake->wait(epoch, next_wake, spin_ns, &ts.stalls);
      continue;
    }
    // Sleep through the gap (a source's own tick may end it sooner), spin around the
    // expected arrival.
    const ArrivalPredictor::Plan plan = arrivals.plan(monotonic_now_ns(), spin_ns);
    TimeNs deadline = next_wake;
    if (plan.sleep_until > 0 && (deadline == 0 || plan.sleep_until < deadline))
      deadline = plan.sleep_until;
    if (plan.sleep_until > 0)
      seen_spinning = g.wake->wait(epoch, deadline, 0);
    else
      seen_spinning = g.wake->wait(epoch, next_wake, plan.spin_ns, &ts.stalls);
  }
  Trace::detach_this_thread();
  threads_running_.fetch_sub(1, std::memory_order_acq_rel);
}

bool Runtime::step(Node& n, ThreadState& ts, TimeNs* next_wake) {
  if (n.source) return step_source(n, ts, next_wake);
  bool finished = false;
  if (!gather_inputs(n, &finished)) {
    if (finished)
      finish(n);
    else if (options_.deterministic)
      advance_passed(n);
    return finished;
  }
  for (auto* out : n.stage->outputs())
    if (out->blocked(options_.deterministic)) return false;  // back-pressure: keep the inputs

  // The frame's identity comes from the first required input.
  MsgHeader header;
  for (auto* in : n.stage->inputs())
    if (in->has_staged() && in->required()) {
      header = in->staged_header();
      break;
    }
  if (n.skip_pending) {
    n.skip_pending = false;
    ++n.stats.skipped;
    for (auto* in : n.stage->inputs())
      if (in->has_staged()) in->drop_staged();
    n.progress_seq.store(static_cast<std::int64_t>(header.seq), std::memory_order_release);
    return true;
  }
  call(n, ts, header);
  return true;
}

bool Runtime::step_source(Node& n, ThreadState& ts, TimeNs* next_wake) {
  if (stop_requested_.load(std::memory_order_acquire) ||
      (options_.max_frames > 0 && n.emitted >= options_.max_frames)) {
    finish(n);
    return true;
  }
  for (auto* out : n.stage->outputs())
    if (out->blocked(options_.deterministic)) return false;
  if (!options_.deterministic && n.rate_hz > 0) {
    const TimeNs period = static_cast<TimeNs>(1e9 / n.rate_hz);
    const TimeNs now = monotonic_now_ns();
    if (n.next_tick_ns == 0) n.next_tick_ns = now;
    if (now < n.next_tick_ns) {
      if (*next_wake == 0 || n.next_tick_ns < *next_wake) *next_wake = n.next_tick_ns;
      return false;
    }
    // Ticks that passed while we were busy are counted, not bunched up.
    const TimeNs late = now - n.next_tick_ns;
    const TimeNs missed = late / period;
    n.stats.missed_ticks += static_cast<std::uint64_t>(missed);
    n.next_tick_ns += (missed + 1) * period;
  }
  // Feedback inputs (every input a source has): replay waits for the frame they carry.
  for (auto* in : n.stage->inputs())
    if (in->connected() && !take_delayed(*in, n.emitted)) return false;
  MsgHeader header;
  header.seq = static_cast<std::uint64_t>(n.emitted);
  header.stamp_ns = clock_->now_ns();
  header.origin_mono_ns = monotonic_now_ns();
  call(n, ts, header);
  return true;
}

bool Runtime::gather_inputs(Node& n, bool* finished) {
  const auto& inputs = n.stage->inputs();
  // Required inputs: every one must hold a message of the same frame. Older frames that
  // cannot be matched any more are dropped and counted.
  for (int round = 0; round < 64; ++round) {
    std::uint64_t newest = 0;
    bool first = true;
    for (auto* in : inputs) {
      if (!in->required()) continue;
      if (!in->fill_staged()) {
        // Producer done and nothing left: this node can never run again.
        Edge* e = in->edge();
        if (e->producer_finished->load(std::memory_order_acquire) && !in->fill_staged())
          *finished = true;
        return false;
      }
      const std::uint64_t s = in->staged_header().seq;
      newest = first ? s : std::max(newest, s);
      first = false;
    }
    bool aligned = true;
    for (auto* in : inputs) {
      if (!in->required() || in->staged_header().seq == newest) continue;
      aligned = false;
      in->drop_staged();
      in->edge()->dropped_unmatched.fetch_add(1, std::memory_order_relaxed);
    }
    if (!aligned) continue;

    // Optional inputs.
    for (auto* in : inputs) {
      if (in->required() || !in->connected()) continue;
      Edge* e = in->edge();
      if (e->delay > 0) {
        if (!take_delayed(*in, static_cast<std::int64_t>(newest))) return false;
        continue;
      }
      if (options_.deterministic) {
        // Wait until the producer has handled this frame, then take its message for exactly
        // this frame if it made one: the outcome never depends on thread timing.
        const bool done = e->producer_finished->load(std::memory_order_acquire);
        const std::int64_t progress = e->producer_progress->load(std::memory_order_acquire);
        if (!done && progress < static_cast<std::int64_t>(newest)) {
          if (!in->fill_staged() || in->staged_header().seq < newest) return false;
        }
        while (in->fill_staged() && in->staged_header().seq < newest) in->drop_staged();
      } else {
        // Live: the newest message available.
        while (in->fill_staged()) {
          if (e->ring->size_approx() == 0) break;
          in->drop_staged();
          e->dropped_unmatched.fetch_add(1, std::memory_order_relaxed);
        }
      }
    }
    return true;
  }
  return false;
}

bool Runtime::take_delayed(InputBase& in, std::int64_t frame) {
  Edge* e = in.edge();
  if (!options_.deterministic) {
    // Live: the newest message there is, as a vehicle flies its latest setpoint.
    while (in.fill_staged()) {
      if (e->ring->size_approx() == 0) break;
      in.drop_staged();
      e->dropped_unmatched.fetch_add(1, std::memory_order_relaxed);
    }
    return true;
  }
  const std::int64_t target = frame - e->delay;
  if (target < 0) return true;  // the first `delay` frames: no message
  if (!e->producer_finished->load(std::memory_order_acquire) &&
      e->producer_progress->load(std::memory_order_acquire) < target)
    return false;
  // The newest message of a frame <= target; later ones wait for their frame.
  while (in.fill_staged() && static_cast<std::int64_t>(in.staged_header().seq) <= target) {
    const std::int64_t next = in.next_seq();
    if (next < 0 || next > target) break;
    in.drop_staged();  // superseded before anyone could see it
    e->dropped_unmatched.fetch_add(1, std::memory_order_relaxed);
  }
  return true;
}

void Runtime::advance_passed(Node& n) {
  // A required input can still deliver frames from `low` on: its staged message's, or the
  // one after what its producer has passed (read before the ring, so that a message the
  // producer sent for a frame it passed is already there). A frame below the largest `low`
  // can never be handled here.
  std::int64_t passed = -1;
  for (auto* in : n.stage->inputs()) {
    if (!in->required()) continue;
    std::int64_t low;
    if (in->has_staged()) {
      low = static_cast<std::int64_t>(in->staged_header().seq);
    } else {
      Edge* e = in->edge();
      low = e->producer_progress->load(std::memory_order_acquire) + 1;
      if (in->fill_staged()) low = static_cast<std::int64_t>(in->staged_header().seq);
    }
    passed = std::max(passed, low - 1);
  }
  if (passed <= n.progress_seq.load(std::memory_order_relaxed)) return;
  n.progress_seq.store(passed, std::memory_order_release);
  for (auto* out : n.stage->outputs())
    for (Edge* e : out->edges()) e->consumer_wake->notify();
}

void Runtime::call(Node& n, ThreadState& ts, const MsgHeader& header) {
  Context& ctx = ts.ctx;
  ctx.header_ = header;
  ctx.degraded_ = n.degraded;
  ctx.node_name_ = &n.name;
  const bool source = n.source;
  const bool sink = n.is_sink();
  for (auto* in : n.stage->inputs()) {
    if (!in->has_staged()) continue;
    // Replay: optional inputs whose message is for a later frame keep it for that frame.
    const auto seq = static_cast<std::int64_t>(in->staged_header().seq);
    const std::int64_t frame = static_cast<std::int64_t>(header.seq) - in->edge()->delay;
    if (in->required() || !options_.deterministic || seq == frame ||
        (in->edge()->delay > 0 && seq <= frame))
      in->begin_call();
  }
  if (trace_) {
    trace_emit('B', n.name.c_str(), static_cast<std::int64_t>(header.seq));
    trace_emit(source ? 's' : (sink ? 'f' : 't'), "frame", static_cast<std::int64_t>(header.seq));
  }
  const TimeNs t0 = monotonic_now_ns();
  n.call_id.fetch_add(1, std::memory_order_relaxed);
  n.busy_since_ns.store(t0, std::memory_order_release);
  const std::uint64_t allocs_before = alloc_thread_in_process();
  const std::uint64_t reuses_before = alloc_thread_reused_in_process();
  alloc_mark_process(true);
  Status s;
  try {
    s = n.stage->process(ctx);
  } catch (const std::exception& e) {
    s = Status(StatusCode::kInternal, std::string("process() threw: ") + e.what());
  } catch (...) {
    s = Status(StatusCode::kInternal, "process() threw");
  }
  alloc_mark_process(false);
  const TimeNs t1 = monotonic_now_ns();
  if (warmed_.load(std::memory_order_relaxed)) {
    n.stats.allocs_after_warmup += alloc_thread_in_process() - allocs_before;
    n.stats.rt_heap_reuses_after_warmup += alloc_thread_reused_in_process() - reuses_before;
  }
  n.busy_since_ns.store(0, std::memory_order_release);
  if (trace_) trace_emit('E', n.name.c_str(), 0);
  for (auto* in : n.stage->inputs()) in->end_call();

  const TimeNs dt = t1 - t0;
  ++n.stats.calls;
  n.stats.latency.record(dt);
  if (n.degraded) ++n.stats.degraded_calls;
  if (s.code() == StatusCode::kEndOfStream) {
    finish(n);
    return;
  }
  if (!s.is_ok()) {
    if (n.stats.failures++ == 0) n.stats.first_error = s;
  }
  if (source) {
    ++n.emitted;
    frames_.fetch_add(1, std::memory_order_relaxed);
    clock_->observe_source_stamp(ctx.header_.stamp_ns);
  }
  if (n.deadline_ns > 0 && dt > n.deadline_ns) {
    ++n.stats.deadline_misses;
    if (trace_) trace_emit('i', "deadline_miss", dt);
    // Deterministic replay counts misses but does not act on them: what a policy does
    // depends on timing, and the outputs must not.
    if (n.on_miss == OnMiss::kSkipNext && !options_.deterministic) n.skip_pending = true;
    if (n.on_miss == OnMiss::kDegrade && !options_.deterministic) {
      n.degraded = true;
      n.on_time_streak = 0;
    }
  } else if (n.degraded && ++n.on_time_streak >= kDegradeRecoveryCalls) {
    n.degraded = false;
  }
  if (sink) {
    n.stats.end_to_end.record(t1 - header.origin_mono_ns);
    if (static_cast<std::int64_t>(header.seq) >= options_.warmup_frames &&
        !warmed_.exchange(true)) {
      alloc_mark_total_.store(alloc_total());
      alloc_mark_in_process_.store(alloc_in_process());
      alloc_mark_reused_.store(alloc_reused_in_process());
    }
  }
  n.progress_seq.store(static_cast<std::int64_t>(header.seq), std::memory_order_release);
  // Consumers of an optional input may be waiting for this node's progress.
  if (options_.deterministic)
    for (auto* out : n.stage->outputs())
      for (Edge* e : out->edges()) e->consumer_wake->notify();
}

void Runtime::finish(Node& n) {
  n.finished.store(true, std::memory_order_release);
  for (auto* out : n.stage->outputs())
    for (Edge* e : out->edges())
      if (e->consumer_wake) e->consumer_wake->notify();
}

void Runtime::watchdog_main() {
  TimeNs min_deadline = 0;
  for (auto& n : graph_.nodes())
    if (n->deadline_ns > 0 && (min_deadline == 0 || n->deadline_ns < min_deadline))
      min_deadline = n->deadline_ns;
  const TimeNs period = std::clamp<TimeNs>(min_deadline / 2, kNsPerMs, 50 * kNsPerMs);
  while (!watchdog_stop_.load(std::memory_order_acquire)) {
    std::this_thread::sleep_for(std::chrono::nanoseconds(period));
    const TimeNs now = monotonic_now_ns();
    for (std::size_t i = 0; i < graph_.nodes().size(); ++i) {
      Node& n = *graph_.nodes()[i];
      if (n.deadline_ns <= 0) continue;
      const TimeNs since = n.busy_since_ns.load(std::memory_order_acquire);
      const std::uint64_t id = n.call_id.load(std::memory_order_relaxed);
      if (since == 0 || id == n.watchdog_reported_call) continue;
      if (static_cast<double>(now - since) > options_.watchdog_factor * n.deadline_ns) {
        n.watchdog_reported_call = id;
        stuck_per_node_[i].fetch_add(1);
        char buf[200];
        std::snprintf(buf, sizeof(buf),
                      "watchdog: node '%s' stuck in process() for %.1f ms (deadline %.1f ms)",
                      n.name.c_str(), (now - since) / 1e6, n.deadline_ns / 1e6);
        warn(buf);
      }
    }
  }
}

void Runtime::build_summary(TimeNs wall_ns) {
  RunSummary& r = summary_;
  r.graph = graph_.name();
  r.deterministic = options_.deterministic;
  r.wall_s = wall_ns / 1e9;
  r.frames = frames_.load();
  LatencyHistogram e2e;
  std::uint64_t digest = 0;
  for (std::size_t i = 0; i < graph_.nodes().size(); ++i) {
    Node& n = *graph_.nodes()[i];
    NodeSummary ns;
    ns.name = n.name;
    ns.type = n.type;
    ns.thread = options_.single_thread ? "all" : n.thread;
    ns.calls = n.stats.calls;
    ns.failures = n.stats.failures;
    ns.deadline_misses = n.stats.deadline_misses;
    ns.skipped = n.stats.skipped;
    ns.missed_ticks = n.stats.missed_ticks;
    ns.degraded_calls = n.stats.degraded_calls;
    ns.allocs_after_warmup = n.stats.allocs_after_warmup;
    ns.rt_heap_reuses_after_warmup = n.stats.rt_heap_reuses_after_warmup;
    ns.stuck_reports = stuck_per_node_[i].load();
    ns.p50_ms = n.stats.latency.percentile(0.50) / 1e6;
    ns.p90_ms = n.stats.latency.percentile(0.90) / 1e6;
    ns.p99_ms = n.stats.latency.percentile(0.99) / 1e6;
    ns.max_ms = n.stats.latency.max_ns() / 1e6;
    ns.mean_ms = n.stats.latency.mean_ns() / 1e6;
    ns.deadline_ms = n.deadline_ns / 1e6;
    if (n.stats.failures) ns.first_error = n.stats.first_error.message();
    for (auto* out : n.stage->outputs()) {
      ns.pool_exhausted += out->pool_exhausted();
      digest = combine_digest(digest, out->digest());
      ns.digest = combine_digest(ns.digest, out->digest());
    }
    if (n.is_sink()) e2e.merge(n.stats.end_to_end);
    r.nodes.push_back(ns);
  }
  for (auto& e : graph_.edges()) {
    EdgeSummary es;
    es.label = e->label;
    es.policy = options_.deterministic ? "block" : to_string(e->policy);
    if (e->delay > 0) es.policy += ", delay " + std::to_string(e->delay);
    es.capacity = e->capacity;
    es.pushed = e->pushed.load();
    es.dropped_overflow = e->dropped_overflow.load();
    es.dropped_unmatched = e->dropped_unmatched.load();
    es.max_depth = e->max_depth.load();
    r.edges.push_back(es);
  }
  for (const auto& ts : thread_states_) {
    ThreadSummary t;
    t.name = ts->group.name;
    t.core = ts->group.core;
    t.spin_s = ts->stalls.spun_ns / 1e9;
    t.spin_stalls = ts->stalls.count;
    t.longest_stall_ms = ts->stalls.longest_ns / 1e6;
    t.stall_excess_ms = ts->stalls.excess_ns / 1e6;
    t.spin_timeouts = ts->stalls.timeouts;
    r.threads.push_back(t);
  }
  r.e2e_count = e2e.count();
  r.e2e_p50_ms = e2e.percentile(0.5) / 1e6;
  r.e2e_p90_ms = e2e.percentile(0.9) / 1e6;
  r.e2e_p99_ms = e2e.percentile(0.99) / 1e6;
  r.e2e_max_ms = e2e.max_ns() / 1e6;
  r.alloc_counted = alloc_counter_available();
  r.warmed_up = warmed_.load();
  if (r.alloc_counted && r.warmed_up) {
    r.allocs_after_warmup = alloc_total() - alloc_mark_total_.load();
    r.allocs_in_process_after_warmup = alloc_in_process() - alloc_mark_in_process_.load();
    r.rt_heap_reuses_after_warmup = alloc_reused_in_process() - alloc_mark_reused_.load();
  }
  r.rt_heap_on = alloc_rt_heap_on();
  r.rt_heap_bytes = alloc_rt_heap_bytes();
  r.digest = options_.deterministic ? digest : 0;
  if (trace_) {
    r.trace_events = trace_->events_written();
    r.trace_dropped = trace_->events_dropped();
    r.trace_path = trace_->path();
  }
  r.warnings = warnings_;
}

}  // namespace alight::engine

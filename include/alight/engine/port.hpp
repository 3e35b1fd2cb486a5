// Typed ports, declared once as stage members:
//
//   Input<Frame> frame_in{this, "frame"};
//   Output<Labels> labels_out{this, "labels"};
//
// Wiring (and the type check between the two ends) happens when the graph is built; process()
// only calls get()/acquire()/publish(), which never look anything up by name.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <typeindex>
#include <vector>

#include "alight/engine/digest.hpp"
#include "alight/engine/edge_ring.hpp"
#include "alight/engine/message.hpp"
#include "alight/engine/notifier.hpp"
#include "alight/engine/trace.hpp"

namespace alight::engine {

class Stage;

enum class Overflow { kDropOldest, kDropNewest, kBlock };
enum class PortRequirement { kRequired, kOptional };

// One edge of the graph: a ring plus its accounting. Owned by the Graph.
struct Edge {
  std::string label;  // "from.port->to.port", also the trace counter name
  Overflow policy = Overflow::kDropOldest;
  std::size_t capacity = 4;
  int delay = 0;  // feedback edge: frames of delay (graph.hpp)
  std::unique_ptr<EdgeRing> ring;
  Notifier* consumer_wake = nullptr;  // thread of the consuming stage
  Notifier* producer_wake = nullptr;  // thread of the producing stage (for back-pressure)
  void (*unref)(void*) = nullptr;     // releases one reference of a slot in the ring
  const std::atomic<bool>* producer_finished = nullptr;
  const std::atomic<std::int64_t>* producer_progress = nullptr;  // seq the producer last handled
  std::atomic<std::uint64_t> pushed{0};
  std::atomic<std::uint64_t> dropped_overflow{0};
  std::atomic<std::uint64_t> dropped_unmatched{0};
  std::atomic<std::uint64_t> max_depth{0};
  int trace_counter_id = -1;

  ~Edge() {
    if (ring && unref)
      while (void* p = ring->try_pop()) unref(p);
  }
};

class PortBase {
 public:
  PortBase(const char* name, std::type_index type, const char* type_name)
      : name_(name), type_(type), type_name_(type_name) {}
  virtual ~PortBase() = default;
  const std::string& name() const { return name_; }
  std::type_index type() const { return type_; }
  const char* type_name() const { return type_name_; }

 private:
  std::string name_;
  std::type_index type_;
  const char* type_name_;
};

// Engine-facing side of an input. Stages use Input<T>.
class InputBase : public PortBase {
 public:
  InputBase(Stage* owner, const char* name, std::type_index type, const char* type_name,
            PortRequirement req);
  bool required() const { return required_; }
  bool connected() const { return edge_ != nullptr; }
  // The message refers to state its producer keeps in place (e.g. the grid's map), so the
  // two stages must share a thread; Graph::build checks it.
  void set_needs_producer_thread() { needs_producer_thread_ = true; }
  bool needs_producer_thread() const { return needs_producer_thread_; }
  Edge* edge() const { return edge_; }
  void bind(Edge* e) { edge_ = e; }

  // Consumer thread only.
  bool fill_staged() {
    if (has_staged_) return true;
    void* p = edge_ ? edge_->ring->try_pop() : nullptr;
    if (!p) return false;
    adopt_staged(p);
    has_staged_ = true;
    if (edge_->producer_wake) edge_->producer_wake->notify();
    return true;
  }
  bool has_staged() const { return has_staged_; }
  // The frame of the message queued behind the staged one, or -1 when there is none
  // (deterministic replay only, where nothing evicts: a delayed input looks for the newest
  // message of a frame it may see).
  std::int64_t next_seq() const {
    const void* p = edge_ ? edge_->ring->peek() : nullptr;
    return p ? static_cast<std::int64_t>(header_of(p).seq) : -1;
  }
  virtual const MsgHeader& staged_header() const = 0;
  virtual void drop_staged() = 0;  // discard the staged message
  virtual void begin_call() = 0;   // the staged message (if any) becomes the current one
  virtual void end_call() = 0;     // releases the current message

 protected:
  virtual void adopt_staged(void* slot) = 0;
  virtual const MsgHeader& header_of(const void* slot) const = 0;
  bool has_staged_ = false;
  Edge* edge_ = nullptr;
  bool required_ = true;
  bool needs_producer_thread_ = false;
};

// "T = X" out of a function signature: a readable type name for error messages.
inline std::string type_from_signature(std::string_view f) {
  const auto b = f.find("T = ");
  if (b == std::string_view::npos) return std::string(f);
  const auto e = f.find_first_of(";]", b);
  return std::string(f.substr(b + 4, e - b - 4));
}

// A readable name of T ("alight::Frame"), computed once per type.
template <class T>
const char* type_name_of() {
  static const std::string name = type_from_signature(__PRETTY_FUNCTION__);
  return name.c_str();
}

template <class T>
class Input final : public InputBase {
 public:
  Input(Stage* owner, const char* name, PortRequirement req = PortRequirement::kRequired)
      : InputBase(owner, name, typeid(T), type_name_of<T>(), req) {}

  // Valid during process(): whether this call received a message on this port (always true
  // for required inputs).
  bool has() const { return static_cast<bool>(current_); }
  const T& get() const { return *current_; }
  const Msg<T>& msg() const { return current_; }
  const MsgHeader& header() const { return current_.header(); }

  const MsgHeader& staged_header() const override { return staged_.header(); }
  void drop_staged() override {
    staged_.reset();
    has_staged_ = false;
  }
  void begin_call() override {
    if (has_staged_) {
      current_ = std::move(staged_);
      has_staged_ = false;
    }
  }
  void end_call() override { current_.reset(); }

 private:
  void adopt_staged(void* slot) override { staged_ = Msg<T>::adopt(static_cast<Slot<T>*>(slot)); }
  const MsgHeader& header_of(const void* slot) const override {
    return static_cast<const Slot<T>*>(slot)->header;
  }
  Msg<T> staged_;
  Msg<T> current_;
};

// Engine-facing side of an output.
class OutputBase : public PortBase {
 public:
  OutputBase(Stage* owner, const char* name, std::type_index type, const char* type_name);
  const std::vector<Edge*>& edges() const { return edges_; }
  void add_edge(Edge* e) {
    e->unref = unref_fn_;
    edges_.push_back(e);
  }

  // Whether a publish now would have to drop on an edge whose policy is block (or on any
  // edge in deterministic mode): the engine does not run the stage until there is room.
  bool blocked(bool all_edges_block) const {
    for (Edge* e : edges_)
      if ((all_edges_block || e->policy == Overflow::kBlock) && e->ring->full()) return true;
    return false;
  }

  // Engine setup.
  virtual void allocate_pool(std::uint32_t slots) = 0;
  virtual std::uint32_t pool_size() const = 0;
  void bind_runtime(const MsgHeader* current, bool digest, Trace* trace) {
    current_header_ = current;
    digest_enabled_ = digest;
    trace_ = trace;
  }
  std::uint64_t digest() const { return digest_; }
  std::uint64_t published() const { return published_; }
  std::uint64_t pool_exhausted() const { return pool_exhausted_; }

 protected:
  // Hands one reference of the slot to every edge, applying each edge's overflow policy.
  void push_to_edges(void* slot, std::atomic<std::uint32_t>& refs) {
    for (Edge* e : edges_) {
      refs.fetch_add(1, std::memory_order_relaxed);
      if (!e->ring->try_push(slot)) {
        if (e->policy == Overflow::kDropOldest) {
          // Count a drop only for a message that really went: the consumer may empty the
          // ring between the failed push and the eviction, and then nothing is evicted.
          if (void* old = e->ring->evict_oldest()) {
            e->unref(old);
            e->dropped_overflow.fetch_add(1, std::memory_order_relaxed);
          }
          if (!e->ring->try_push(slot)) {  // cannot fail with one producer; counted if it does
            e->dropped_overflow.fetch_add(1, std::memory_order_relaxed);
            e->unref(slot);
            continue;
          }
        } else {
          // drop_newest, or a block edge that got a second message in one call.
          e->dropped_overflow.fetch_add(1, std::memory_order_relaxed);
          e->unref(slot);
          continue;
        }
      }
      e->pushed.fetch_add(1, std::memory_order_relaxed);
      const std::uint64_t depth = e->ring->size_approx();
      if (depth > e->max_depth.load(std::memory_order_relaxed))
        e->max_depth.store(depth, std::memory_order_relaxed);
      if (trace_) trace_counter(e->label.c_str(), static_cast<std::int64_t>(depth));
      if (e->consumer_wake) e->consumer_wake->notify();
    }
  }

  void (*unref_fn_)(void*) = nullptr;
  std::vector<Edge*> edges_;
  const MsgHeader* current_header_ = nullptr;
  bool digest_enabled_ = false;
  Trace* trace_ = nullptr;
  std::uint64_t digest_ = 0;
  std::uint64_t published_ = 0;
  std::uint64_t pool_exhausted_ = 0;
};

template <class T>
class Output final : public OutputBase {
 public:
  Output(Stage* owner, const char* name) : OutputBase(owner, name, typeid(T), type_name_of<T>()) {
    unref_fn_ = &Output::unref_erased;
  }

  // Called from Stage::start(): prepares each pooled value (e.g. reserves buffers) so that
  // filling a message in process() does not allocate.
  void set_slot_init(std::function<void(T&)> init) { init_ = std::move(init); }

  // A writable message whose header is the current call's. Empty when the pool is exhausted
  // (counted; the stage should skip publishing).
  MutableMsg<T> acquire() {
    Slot<T>* s = pool_.try_acquire();
    if (!s) {
      ++pool_exhausted_;
      return MutableMsg<T>();
    }
    if (current_header_) s->header = *current_header_;
    return MutableMsg<T>(s);
  }

  void publish(MutableMsg<T>&& m) {
    if (!m) return;
    Slot<T>* s = m.release_slot();
    if (current_header_) s->header = *current_header_;  // a frame keeps its identity
    if (digest_enabled_) {
      Hasher h;
      h.pod(s->header.seq);
      h.pod(s->header.stamp_ns);
      hash_value(h, s->value);
      digest_ = combine_digest(digest_, h.value());
    }
    ++published_;
    push_to_edges(s, s->refs);
    unref_slot(s);  // the producer's own reference
  }

  void allocate_pool(std::uint32_t slots) override { pool_.allocate(slots, init_); }
  std::uint32_t pool_size() const override { return pool_.size(); }
  static void unref_erased(void* p) { unref_slot(static_cast<Slot<T>*>(p)); }

 private:
  Pool<T> pool_;
  std::function<void(T&)> init_;
};

}  // namespace alight::engine

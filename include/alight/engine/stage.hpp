// The Stage interface. A stage is a class with typed port members and a nested Config.
//
// Lifecycle: configure(const Config&) → start(StartContext&) → process(Context&) repeatedly
// → stop(). configure() and start() may allocate (kernels, buffers, message pools); process()
// must not allocate, lock or throw: the engine counts allocations made inside it (see
// alloc_counter.hpp) and reports them in the run summary.
//
// Scheduling: a stage with no required input is a source; the engine calls it at its node's
// rate (realtime) or as fast as back-pressure allows (deterministic replay), and it ends the
// stream by returning kEndOfStream. Any other stage runs once per frame: when every required
// input holds a message of the same frame (seq); optional inputs contribute what they hold.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <typeindex>
#include <vector>

#include "alight/engine/clock.hpp"
#include "alight/engine/message.hpp"
#include "alight/engine/params.hpp"
#include "alight/engine/port.hpp"
#include "alight/status.hpp"

namespace alight::engine {

class Context {
 public:
  // The graph's clock: monotonic time live, recorded time in replay.
  TimeNs now_ns() const { return clock_->now_ns(); }
  // The frame this call works on (a source's call: the frame it is emitting).
  const MsgHeader& header() const { return header_; }
  std::uint64_t seq() const { return header_.seq; }
  // Sources: sets the sensor timestamp of the frame being emitted (defaults to now_ns()).
  void set_stamp_ns(TimeNs t) { header_.stamp_ns = t; }
  // True after a deadline miss when the node's policy is degrade: do less work (a stage that
  // does says so with Stage::can_degrade()).
  bool degraded() const { return degraded_; }
  const std::string& node_name() const { return *node_name_; }

 private:
  friend class Runtime;
  friend class StageHarness;
  const Clock* clock_ = nullptr;
  MsgHeader header_;
  bool degraded_ = false;
  const std::string* node_name_ = nullptr;
};

// Static data that flows along the graph at start time, before any frame: a source puts
// its camera calibration (or a simulator its ground truth) here in its start(), and stages
// downstream read it in theirs. start() runs in topological order, so producers come first.
class Blackboard {
 public:
  template <class T>
  void put(const std::string& key, std::shared_ptr<const T> value) {
    items_[key] = Item{std::type_index(typeid(T)), std::move(value)};
  }
  // Like get(), but a missing entry is a clear error naming the key and its usual provider.
  template <class T>
  Status require(const std::string& key, const char* provider,
                 std::shared_ptr<const T>* out) const {
    *out = get<T>(key);
    if (*out) return Status::ok();
    return Status::make(StatusCode::kFailedPrecondition,
                        "nothing on the start-time board under '%s' (put there by %s upstream)",
                        key.c_str(), provider);
  }
  // Null when the key is absent or holds another type.
  template <class T>
  std::shared_ptr<const T> get(const std::string& key) const {
    auto it = items_.find(key);
    if (it == items_.end() || it->second.type != std::type_index(typeid(T))) return nullptr;
    return std::static_pointer_cast<const T>(it->second.value);
  }

 private:
  struct Item {
    std::type_index type = std::type_index(typeid(void));
    std::shared_ptr<const void> value;
  };
  std::map<std::string, Item> items_;
};

class StartContext {
 public:
  const std::string& node_name() const { return *node_name_; }
  bool deterministic() const { return deterministic_; }
  Blackboard& board() const { return *board_; }

 private:
  friend class Runtime;
  friend class StageHarness;
  const std::string* node_name_ = nullptr;
  bool deterministic_ = false;
  Blackboard* board_ = nullptr;
};

class Stage {
 public:
  Stage() = default;
  Stage(const Stage&) = delete;
  Stage& operator=(const Stage&) = delete;
  virtual ~Stage() = default;

  virtual Status start(StartContext&) { return Status::ok(); }
  virtual Status process(Context& ctx) = 0;
  virtual void stop() {}
  // Whether process() does less work when Context::degraded() says so. Graph::build refuses
  // `on_miss: degrade` on a node whose stage does not: the policy would change nothing.
  virtual bool can_degrade() const { return false; }

  const std::vector<InputBase*>& inputs() const { return inputs_; }
  const std::vector<OutputBase*>& outputs() const { return outputs_; }
  bool is_source() const { return inputs_.empty(); }
  InputBase* find_input(const std::string& name) const {
    for (auto* p : inputs_)
      if (p->name() == name) return p;
    return nullptr;
  }
  OutputBase* find_output(const std::string& name) const {
    for (auto* p : outputs_)
      if (p->name() == name) return p;
    return nullptr;
  }

 private:
  friend class InputBase;
  friend class OutputBase;
  std::vector<InputBase*> inputs_;
  std::vector<OutputBase*> outputs_;
};

inline InputBase::InputBase(Stage* owner, const char* name, std::type_index type,
                            const char* type_name, PortRequirement req)
    : PortBase(name, type, type_name), required_(req == PortRequirement::kRequired) {
  owner->inputs_.push_back(this);
}

inline OutputBase::OutputBase(Stage* owner, const char* name, std::type_index type,
                              const char* type_name)
    : PortBase(name, type, type_name) {
  owner->outputs_.push_back(this);
}

}  // namespace alight::engine

// libcamera_source, CompletionQueue and camera listing; see libcamera_source.hpp.
#include "alight/drivers/libcamera_source.hpp"

#include <libcamera/version.h>
#if LIBCAMERA_VERSION_MAJOR == 0 && LIBCAMERA_VERSION_MINOR == 0 && LIBCAMERA_VERSION_PATCH < 3
#error "alight needs libcamera 0.0.3 or newer (Debian 12's libcamera-dev)"
#endif
#include <libcamera/libcamera.h>
#include <libcamera/logging.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "../driver_internal.hpp"
#include "alight/drivers/dataset.hpp"
#include "alight/messages.hpp"

namespace alight::drivers {

namespace lc = libcamera;
using engine::ParamTable;

// --- CompletionQueue ------------------------------------------------------------------------

CompletionQueue::CompletionQueue(std::size_t capacity)
    : fd_(eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)), queue_(capacity) {}
CompletionQueue::~CompletionQueue() {
  if (fd_ >= 0) ::close(fd_);
}
bool CompletionQueue::push(void* item) {
  if (!queue_.try_push(item)) return false;
  const std::uint64_t one = 1;
  (void)!::write(fd_, &one, sizeof(one));
  return true;
}
bool CompletionQueue::wait(int timeout_ms) {
  pollfd p{fd_, POLLIN, 0};
  int rc;
  do {
    rc = ::poll(&p, 1, timeout_ms);
  } while (rc < 0 && errno == EINTR);
  if (rc <= 0) return false;
  std::uint64_t v;
  (void)!::read(fd_, &v, sizeof(v));  // reset before the queue is read (see the header)
  return true;
}
void* CompletionQueue::pop() {
  void* item = nullptr;
  return queue_.try_pop(item) ? item : nullptr;
}

// --- listing --------------------------------------------------------------------------------

namespace {
// libcamera logs INFO and WARN lines to stderr by default (a missing IPA module on a machine
// without its cameras); keep errors unless the user chose the levels (LIBCAMERA_LOG_LEVELS).
void quiet_libcamera_logs() {
  if (std::getenv("LIBCAMERA_LOG_LEVELS")) return;
  // Read by libcamera's logger when it first logs (categories are made lazily, so
  // logSetLevel alone misses those not made yet).
  setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", 0);
  lc::logSetLevel("*", "ERROR");
}
}  // namespace

std::string libcamera_version() {
  return std::to_string(LIBCAMERA_VERSION_MAJOR) + "." + std::to_string(LIBCAMERA_VERSION_MINOR) +
         "." + std::to_string(LIBCAMERA_VERSION_PATCH);
}

std::vector<LibcameraCameraInfo> list_libcamera_cameras(std::string* error) {
  std::vector<LibcameraCameraInfo> out;
  error->clear();
  quiet_libcamera_logs();
  lc::CameraManager cm;
  if (const int rc = cm.start(); rc != 0) {
    *error = std::string("libcamera: CameraManager::start failed: ") + std::strerror(-rc);
    return out;
  }
  for (const std::shared_ptr<lc::Camera>& cam : cm.cameras()) {
    LibcameraCameraInfo info;
    info.id = cam->id();
    if (auto model = cam->properties().get(lc::properties::Model)) info.model = *model;
    std::unique_ptr<lc::CameraConfiguration> cfg =
        cam->generateConfiguration({lc::StreamRole::VideoRecording});
    if (cfg && cfg->size() > 0) {
      const lc::StreamFormats& formats = cfg->at(0).formats();
      for (const lc::PixelFormat& pf : formats.pixelformats()) {
        LibcameraCameraInfo::Format f;
        f.pixel_format = pf.toString();
        for (const lc::Size& s : formats.sizes(pf))
          f.sizes.emplace_back(static_cast<int>(s.width), static_cast<int>(s.height));
        info.formats.push_back(std::move(f));
      }
    }
    out.push_back(std::move(info));
  }
  cm.stop();
  return out;
}

// --- libcamera_source -----------------------------------------------------------------------

struct LibcameraSourceStage::Impl {
  std::unique_ptr<lc::CameraManager> cm;
  std::shared_ptr<lc::Camera> camera;
  bool acquired = false, started = false, connected = false;
  std::unique_ptr<lc::CameraConfiguration> config;
  std::unique_ptr<lc::FrameBufferAllocator> allocator;
  lc::Stream* stream = nullptr;
  std::vector<std::unique_ptr<lc::Request>> requests;
  struct Mapped {
    void* base = nullptr;
    std::size_t length = 0;
    const unsigned char* luma = nullptr;
  };
  std::vector<Mapped> mapped;  // by request cookie
  unsigned stride = 0;
  std::unique_ptr<CompletionQueue> done;
  char gone_marker = 0;  // pushed when the camera is unplugged
  cv::Mat sbs;
  std::int64_t emitted = 0;
  bool have_last = false;
  unsigned last_sequence = 0;
  TimeNs last_stamp = 0;
  std::uint64_t frames = 0, dropped = 0, errors = 0, nonmonotonic = 0, timeouts = 0;
  Status end_reason;
  bool ended = false;
  std::atomic<bool>* owns_manager_flag = nullptr;

  // libcamera's thread: hand over, nothing else.
  void on_complete(lc::Request* r) { (void)done->push(r); }
  void on_disconnect() { (void)done->push(&gone_marker); }

  void teardown() {
    if (started) camera->stop();  // pending requests complete (cancelled) into `done`
    started = false;
    if (connected) {
      camera->requestCompleted.disconnect(this, &Impl::on_complete);
      camera->disconnected.disconnect(this, &Impl::on_disconnect);
      connected = false;
    }
    while (done && done->pop()) {
    }
    for (Mapped& m : mapped)
      if (m.base) ::munmap(m.base, m.length);
    mapped.clear();
    requests.clear();
    if (allocator && stream) allocator->free(stream);
    allocator.reset();
    config.reset();
    if (acquired) camera->release();
    acquired = false;
    camera.reset();
    if (cm) cm->stop();
    cm.reset();
    if (owns_manager_flag) owns_manager_flag->store(false);
    owns_manager_flag = nullptr;
  }
};

LibcameraSourceStage::LibcameraSourceStage() : impl_(std::make_unique<Impl>()) {}
LibcameraSourceStage::~LibcameraSourceStage() {
  impl_->teardown();
}

void LibcameraSourceStage::declare(ParamTable<Config>& t) {
  t.add("calibration", &Config::calibration, "alight calib.yaml of the rig (required)");
  t.add("camera", &Config::camera, "libcamera camera id (alight cameras); empty = the first");
  t.add("pixel_format", &Config::pixel_format, "stream format; its luma plane is used",
        {"YUV420", "NV12", "R8"});
  t.add("buffers", &Config::buffers, "requests", "requests (and buffers) in flight", 2, 32);
  t.add("exposure_us", &Config::exposure_us, "us", "manual exposure; 0 = auto", 0, 10'000'000);
  t.add("analogue_gain", &Config::analogue_gain, "", "manual analogue gain; 0 = auto", 0, 1000);
  t.add("frames", &Config::frames, "frames", "frames to emit; 0 = until stopped", 0, 1e12);
  t.add("timeout_ms", &Config::timeout_ms, "ms", "a call with no frame in this long fails", 1,
        600'000);
  t.add("rgb_from_left", &Config::rgb_from_left, "fill the Frame's rgb with the left image");
}

Status LibcameraSourceStage::configure(const Config& c) {
  config_ = c;
  if (c.calibration.empty())
    return Status(StatusCode::kInvalidArgument,
                  "calibration: a calib.yaml of the rig is needed (see docs/cameras.md)");
  ALIGHT_RETURN_IF_ERROR(read_calibration(c.calibration, &rig_));
  if (rig_.right.width != rig_.left.width || rig_.right.height != rig_.left.height)
    return Status::make(StatusCode::kInvalidArgument,
                        "%s: the left and right cameras differ in size", c.calibration.c_str());
  if (c.rgb_from_left && (rig_.rgb.width != rig_.left.width || rig_.rgb.height != rig_.left.height))
    return Status::make(StatusCode::kInvalidArgument,
                        "rgb_from_left: %s's rgb camera is not the left one's size",
                        c.calibration.c_str());
  return Status::ok();
}

Status LibcameraSourceStage::start(engine::StartContext& sc) {
  start_camera_source(sc, rig_, config_.rgb_from_left, frame);
  Impl& m = *impl_;
  const int n = static_cast<int>(config_.buffers);
  m.done = std::make_unique<CompletionQueue>(static_cast<std::size_t>(2 * n + 2));
  if (!m.done->valid()) return Status(StatusCode::kInternal, "libcamera_source: eventfd failed");
  quiet_libcamera_logs();
  // libcamera aborts the process when a second CameraManager is made while one lives.
  static std::atomic<bool> manager_in_use{false};
  if (manager_in_use.exchange(true))
    return Status(StatusCode::kFailedPrecondition,
                  "libcamera_source: one per process (libcamera allows one CameraManager)");
  m.owns_manager_flag = &manager_in_use;
  m.cm = std::make_unique<lc::CameraManager>();
  if (const int rc = m.cm->start(); rc != 0)
    return Status::make(StatusCode::kFailedPrecondition,
                        "libcamera: CameraManager::start failed: %s", std::strerror(-rc));
  const auto cameras = m.cm->cameras();
  if (cameras.empty())
    return Status::make(StatusCode::kNotFound, "libcamera %s: no camera found (see alight cameras)",
                        libcamera_version().c_str());
  if (config_.camera.empty()) {
    m.camera = cameras.front();
  } else {
    m.camera = m.cm->get(config_.camera);
    if (!m.camera)
      return Status::make(StatusCode::kNotFound, "camera: libcamera has no camera '%s'",
                          config_.camera.c_str());
  }
  const char* id = m.camera->id().c_str();
  if (m.camera->acquire() != 0)
    return Status::make(StatusCode::kFailedPrecondition, "%s: busy (another process uses it)", id);
  m.acquired = true;

  m.config = m.camera->generateConfiguration({lc::StreamRole::VideoRecording});
  if (!m.config || m.config->size() != 1)
    return Status::make(StatusCode::kFailedPrecondition, "%s: no video stream", id);
  lc::StreamConfiguration& s = m.config->at(0);
  const lc::PixelFormat want = config_.pixel_format == "NV12" ? lc::formats::NV12
                               : config_.pixel_format == "R8" ? lc::formats::R8
                                                              : lc::formats::YUV420;
  const lc::Size size(static_cast<unsigned>(2 * rig_.left.width),
                      static_cast<unsigned>(rig_.left.height));
  s.pixelFormat = want;
  s.size = size;
  s.bufferCount = static_cast<unsigned>(n);
  if (m.config->validate() == lc::CameraConfiguration::Invalid)
    return Status::make(StatusCode::kFailedPrecondition, "%s: configuration invalid", id);
  if (s.pixelFormat != want || s.size != size)
    return Status::make(StatusCode::kFailedPrecondition,
                        "%s: asked for %s %s (the calibration's two cameras side by side), the "
                        "camera gives %s %s",
                        id, size.toString().c_str(), want.toString().c_str(),
                        s.size.toString().c_str(), s.pixelFormat.toString().c_str());
  if (m.camera->configure(m.config.get()) != 0)
    return Status::make(StatusCode::kFailedPrecondition, "%s: configure failed", id);
  m.stream = s.stream();
  m.stride = s.stride;
  m.allocator = std::make_unique<lc::FrameBufferAllocator>(m.camera);
  if (m.allocator->allocate(m.stream) < 0)
    return Status::make(StatusCode::kResourceExhausted, "%s: cannot allocate buffers", id);
  const auto& buffers = m.allocator->buffers(m.stream);
  for (std::size_t i = 0; i < buffers.size(); ++i) {
    lc::FrameBuffer* b = buffers[i].get();
    std::unique_ptr<lc::Request> r = m.camera->createRequest(i);
    if (!r || r->addBuffer(m.stream, b) != 0)
      return Status::make(StatusCode::kInternal, "%s: cannot make request %zu", id, i);
    const lc::FrameBuffer::Plane& p = b->planes()[0];
    Impl::Mapped mp;
    mp.length = p.offset + p.length;
    mp.base = ::mmap(nullptr, mp.length, PROT_READ, MAP_SHARED, p.fd.get(), 0);
    if (mp.base == MAP_FAILED)
      return Status::make(StatusCode::kInternal, "%s: cannot map buffer %zu", id, i);
    mp.luma = static_cast<const unsigned char*>(mp.base) + p.offset;
    m.mapped.push_back(mp);
    m.requests.push_back(std::move(r));
  }
  m.sbs.create(rig_.left.height, 2 * rig_.left.width, CV_8UC1);
  m.camera->requestCompleted.connect(&m, &Impl::on_complete);
  m.camera->disconnected.connect(&m, &Impl::on_disconnect);
  m.connected = true;
  lc::ControlList controls(m.camera->controls());
  if (config_.exposure_us > 0) {
    controls.set(lc::controls::AeEnable, false);
    controls.set(lc::controls::ExposureTime, static_cast<std::int32_t>(config_.exposure_us));
  }
  if (config_.analogue_gain > 0)
    controls.set(lc::controls::AnalogueGain, static_cast<float>(config_.analogue_gain));
  if (m.camera->start(&controls) != 0)
    return Status::make(StatusCode::kFailedPrecondition, "%s: start failed", id);
  m.started = true;
  for (auto& r : m.requests)
    if (m.camera->queueRequest(r.get()) != 0)
      return Status::make(StatusCode::kInternal, "%s: queueRequest failed", id);
  return Status::ok();
}

Status LibcameraSourceStage::process(engine::Context& ctx) {
  Impl& m = *impl_;
  if (m.ended || (config_.frames > 0 && m.emitted >= config_.frames))
    return Status(StatusCode::kEndOfStream, "");
  const TimeNs deadline = engine::monotonic_now_ns() + config_.timeout_ms * kNsPerMs;
  for (;;) {
    void* item = m.done->pop();
    if (!item) {
      const TimeNs left_ns = deadline - engine::monotonic_now_ns();
      if (left_ns <= 0 || !m.done->wait(static_cast<int>((left_ns + kNsPerMs - 1) / kNsPerMs))) {
        if (m.done->pop() == nullptr) {
          ++m.timeouts;
          return Status::make(StatusCode::kDataLoss, "libcamera_source: %s: no frame in %lld ms",
                              m.camera->id().c_str(), static_cast<long long>(config_.timeout_ms));
        }
      }
      continue;
    }
    if (item == &m.gone_marker) {
      m.ended = true;
      m.end_reason =
          Status::make(StatusCode::kEndOfStream, "%s: camera disconnected", m.camera->id().c_str());
      return m.end_reason;
    }
    auto* r = static_cast<lc::Request*>(item);
    if (r->status() == lc::Request::RequestCancelled) continue;  // only while stopping
    lc::FrameBuffer* b = r->findBuffer(m.stream);
    const lc::FrameMetadata& md = b->metadata();
    if (m.have_last) m.dropped += md.sequence - m.last_sequence - 1u;
    m.have_last = true;
    m.last_sequence = md.sequence;
    const TimeNs stamp = static_cast<TimeNs>(md.timestamp);
    bool good = false;
    if (md.status != lc::FrameMetadata::FrameSuccess) {
      ++m.errors;
    } else if (m.frames > 0 && stamp <= m.last_stamp) {
      ++m.nonmonotonic;
    } else {
      const unsigned char* y = m.mapped[r->cookie()].luma;
      for (int row = 0; row < m.sbs.rows; ++row)
        std::memcpy(m.sbs.ptr(row), y + static_cast<std::size_t>(row) * m.stride,
                    static_cast<std::size_t>(m.sbs.cols));
      good = true;
    }
    r->reuse(lc::Request::ReuseBuffers);
    if (m.camera->queueRequest(r) != 0)
      return Status::make(StatusCode::kInternal, "libcamera_source: %s: queueRequest failed",
                          m.camera->id().c_str());
    if (!good) continue;
    ++m.frames;
    m.last_stamp = stamp;
    auto f = frame.acquire();
    if (!f) return Status(StatusCode::kResourceExhausted, "libcamera_source: pool exhausted");
    const int w = rig_.left.width;
    m.sbs.colRange(0, w).copyTo(f->left);
    m.sbs.colRange(w, 2 * w).copyTo(f->right);
    if (config_.rgb_from_left) cv::cvtColor(f->left, f->rgb, cv::COLOR_GRAY2BGR);
    f->seq = static_cast<std::uint64_t>(m.emitted++);
    f->stamp_ns = stamp;
    f->pose = Pose{stamp, Transform::Identity()};
    ctx.set_stamp_ns(stamp);
    frame.publish(std::move(f));
    return Status::ok();
  }
}

void LibcameraSourceStage::stop() {
  if (!impl_->end_reason.is_ok())
    std::fprintf(stderr, "alight: libcamera_source: %s after %lld frames; the graph ends\n",
                 impl_->end_reason.message(), static_cast<long long>(impl_->emitted));
  impl_->teardown();
}

std::string LibcameraSourceStage::report_text() const {
  const Impl& m = *impl_;
  std::ostringstream os;
  os << "libcamera_source: " << m.emitted << " frames emitted, " << m.dropped << " dropped, "
     << m.errors << " with errors, " << m.nonmonotonic << " with stamps going back, " << m.timeouts
     << " timeouts";
  if (!m.end_reason.is_ok()) os << "; ended: " << m.end_reason.message();
  os << "\nlibcamera_source: poses are identity (no odometry reaches this stage: a still rig)\n";
  return os.str();
}

std::string LibcameraSourceStage::report_json() const {
  const Impl& m = *impl_;
  std::ostringstream os;
  os << "{\"emitted\": " << m.emitted << ", \"poses\": \"identity\", \"dropped\": " << m.dropped
     << ", \"errors\": " << m.errors << ", \"nonmonotonic\": " << m.nonmonotonic
     << ", \"timeouts\": " << m.timeouts
     << ", \"disconnected\": " << (m.end_reason.is_ok() ? "false" : "true") << "}";
  return os.str();
}

void register_libcamera_stages(engine::StageRegistry& r) {
  r.add<LibcameraSourceStage>("libcamera_source",
                              "stereo Frames from a libcamera camera (side by side)");
}

}  // namespace alight::drivers

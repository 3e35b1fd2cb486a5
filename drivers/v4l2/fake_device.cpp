// FakeV4l2: the kernel's V4L2 streaming semantics in memory (see v4l2_fake.hpp).
#include "alight/drivers/v4l2_fake.hpp"

#include <fcntl.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace alight::drivers {

namespace {
int bytes_per_pixel(std::uint32_t fourcc) {
  return fourcc == V4L2_PIX_FMT_GREY ? 1 : 2;  // Y16, YUYV
}
std::size_t page_round(std::size_t n) {
  const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
  return (n + page - 1) / page * page;
}
void copy_name(__u8* dst, std::size_t size, const std::string& s) {
  std::memset(dst, 0, size);
  std::memcpy(dst, s.data(), std::min(size - 1, s.size()));
}
}  // namespace

struct FakeV4l2::Node {
  std::string path;
  NodeSpec spec;
  int width = 0, height = 0;
  std::uint32_t bytesperline = 0, sizeimage = 0;
  std::deque<ScriptFrame> script;
  std::uint64_t captured = 0;  // frames taken from the script so far (the pattern's index)
  enum class State { kUser, kQueued, kDone };
  struct Buf {
    int memfd = -1;
    unsigned char* map = nullptr;
    std::size_t length = 0;
    State state = State::kUser;
    v4l2_buffer info{};
  };
  std::vector<Buf> bufs;
  std::size_t buf_stride = 0;  // mmap offset step between buffers
  std::deque<int> queued, done;
  bool streaming = false, gone = false;
  std::map<std::uint32_t, std::int32_t> controls;
  std::vector<int> fds;
  v4l2_fract timeperframe{1, 30};

  void set_format(int w, int h) {
    width = w;
    height = h;
    bytesperline = static_cast<std::uint32_t>(w * bytes_per_pixel(spec.fourcc) + spec.line_padding);
    sizeimage = bytesperline * static_cast<std::uint32_t>(h);
  }
  void fill_format(v4l2_format* f) const {
    f->fmt.pix.width = static_cast<__u32>(width);
    f->fmt.pix.height = static_cast<__u32>(height);
    f->fmt.pix.pixelformat = spec.fourcc;
    f->fmt.pix.field = V4L2_FIELD_NONE;
    f->fmt.pix.bytesperline = bytesperline;
    f->fmt.pix.sizeimage = sizeimage;
    f->fmt.pix.colorspace = V4L2_COLORSPACE_RAW;
  }
  void draw(Buf& b, std::uint64_t k) const {
    for (int y = 0; y < height; ++y) {
      unsigned char* row = b.map + static_cast<std::size_t>(y) * bytesperline;
      for (int x = 0; x < width; ++x) {
        const std::uint8_t p = pattern_pixel(spec.seed, k, x, y);
        if (spec.fourcc == V4L2_PIX_FMT_GREY) {
          row[x] = p;
        } else if (spec.fourcc == V4L2_PIX_FMT_Y16) {  // little-endian, MSB-aligned
          row[2 * x] = 0x5a;
          row[2 * x + 1] = p;
        } else {  // YUYV: Y U Y V
          row[2 * x] = p;
          row[2 * x + 1] = 128;
        }
      }
      std::memset(row + width * bytes_per_pixel(spec.fourcc), 0xee,
                  static_cast<std::size_t>(spec.line_padding));
    }
  }
};

FakeV4l2::FakeV4l2() = default;
FakeV4l2::~FakeV4l2() {
  for (auto& [fd, n] : fds_) ::close(fd);
  for (auto& [path, n] : nodes_) free_buffers(*n);
}

void FakeV4l2::add_node(const std::string& path, const NodeSpec& spec) {
  std::lock_guard<std::mutex> lock(mu_);
  auto n = std::make_unique<Node>();
  n->path = path;
  n->spec = spec;
  if (n->spec.sizes.empty()) n->spec.sizes = {{640, 480}};
  n->set_format(n->spec.sizes[0].first, n->spec.sizes[0].second);
  nodes_[path] = std::move(n);
}

void FakeV4l2::script(const std::string& path, const std::vector<ScriptFrame>& frames) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = nodes_.find(path);
  if (it == nodes_.end()) return;
  for (const auto& f : frames) it->second->script.push_back(f);
  capture(*it->second);
}

std::vector<FakeV4l2::ScriptFrame> FakeV4l2::steady(int n, std::uint32_t first_sequence,
                                                    TimeNs first_ns, TimeNs period_ns) {
  std::vector<ScriptFrame> v(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    v[static_cast<std::size_t>(k)].sequence = first_sequence + static_cast<std::uint32_t>(k);
    v[static_cast<std::size_t>(k)].stamp_ns = first_ns + k * period_ns;
  }
  return v;
}

std::int32_t FakeV4l2::control(const std::string& path, std::uint32_t id) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = nodes_.find(path);
  if (it == nodes_.end()) return 0;
  auto c = it->second->controls.find(id);
  return c == it->second->controls.end() ? 0 : c->second;
}

int FakeV4l2::open_count(const std::string& path) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = nodes_.find(path);
  return it == nodes_.end() ? 0 : static_cast<int>(it->second->fds.size());
}

FakeV4l2::Node* FakeV4l2::node_of_fd(int fd) {
  auto it = fds_.find(fd);
  return it == fds_.end() ? nullptr : it->second;
}

int FakeV4l2::open(const char* path, int flags) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = nodes_.find(path);
  if (it == nodes_.end() || it->second->gone) {  // an unplugged node leaves /dev
    errno = ENOENT;
    return -1;
  }
  // Readiness is the eventfd's; a blocking open would need blocking DQBUF, which the capture
  // loop never uses.
  if (!(flags & O_NONBLOCK)) {
    errno = EINVAL;
    return -1;
  }
  const int fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (fd < 0) return -1;
  fds_[fd] = it->second.get();
  it->second->fds.push_back(fd);
  update_readiness(*it->second);
  return fd;
}

int FakeV4l2::close(int fd) {
  std::lock_guard<std::mutex> lock(mu_);
  Node* n = node_of_fd(fd);
  if (!n) {
    errno = EBADF;
    return -1;
  }
  fds_.erase(fd);
  n->fds.erase(std::find(n->fds.begin(), n->fds.end(), fd));
  ::close(fd);
  if (n->fds.empty()) {  // the last file handle: the driver stops streaming and frees
    n->streaming = false;
    free_buffers(*n);
  }
  return 0;
}

void* FakeV4l2::mmap(std::size_t length, int prot, int flags, int fd, off_t offset) {
  std::lock_guard<std::mutex> lock(mu_);
  Node* n = node_of_fd(fd);
  if (!n) {
    errno = EBADF;
    return MAP_FAILED;
  }
  if (n->gone) {
    errno = ENODEV;
    return MAP_FAILED;
  }
  if (n->buf_stride == 0 || offset < 0 || static_cast<std::size_t>(offset) % n->buf_stride != 0) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  const std::size_t i = static_cast<std::size_t>(offset) / n->buf_stride;
  if (i >= n->bufs.size() || length > n->bufs[i].length) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  return ::mmap(nullptr, length, prot, flags, n->bufs[i].memfd, 0);
}

int FakeV4l2::munmap(void* addr, std::size_t length) {
  return ::munmap(addr, length);
}

int FakeV4l2::ioctl(int fd, unsigned long request, void* arg) {
  std::lock_guard<std::mutex> lock(mu_);
  Node* n = node_of_fd(fd);
  if (!n) {
    errno = EBADF;
    return -1;
  }
  if (n->gone) {
    errno = ENODEV;
    return -1;
  }
  const int rc = do_ioctl(*n, request, arg);
  update_readiness(*n);
  return rc;
}

int FakeV4l2::do_ioctl(Node& n, unsigned long request, void* arg) {
  auto fail = [](int e) {
    errno = e;
    return -1;
  };
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* c = static_cast<v4l2_capability*>(arg);
      std::memset(c, 0, sizeof(*c));
      copy_name(c->driver, sizeof(c->driver), "alight_fake");
      copy_name(c->card, sizeof(c->card), n.spec.card);
      copy_name(c->bus_info, sizeof(c->bus_info), "fake:" + n.path);
      c->version = 0x060100;
      c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* f = static_cast<v4l2_fmtdesc*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || f->index != 0) return fail(EINVAL);
      f->pixelformat = n.spec.fourcc;
      f->flags = 0;
      copy_name(f->description, sizeof(f->description), v4l2_fourcc_name(n.spec.fourcc));
      return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto* s = static_cast<v4l2_frmsizeenum*>(arg);
      if (s->pixel_format != n.spec.fourcc || s->index >= n.spec.sizes.size()) return fail(EINVAL);
      s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
      s->discrete.width = static_cast<__u32>(n.spec.sizes[s->index].first);
      s->discrete.height = static_cast<__u32>(n.spec.sizes[s->index].second);
      return 0;
    }
    case VIDIOC_G_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      n.fill_format(f);
      return 0;
    }
    case VIDIOC_S_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (n.streaming || !n.bufs.empty()) return fail(EBUSY);
      // Like a driver: the nearest size it supports, its own pixel format.
      const long w = f->fmt.pix.width, h = f->fmt.pix.height;
      auto best = n.spec.sizes.front();
      for (const auto& s : n.spec.sizes)
        if (std::labs(s.first - w) + std::labs(s.second - h) <
            std::labs(best.first - w) + std::labs(best.second - h))
          best = s;
      n.set_format(best.first, best.second);
      n.fill_format(f);
      return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      auto* p = static_cast<v4l2_streamparm*>(arg);
      if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      if (request == VIDIOC_S_PARM && p->parm.capture.timeperframe.denominator > 0 &&
          p->parm.capture.timeperframe.numerator > 0)
        n.timeperframe = p->parm.capture.timeperframe;
      p->parm.capture.timeperframe = n.timeperframe;
      return 0;
    }
    case VIDIOC_S_CTRL:
    case VIDIOC_G_CTRL: {
      auto* c = static_cast<v4l2_control*>(arg);
      if (c->id != V4L2_CID_EXPOSURE_AUTO && c->id != V4L2_CID_EXPOSURE_ABSOLUTE &&
          c->id != V4L2_CID_GAIN)
        return fail(EINVAL);
      if (request == VIDIOC_S_CTRL)
        n.controls[c->id] = c->value;
      else
        c->value = n.controls[c->id];
      return 0;
    }
    case VIDIOC_REQBUFS: {
      auto* r = static_cast<v4l2_requestbuffers*>(arg);
      if (r->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r->memory != V4L2_MEMORY_MMAP)
        return fail(EINVAL);
      if (n.streaming) return fail(EBUSY);
      free_buffers(n);
      if (r->count == 0) return 0;
      const std::uint32_t count =
          std::clamp<std::uint32_t>(r->count, static_cast<std::uint32_t>(n.spec.min_buffers), 32);
      n.buf_stride = page_round(n.sizeimage);
      for (std::uint32_t i = 0; i < count; ++i) {
        Node::Buf b;
        b.memfd = memfd_create("alight-fake-v4l2", MFD_CLOEXEC);
        if (b.memfd < 0 || ftruncate(b.memfd, static_cast<off_t>(n.buf_stride)) != 0) {
          const int e = errno;
          if (b.memfd >= 0) ::close(b.memfd);
          free_buffers(n);
          return fail(e);
        }
        b.length = n.sizeimage;
        b.map = static_cast<unsigned char*>(
            ::mmap(nullptr, n.buf_stride, PROT_READ | PROT_WRITE, MAP_SHARED, b.memfd, 0));
        b.info.index = i;
        n.bufs.push_back(b);
      }
      r->count = count;
      r->capabilities = V4L2_BUF_CAP_SUPPORTS_MMAP;
      return 0;
    }
    case VIDIOC_QUERYBUF:
    case VIDIOC_QBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->index >= n.bufs.size() ||
          b->memory != V4L2_MEMORY_MMAP)
        return fail(EINVAL);
      Node::Buf& buf = n.bufs[b->index];
      if (request == VIDIOC_QBUF) {
        if (buf.state != Node::State::kUser) return fail(EINVAL);
        buf.state = Node::State::kQueued;
        n.queued.push_back(static_cast<int>(b->index));
        b->flags = (b->flags & ~V4L2_BUF_FLAG_DONE) | V4L2_BUF_FLAG_QUEUED;
        capture(n);
        return 0;
      }
      b->length = static_cast<__u32>(buf.length);
      b->m.offset = static_cast<__u32>(b->index * n.buf_stride);
      b->flags = buf.state == Node::State::kQueued ? V4L2_BUF_FLAG_QUEUED
                 : buf.state == Node::State::kDone ? V4L2_BUF_FLAG_DONE
                                                   : 0;
      return 0;
    }
    case VIDIOC_EXPBUF: {
      auto* e = static_cast<v4l2_exportbuffer*>(arg);
      if (!n.spec.dmabuf_export) return fail(ENOTTY);
      if (e->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || e->index >= n.bufs.size()) return fail(EINVAL);
      e->fd = fcntl(n.bufs[e->index].memfd, F_DUPFD_CLOEXEC, 0);
      return e->fd < 0 ? -1 : 0;
    }
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP)
        return fail(EINVAL);
      if (!n.streaming) return fail(EINVAL);
      if (n.done.empty()) return fail(EAGAIN);
      Node::Buf& buf = n.bufs[static_cast<std::size_t>(n.done.front())];
      n.done.pop_front();
      buf.state = Node::State::kUser;
      *b = buf.info;
      return 0;
    }
    case VIDIOC_STREAMON: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE || n.bufs.empty())
        return fail(EINVAL);
      n.streaming = true;
      capture(n);
      return 0;
    }
    case VIDIOC_STREAMOFF: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      n.streaming = false;
      for (auto& b : n.bufs) b.state = Node::State::kUser;
      n.queued.clear();
      n.done.clear();
      return 0;
    }
    default:
      return fail(ENOTTY);
  }
}

void FakeV4l2::capture(Node& n) {
  while (!n.script.empty()) {
    const ScriptFrame f = n.script.front();
    if (f.unplug) {
      n.script.pop_front();
      n.gone = true;
      break;
    }
    if (!n.streaming || n.queued.empty()) break;
    n.script.pop_front();
    Node::Buf& b = n.bufs[static_cast<std::size_t>(n.queued.front())];
    n.queued.pop_front();
    if (!f.empty) n.draw(b, n.captured);
    ++n.captured;
    v4l2_buffer& info = b.info;
    const std::uint32_t index = info.index;
    std::memset(&info, 0, sizeof(info));
    info.index = index;
    info.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    info.memory = V4L2_MEMORY_MMAP;
    info.field = V4L2_FIELD_NONE;
    info.length = static_cast<__u32>(b.length);
    info.m.offset = static_cast<__u32>(index * n.buf_stride);
    info.bytesused = f.empty ? 0 : n.sizeimage;
    info.sequence = f.sequence;
    info.flags = V4L2_BUF_FLAG_DONE | (f.error ? V4L2_BUF_FLAG_ERROR : 0) |
                 (n.spec.monotonic_timestamps ? V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC
                                              : V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN);
    info.timestamp.tv_sec = static_cast<time_t>(f.stamp_ns / kNsPerSec);
    info.timestamp.tv_usec = static_cast<suseconds_t>((f.stamp_ns % kNsPerSec) / 1000);
    b.state = Node::State::kDone;
    n.done.push_back(static_cast<int>(index));
  }
  update_readiness(n);
}

void FakeV4l2::update_readiness(Node& n) {
  const int saved_errno = errno;  // callers report an ioctl's errno after this
  const bool ready = n.gone || !n.done.empty();
  for (int fd : n.fds) {
    std::uint64_t v;
    while (::read(fd, &v, sizeof(v)) > 0) {
    }
    if (ready) {
      v = 1;
      (void)!::write(fd, &v, sizeof(v));
    }
  }
  errno = saved_errno;
}

void FakeV4l2::free_buffers(Node& n) {
  for (auto& b : n.bufs) {
    if (b.map) ::munmap(b.map, n.buf_stride);
    if (b.memfd >= 0) ::close(b.memfd);
  }
  n.bufs.clear();
  n.queued.clear();
  n.done.clear();
  n.buf_stride = 0;
}

}  // namespace alight::drivers

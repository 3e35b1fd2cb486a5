// The kernel's V4L2 behind the seam, fourcc names, and device enumeration.
#include <dirent.h>
#include <fcntl.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "alight/drivers/v4l2.hpp"

namespace alight::drivers {

namespace {
class LinuxV4l2 final : public V4l2Device {
 public:
  int open(const char* path, int flags) override { return ::open(path, flags); }
  int close(int fd) override { return ::close(fd); }
  int ioctl(int fd, unsigned long request, void* arg) override {
    int rc;
    do {
      rc = ::ioctl(fd, request, arg);
    } while (rc == -1 && errno == EINTR);
    return rc;
  }
  void* mmap(std::size_t length, int prot, int flags, int fd, off_t offset) override {
    return ::mmap(nullptr, length, prot, flags, fd, offset);
  }
  int munmap(void* addr, std::size_t length) override { return ::munmap(addr, length); }
};
}  // namespace

V4l2Device& linux_v4l2_device() {
  static LinuxV4l2 dev;
  return dev;
}

std::uint32_t v4l2_fourcc_from_name(const std::string& name) {
  if (name == "GREY") return V4L2_PIX_FMT_GREY;
  if (name == "Y16") return V4L2_PIX_FMT_Y16;
  if (name == "YUYV") return V4L2_PIX_FMT_YUYV;
  return 0;
}

std::string v4l2_fourcc_name(std::uint32_t f) {
  std::string s(4, ' ');
  for (int k = 0; k < 4; ++k) {
    const char c = static_cast<char>((f >> (8 * k)) & 0xff);
    s[static_cast<std::size_t>(k)] = (c >= 32 && c < 127) ? c : '?';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

V4l2DeviceInfo query_v4l2_device(V4l2Device& dev, const std::string& path) {
  V4l2DeviceInfo info;
  info.path = path;
  const int fd = dev.open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    info.error = std::string("cannot open: ") + std::strerror(errno);
    return info;
  }
  v4l2_capability cap{};
  if (dev.ioctl(fd, VIDIOC_QUERYCAP, &cap) != 0) {
    info.error = std::string("VIDIOC_QUERYCAP: ") + std::strerror(errno);
    dev.close(fd);
    return info;
  }
  auto str = [](const __u8* s, std::size_t n) {
    return std::string(reinterpret_cast<const char*>(s),
                       strnlen(reinterpret_cast<const char*>(s), n));
  };
  info.driver = str(cap.driver, sizeof(cap.driver));
  info.card = str(cap.card, sizeof(cap.card));
  info.bus_info = str(cap.bus_info, sizeof(cap.bus_info));
  const std::uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  info.capture = (caps & V4L2_CAP_VIDEO_CAPTURE) != 0;
  info.streaming = (caps & V4L2_CAP_STREAMING) != 0;
  if (info.capture) {
    for (std::uint32_t i = 0; i < 256; ++i) {
      v4l2_fmtdesc f{};
      f.index = i;
      f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (dev.ioctl(fd, VIDIOC_ENUM_FMT, &f) != 0) break;
      V4l2FormatInfo fi;
      fi.fourcc = f.pixelformat;
      fi.description = str(f.description, sizeof(f.description));
      for (std::uint32_t j = 0; j < 256; ++j) {
        v4l2_frmsizeenum s{};
        s.index = j;
        s.pixel_format = f.pixelformat;
        if (dev.ioctl(fd, VIDIOC_ENUM_FRAMESIZES, &s) != 0) break;
        V4l2FrameSize fs;
        if (s.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
          fs.width = fs.min_width = static_cast<int>(s.discrete.width);
          fs.height = fs.min_height = static_cast<int>(s.discrete.height);
        } else {
          fs.stepwise = true;
          fs.min_width = static_cast<int>(s.stepwise.min_width);
          fs.min_height = static_cast<int>(s.stepwise.min_height);
          fs.width = static_cast<int>(s.stepwise.max_width);
          fs.height = static_cast<int>(s.stepwise.max_height);
        }
        fi.sizes.push_back(fs);
        if (s.type != V4L2_FRMSIZE_TYPE_DISCRETE) break;  // one range describes them all
      }
      info.formats.push_back(std::move(fi));
    }
  }
  dev.close(fd);
  return info;
}

std::vector<std::string> v4l2_device_paths(const std::string& dev_dir) {
  std::vector<std::pair<int, std::string>> found;
  if (DIR* d = opendir(dev_dir.c_str())) {
    while (dirent* e = readdir(d)) {
      const char* name = e->d_name;
      if (std::strncmp(name, "video", 5) != 0 || name[5] == '\0') continue;
      char* end = nullptr;
      const long n = std::strtol(name + 5, &end, 10);
      if (*end != '\0') continue;
      found.emplace_back(static_cast<int>(n), dev_dir + "/" + name);
    }
    closedir(d);
  }
  std::sort(found.begin(), found.end());
  std::vector<std::string> paths;
  for (auto& [n, p] : found) paths.push_back(p);
  return paths;
}

}  // namespace alight::drivers

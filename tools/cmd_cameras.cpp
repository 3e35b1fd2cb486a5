// `alight cameras`: the V4L2 devices and libcamera cameras this machine has, with their
// formats and sizes (docs/cameras.md).
#include <cstdio>
#include <string>
#include <vector>

#include "cli.hpp"
#include "command.hpp"
#if ALIGHT_WITH_V4L2
#include "alight/drivers/v4l2.hpp"
#endif
#if ALIGHT_WITH_LIBCAMERA
#include "alight/drivers/libcamera_source.hpp"
#endif

namespace alight::tools {
namespace {

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += static_cast<unsigned char>(c) < 0x20 ? ' ' : c;
  }
  return "\"" + o + "\"";
}

int cameras_main(int argc, char** argv) {
  Args a("alight cameras",
         "Lists the V4L2 video devices (/dev/video*: driver, card, pixel formats and frame\n"
         "sizes) and the libcamera cameras (id, model, formats and sizes), and says so when\n"
         "there are none. Exit status 0 either way; 2 on a usage error.");
  bool json = false;
  std::string dev_dir = "/dev";
  a.flag("--json", "print the lists as JSON", &json);
  a.option("--dev-dir", "DIR", "where to look for video* nodes", &dev_dir);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;

  std::string v4l2_json = "null", libcamera_json = "null";
#if ALIGHT_WITH_V4L2
  {
    const std::vector<std::string> paths = drivers::v4l2_device_paths(dev_dir);
    v4l2_json = "[";
    if (!json) {
      if (paths.empty())
        std::printf("V4L2: no video devices (%s/video* absent)\n", dev_dir.c_str());
      else
        std::printf("V4L2: %zu video device%s\n", paths.size(), paths.size() == 1 ? "" : "s");
    }
    for (std::size_t i = 0; i < paths.size(); ++i) {
      const drivers::V4l2DeviceInfo d =
          drivers::query_v4l2_device(drivers::linux_v4l2_device(), paths[i]);
      std::string fmts = "[";
      if (!json) {
        if (!d.error.empty())
          std::printf("  %s: %s\n", d.path.c_str(), d.error.c_str());
        else
          std::printf("  %s: %s (%s, %s)%s\n", d.path.c_str(), d.card.c_str(), d.driver.c_str(),
                      d.bus_info.c_str(),
                      !d.capture     ? " — not a video capture node"
                      : !d.streaming ? " — no streaming I/O"
                                     : "");
      }
      for (std::size_t f = 0; f < d.formats.size(); ++f) {
        const auto& fi = d.formats[f];
        std::string sizes, sizes_json = "[";
        for (std::size_t s = 0; s < fi.sizes.size(); ++s) {
          const auto& z = fi.sizes[s];
          const std::string text =
              z.stepwise ? std::to_string(z.min_width) + "x" + std::to_string(z.min_height) + "-" +
                               std::to_string(z.width) + "x" + std::to_string(z.height)
                         : std::to_string(z.width) + "x" + std::to_string(z.height);
          sizes += (s ? " " : "") + text;
          sizes_json += (s ? ", " : "") + esc(text);
        }
        if (!json)
          std::printf("      %-5s %-28s %s\n", drivers::v4l2_fourcc_name(fi.fourcc).c_str(),
                      fi.description.c_str(), sizes.c_str());
        fmts += (f ? ", " : "") + std::string("{\"fourcc\": ") +
                esc(drivers::v4l2_fourcc_name(fi.fourcc)) +
                ", \"description\": " + esc(fi.description) + ", \"sizes\": " + sizes_json + "]}";
      }
      v4l2_json += (i ? ", " : "") + std::string("{\"path\": ") + esc(d.path) +
                   ", \"driver\": " + esc(d.driver) + ", \"card\": " + esc(d.card) +
                   ", \"bus_info\": " + esc(d.bus_info) +
                   ", \"capture\": " + (d.capture ? "true" : "false") +
                   ", \"streaming\": " + (d.streaming ? "true" : "false") +
                   ", \"error\": " + (d.error.empty() ? "null" : esc(d.error)) +
                   ", \"formats\": " + fmts + "]}";
    }
    v4l2_json += "]";
  }
#else
  if (!json) std::printf("V4L2: not built (ALIGHT_WITH_V4L2=OFF)\n");
#endif
#if ALIGHT_WITH_LIBCAMERA
  {
    std::string error;
    const std::vector<drivers::LibcameraCameraInfo> cams = drivers::list_libcamera_cameras(&error);
    const std::string version = drivers::libcamera_version();
    if (!json) {
      if (!error.empty())
        std::printf("libcamera %s: %s\n", version.c_str(), error.c_str());
      else if (cams.empty())
        std::printf("libcamera %s: no cameras\n", version.c_str());
      else
        std::printf("libcamera %s: %zu camera%s\n", version.c_str(), cams.size(),
                    cams.size() == 1 ? "" : "s");
    }
    libcamera_json = "{\"version\": " + esc(version) +
                     ", \"error\": " + (error.empty() ? "null" : esc(error)) + ", \"cameras\": [";
    for (std::size_t i = 0; i < cams.size(); ++i) {
      const auto& c = cams[i];
      if (!json) std::printf("  %s (%s)\n", c.id.c_str(), c.model.c_str());
      std::string fmts = "[";
      for (std::size_t f = 0; f < c.formats.size(); ++f) {
        std::string sizes, sizes_json = "[";
        for (std::size_t s = 0; s < c.formats[f].sizes.size(); ++s) {
          const auto& z = c.formats[f].sizes[s];
          const std::string text = std::to_string(z.first) + "x" + std::to_string(z.second);
          sizes += (s ? " " : "") + text;
          sizes_json += (s ? ", " : "") + esc(text);
        }
        if (!json)
          std::printf("      %-10s %s\n", c.formats[f].pixel_format.c_str(), sizes.c_str());
        fmts += (f ? ", " : "") + std::string("{\"pixel_format\": ") +
                esc(c.formats[f].pixel_format) + ", \"sizes\": " + sizes_json + "]}";
      }
      libcamera_json += (i ? ", " : "") + std::string("{\"id\": ") + esc(c.id) +
                        ", \"model\": " + esc(c.model) + ", \"formats\": " + fmts + "]}";
    }
    libcamera_json += "]}";
  }
#else
  if (!json) std::printf("libcamera: not built (ALIGHT_WITH_LIBCAMERA=OFF)\n");
#endif
  if (json)
    std::printf("{\"v4l2\": %s, \"libcamera\": %s}\n", v4l2_json.c_str(), libcamera_json.c_str());
  return 0;
}

}  // namespace

ALIGHT_COMMAND("cameras", "list the V4L2 devices and libcamera cameras, with formats and sizes",
               cameras_main);

}  // namespace alight::tools

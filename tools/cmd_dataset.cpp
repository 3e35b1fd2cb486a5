// `alight dataset check DIR`: validates a dataset folder, in alight's layout or an unmodified
// EuRoC/ASL mav0 folder (formats: include/alight/drivers/dataset.hpp, docs/datasets.md).
#include <cstdio>
#include <cstring>
#include <string>

#include "alight/drivers/dataset.hpp"
#include "cli.hpp"
#include "command.hpp"

namespace {

using namespace alight::drivers;

std::string json_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) < 0x20) {
      o += ' ';
      continue;
    }
    o += c;
  }
  return o;
}

int check_main(int argc, char** argv) {
  alight::tools::Args args(
      "alight dataset check",
      "Validate a dataset folder: calibration, CSV rows, timestamps, images, poses and ground\n"
      "truth. DIR is alight's layout (calib.yaml) or an unmodified EuRoC/ASL mav0 folder (or the\n"
      "folder above it). Every problem names its file and line; exit status 1 when invalid.");
  std::string dir;
  bool quick = false, json = false, poses_none = false;
  double gap_factor = 3.0;
  args.positional("DIR", "dataset folder", &dir);
  args.flag("--quick", "check that images exist without decoding them", &quick);
  args.option("--max-pose-gap", "FACTOR", "a pose gap > FACTOR x median period is an error",
              &gap_factor);
  args.flag("--poses-none", "a dataset without poses is valid (replayed with poses=none)",
            &poses_none);
  args.flag("--json", "print the report as JSON", &json);
  if (int rc = args.parse(argc, argv); rc >= 0) return rc;
  DatasetCheckOptions opt;
  opt.decode_images = !quick;
  opt.max_pose_gap_factor = gap_factor;
  opt.poses_none = poses_none;
  const DatasetReport r = check_dataset(dir, opt);
  if (json) {
    std::printf(
        "{\"dir\": \"%s\", \"layout\": \"%s\", \"ok\": %s, \"frames\": %zu, \"poses\": %zu, "
        "\"images_checked\": %zu, \"frames_without_right\": %zu, \"frames_outside_poses\": %zu, "
        "\"errors\": [",
        json_escape(dir).c_str(), r.layout.c_str(), r.ok() ? "true" : "false", r.frames, r.poses,
        r.images_checked, r.frames_without_right, r.frames_outside_poses);
    for (std::size_t i = 0; i < r.errors.size(); ++i)
      std::printf("%s\"%s\"", i ? ", " : "", json_escape(r.errors[i]).c_str());
    std::printf("], \"warnings\": [");
    for (std::size_t i = 0; i < r.warnings.size(); ++i)
      std::printf("%s\"%s\"", i ? ", " : "", json_escape(r.warnings[i]).c_str());
    std::printf("]}\n");
  } else {
    for (const auto& e : r.errors) std::fprintf(stderr, "error: %s\n", e.c_str());
    for (const auto& w : r.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    std::printf("%s: %s (%s layout) — %zu frames, %zu poses, %zu images decoded, %zu errors\n",
                dir.c_str(), r.ok() ? "ok" : "INVALID", r.layout.empty() ? "no" : r.layout.c_str(),
                r.frames, r.poses, r.images_checked, r.errors.size());
    if (r.frames_without_right + r.frames_outside_poses > 0)
      std::printf("  replay skips %zu frames without a cam1 image and %zu outside the poses\n",
                  r.frames_without_right, r.frames_outside_poses);
  }
  return r.ok() ? 0 : 1;
}

int dataset_main(int argc, char** argv) {
  if (argc >= 2 && std::strcmp(argv[1], "check") == 0) return check_main(argc - 1, argv + 1);
  const bool help = argc >= 2 && (!std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h"));
  std::fprintf(help ? stdout : stderr,
               "usage: alight dataset check DIR [options]\n\n"
               "Work with recorded or simulated datasets.\n\n"
               "subcommands:\n  check      validate a dataset folder (see 'alight dataset check "
               "--help')\n");
  return help ? 0 : 2;
}

ALIGHT_COMMAND("dataset", "validate recorded or simulated datasets", dataset_main);

}  // namespace

// `alight dataset check DIR`: validates a dataset folder (format: docs/simulator.md).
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
  alight::tools::Args args("alight dataset check",
                           "Validate a dataset folder: calibration, CSV rows, timestamps, images,\n"
                           "poses and ground truth. Every problem names its file and line.");
  std::string dir;
  bool quick = false, json = false;
  double gap_factor = 3.0;
  args.positional("DIR", "dataset folder", &dir);
  args.flag("--quick", "check that images exist without decoding them", &quick);
  args.option("--max-pose-gap", "FACTOR", "a pose gap > FACTOR x median period is an error",
              &gap_factor);
  args.flag("--json", "print the report as JSON", &json);
  if (int rc = args.parse(argc, argv); rc >= 0) return rc;
  DatasetCheckOptions opt;
  opt.decode_images = !quick;
  opt.max_pose_gap_factor = gap_factor;
  const DatasetReport r = check_dataset(dir, opt);
  if (json) {
    std::printf(
        "{\"dir\": \"%s\", \"ok\": %s, \"frames\": %zu, \"poses\": %zu, "
        "\"images_checked\": %zu, \"errors\": [",
        json_escape(dir).c_str(), r.ok() ? "true" : "false", r.frames, r.poses, r.images_checked);
    for (std::size_t i = 0; i < r.errors.size(); ++i)
      std::printf("%s\"%s\"", i ? ", " : "", json_escape(r.errors[i]).c_str());
    std::printf("], \"warnings\": [");
    for (std::size_t i = 0; i < r.warnings.size(); ++i)
      std::printf("%s\"%s\"", i ? ", " : "", json_escape(r.warnings[i]).c_str());
    std::printf("]}\n");
  } else {
    for (const auto& e : r.errors) std::fprintf(stderr, "error: %s\n", e.c_str());
    for (const auto& w : r.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    std::printf("%s: %s — %zu frames, %zu poses, %zu images decoded, %zu errors\n", dir.c_str(),
                r.ok() ? "ok" : "INVALID", r.frames, r.poses, r.images_checked, r.errors.size());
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

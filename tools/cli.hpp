// A small, strict argument parser shared by every subcommand.
//
//   Args a("alight cloud voxel", "Downsample a cloud on a voxel grid.");
//   std::string in; double leaf = 0.1; bool json = false;
//   a.positional("IN.pcd", "input cloud", &in);
//   a.option("--leaf-size-m", "M", "voxel edge", &leaf);
//   a.flag("--json", "print figures as JSON", &json);
//   if (int rc = a.parse(argc, argv); rc >= 0) return rc;  // --help, or a usage error
//
// Unknown options, missing values and unparsable numbers are usage errors (exit 2) that
// name the option. --help prints the generated usage and exits 0.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace alight::tools {

class Args {
 public:
  Args(std::string usage_line, std::string description)
      : usage_(std::move(usage_line)), description_(std::move(description)) {}

  void positional(std::string name, std::string help, std::string* out, bool required = true);
  void option(std::string name, std::string metavar, std::string help, std::string* out);
  void option(std::string name, std::string metavar, std::string help, double* out);
  void option(std::string name, std::string metavar, std::string help, int* out);
  void option(std::string name, std::string metavar, std::string help, std::int64_t* out);
  // Repeatable: every occurrence is appended.
  void option(std::string name, std::string metavar, std::string help,
              std::vector<std::string>* out);
  void flag(std::string name, std::string help, bool* out);

  // Returns -1 when parsing succeeded and the command should run; otherwise the exit code
  // (0 after --help, 2 after a usage error, which is printed to stderr).
  int parse(int argc, char** argv);

  std::string help_text() const;

 private:
  struct Spec {
    std::string name, metavar, help, default_text;
    bool takes_value = true;
    bool required = false;
    bool seen = false;
    std::function<bool(const std::string&)> set;
  };
  std::string usage_, description_;
  std::vector<Spec> options_;
  std::vector<Spec> positionals_;
};

}  // namespace alight::tools

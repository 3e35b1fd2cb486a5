// CSV parsing shared by the dataset reader and checker. Internal to drivers/replay.
#pragma once

#include <string>
#include <vector>

#include "alight/types.hpp"

namespace alight::drivers::replay {

// One data line of a CSV file: its 1-based line number and its comma-separated fields
// (whitespace trimmed). Comment lines (#...) and blank lines are dropped.
struct CsvLine {
  int line = 0;
  std::vector<std::string> fields;
};

// False if the file cannot be opened. A last line without '\n' is kept but flagged in
// *truncated_last (a writer that died mid-row leaves one).
bool read_csv(const std::string& path, std::vector<CsvLine>* lines, bool* truncated_last);

bool parse_int64(const std::string& s, long long* out);
bool parse_double(const std::string& s, double* out);

// An image stream row: "timestamp,filename". Returns an empty string on success, else why.
std::string parse_image_row(const CsvLine& l, TimeNs* stamp, std::string* file);
// A pose row: "t,px,py,pz,qw,qx,qy,qz" with |q| within 1e-3 of 1; with extra_fields_ok, more
// fields may follow (EuRoC's ground truth adds velocity and biases).
std::string parse_pose_row(const CsvLine& l, Pose* pose, bool extra_fields_ok = false);

// The pose CSV of a layout: pose/data.csv or state_groundtruth_estimate0/data.csv.
std::string pose_csv_path(const std::string& dir, bool euroc);

bool file_exists(const std::string& path);

}  // namespace alight::drivers::replay

// A Frame: what every driver (simulator, replay, V4L2, libcamera) emits once per tick.
#pragma once

#include <cstdint>
#include <opencv2/core/mat.hpp>

#include "alight/types.hpp"

namespace alight {

struct Frame {
  std::uint64_t seq = 0;  // frame number from the driver, starting at 0
  TimeNs stamp_ns = 0;    // sensor timestamp of the exposure
  cv::Mat left;           // CV_8UC1, left stereo image (frame S), unrectified as captured
  cv::Mat right;          // CV_8UC1, right stereo image
  cv::Mat rgb;            // CV_8UC3 (BGR, OpenCV order), colour camera image
  cv::Mat depth;          // CV_32FC1 metres along S.z in the left image; empty if not given
  cv::Mat labels;         // CV_8UC1 ground-truth SemanticClass per RGB pixel; empty if none
  Pose pose;              // odometry T_W_B at stamp_ns
};

}  // namespace alight

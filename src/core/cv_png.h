#pragma once
// PNG output of the pictures drawn with OpenCV (cv::Mat, colours in OpenCV's B, G, R order), for
// the .cpp files that draw them; the encoder itself knows nothing of OpenCV.

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <ostream>
#include <string>

#include "basrelief/types.h"
#include "core/image_codec.h"

namespace basrelief::detail {

/// Writes an 8-bit or 16-bit grey, BGR or BGRA picture as a PNG (R, G, B order in the file).
/// \throw IOError if encoding or the stream fails.
inline void write_png(std::ostream& out, const cv::Mat& picture, const std::string& what) {
  if (picture.depth() != CV_8U && picture.depth() != CV_16U)
    throw IOError("cannot encode " + what + ": not an 8 or 16-bit picture");
  cv::Mat rgb = picture;
  if (picture.channels() == 3) cv::cvtColor(picture, rgb, cv::COLOR_BGR2RGB);
  if (picture.channels() == 4) cv::cvtColor(picture, rgb, cv::COLOR_BGRA2RGBA);
  ImageSamples samples;
  samples.width = rgb.cols;
  samples.height = rgb.rows;
  samples.channels = rgb.channels();
  samples.depth = rgb.depth() == CV_16U ? SampleDepth::U16 : SampleDepth::U8;
  samples.data = rgb.data;
  samples.row_bytes = rgb.step[0];
  write_image(out, FileFormat::Png, samples, what);
}

}  // namespace basrelief::detail

// Test helpers that ask the ffmpeg/ffprobe CLIs (an independent reader) what a media file
// holds.
#pragma once

#include <cstdlib>
#include <string>
#include <vector>

#include "tests/support/command.hpp"

namespace persona::test {

/// Presentation times of the first video stream's frames, as ffprobe prints them.
inline std::vector<std::string> video_pts(const std::string& file) {
  std::vector<std::string> v;
  for (auto& l : lines_of(output_of("ffprobe -v error -select_streams v:0 -show_entries "
                                    "frame=pts_time -of csv=p=0 '" +
                                    file + "'")))
    if (l.find_first_not_of(',') != std::string::npos) v.push_back(l.substr(0, l.find(',')));
  return v;
}

/// "key=value" of ffprobe -show_entries for the stream selected by `select` (v:0, a:0).
inline std::string probe(const std::string& file, const std::string& select,
                         const std::string& entry) {
  auto l = lines_of(output_of("ffprobe -v error -select_streams " + select +
                              " -show_entries stream=" + entry + " -of csv=p=0 '" + file + "'"));
  return l.empty() ? "" : l[0];
}

/// Mean PSNR (dB, all planes) of `a` against `b`, frame by frame from each one's first frame
/// (containers may start their timelines differently).
inline double psnr(const std::string& a, const std::string& b) {
  const std::string out =
      output_of("ffmpeg -nostdin -nostats -i '" + a + "' -i '" + b +
                "' -lavfi '[0:v]setpts=PTS-STARTPTS[a];[1:v]setpts=PTS-STARTPTS[b];[a][b]psnr' -f "
                "null - 2>&1");
  const auto at = out.find("average:");
  return at == std::string::npos ? 0.0 : std::atof(out.c_str() + at + 8);
}

}  // namespace persona::test

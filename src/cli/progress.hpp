// A one-line progress bar on stderr, drawn only when stderr is a terminal.
#pragma once

#include <string>
#include <string_view>

namespace persona::cli {

class ProgressBar {
 public:
  ProgressBar();
  ~ProgressBar();
  /// Redraws "stage [#####     ] done/total" (throttled; thread-safe).
  void update(std::string_view stage, int done, int total);
  /// Clears the line.
  void finish();

 private:
  bool enabled_;
  std::string last_stage_;
  double last_draw_ = 0;
};

}  // namespace persona::cli

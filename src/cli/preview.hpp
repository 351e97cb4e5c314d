// persona run --preview: the output frames in a window named "persona". The calling thread
// owns the window (Qt, OpenCV's backend on Debian, wants its GUI on the main thread) while
// the run goes on in another; it shows the newest frame it was given, so a slow display
// never holds the pipeline back. Closing the window or pressing q/Esc asks the run to stop.
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>

#include <opencv2/core.hpp>

namespace persona::cli {

class Preview {
 public:
  /// Opens the window where the display answers (DISPLAY opens, or QT_QPA_PLATFORM names
  /// another platform); else prints one warning line and shows nothing.
  Preview();
  Preview(const Preview&) = delete;
  Preview& operator=(const Preview&) = delete;

  /// Runs `work` (the run, calling show()) in a thread of its own while this thread shows
  /// the frames, until `work` returns; rethrows what it threw. Without a display, just
  /// calls `work`.
  void run(const std::function<void()>& work);

  /// Hands over a frame (copied); frames not yet shown are replaced, never queued.
  void show(const cv::Mat& bgr);
  /// True once the window was closed or q/Esc pressed in it.
  bool closed() const { return closed_.load(); }

 private:
  void loop();

  bool display_ = false;
  std::mutex mutex_;
  std::condition_variable wake_;
  cv::Mat newest_;
  bool fresh_ = false, done_ = false;
  std::atomic<bool> active_{false}, closed_{false};
};

}  // namespace persona::cli

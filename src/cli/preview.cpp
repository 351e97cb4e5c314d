#include "cli/preview.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <thread>

#include <opencv2/highgui.hpp>

namespace persona::cli {
namespace {

const char* const kWindow = "persona";

bool has_display() {
  for (const char* v : {"DISPLAY", "WAYLAND_DISPLAY"})
    if (const char* s = std::getenv(v); s && *s) return true;
  return false;
}

}  // namespace

Preview::Preview() {
  display_ = has_display();
  if (!display_) std::fprintf(stderr, "persona run: --preview: no display, showing nothing\n");
}

void Preview::run(const std::function<void()>& work) {
  if (!display_) return work();
  active_ = true;
  std::exception_ptr error;
  std::thread worker([&] {
    try {
      work();
    } catch (...) {
      error = std::current_exception();
    }
    {
      std::lock_guard lock(mutex_);
      done_ = true;
    }
    wake_.notify_one();
  });
  loop();
  worker.join();
  if (error) std::rethrow_exception(error);
}

void Preview::show(const cv::Mat& bgr) {
  if (!active_) return;
  {
    std::lock_guard lock(mutex_);
    bgr.copyTo(newest_);
    fresh_ = true;
  }
  wake_.notify_one();
}

// Shows frames until the work is done; after q/Esc, a closed window or a window that cannot
// open, it just waits.
void Preview::loop() {
  try {
    cv::namedWindow(kWindow, cv::WINDOW_AUTOSIZE);
    bool shown = false;
    cv::Mat frame;
    for (;;) {
      {
        std::unique_lock lock(mutex_);
        // Wakes now and then without a frame too, so the window keeps answering events.
        wake_.wait_for(lock, std::chrono::milliseconds(30), [this] { return fresh_ || done_; });
        if (done_) break;
        if (fresh_) std::swap(frame, newest_), fresh_ = false;
      }
      if (!frame.empty()) {
        cv::imshow(kWindow, frame);
        shown = true;
        frame.release();
      }
      const int key = cv::waitKey(1);
      if (key == 'q' || key == 'Q' || key == 27 ||
          (shown && cv::getWindowProperty(kWindow, cv::WND_PROP_VISIBLE) < 1)) {
        closed_ = true;
        break;
      }
    }
    active_ = false;
    cv::destroyAllWindows();
    cv::waitKey(1);  // lets the window system take the window down
  } catch (const cv::Exception& e) {
    // A display that cannot be opened is no reason to fail the run.
    active_ = false;
    std::fprintf(stderr, "persona run: --preview: %s; showing nothing\n", e.err.c_str());
  }
  std::unique_lock lock(mutex_);
  wake_.wait(lock, [this] { return done_; });
}

}  // namespace persona::cli

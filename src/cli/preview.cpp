#include "cli/preview.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <thread>

#include <dlfcn.h>

#include <opencv2/highgui.hpp>

namespace persona::cli {
namespace {

const char* const kWindow = "persona";

const char* env(const char* name) {
  const char* s = std::getenv(name);
  return s && *s ? s : nullptr;
}

// Whether Xlib can open the X display DISPLAY names. Qt (OpenCV's window system here)
// aborts the whole process when it cannot connect, so the preview asks first. Xlib is
// loaded at run time: it comes with Qt's X11 platform, and needs no headers at build time.
bool x_display_opens() {
  void* xlib = dlopen("libX11.so.6", RTLD_NOW | RTLD_LOCAL);
  if (!xlib) return false;
  using Open = void* (*)(const char*);
  using Close = int (*)(void*);
  const auto open = reinterpret_cast<Open>(dlsym(xlib, "XOpenDisplay"));
  const auto close = reinterpret_cast<Close>(dlsym(xlib, "XCloseDisplay"));
  bool opens = false;
  if (open && close)
    if (void* d = open(nullptr)) close(d), opens = true;
  dlclose(xlib);
  return opens;
}

}  // namespace

Preview::Preview() {
  // A platform chosen by QT_QPA_PLATFORM (wayland, offscreen, ...) is the user's call;
  // otherwise Qt uses X11, which must answer.
  if (env("QT_QPA_PLATFORM")) {
    display_ = true;
  } else if (!env("DISPLAY")) {
    std::fprintf(stderr, "persona run: --preview: no display, showing nothing\n");
  } else if (!x_display_opens()) {
    std::fprintf(stderr, "persona run: --preview: cannot open display %s, showing nothing\n",
                 env("DISPLAY"));
  } else {
    display_ = true;
  }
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

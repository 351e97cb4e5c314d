// The flow graph alone, with synthetic sources, stages and sinks.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <catch2/catch.hpp>

#include "filters/passthrough.hpp"
#include "filters/pipeline.hpp"

using namespace persona;
using namespace std::chrono_literals;

namespace {

// A stage that takes `work` per frame, serial or not, and can fail on one frame.
class Sleeper final : public Stage {
 public:
  Sleeper(std::chrono::microseconds work, bool serial, bool jitter = false, int fail_at = -1)
      : work_(work), serial_(serial), jitter_(jitter), fail_at_(fail_at) {}
  std::string name() const override { return "sleeper"; }
  bool serial() const override { return serial_; }
  FrameFormat configure(const FrameFormat& in) override { return in; }
  void process(FrameRecord& f) override {
    if (f.index == fail_at_)
      throw std::runtime_error("stage failed at frame " + std::to_string(f.index));
    // Random durations make a parallel stage finish frames out of order.
    const auto d = jitter_ ? work_ * (1 + static_cast<int>(f.pts * 7919 % 5)) : work_;
    std::this_thread::sleep_for(d);
  }

 private:
  std::chrono::microseconds work_;
  bool serial_, jitter_;
  int fail_at_;
};

FrameSource counting_source(int frames) {
  return [frames, n = 0](FrameRecord& r) mutable {
    if (n == frames) return false;
    r.image = cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(n % 256));
    r.pts = n++;
    r.arrival = FrameClock::now();
    return true;
  };
}

std::vector<std::unique_ptr<Stage>> stages_of(std::unique_ptr<Stage> a,
                                              std::unique_ptr<Stage> b = nullptr) {
  std::vector<std::unique_ptr<Stage>> v;
  v.push_back(std::move(a));
  if (b) v.push_back(std::move(b));
  return v;
}

}  // namespace

// Two serial stages that meet: the second holds frame 0 until the first has started
// frame 1, which only a graph running them on two threads at once lets happen.
class Meeting {
 public:
  void first_started(std::int64_t index) {
    if (index == 1) met_ = true;
  }
  /// false when the first stage never started frame 1 within the wait (a watchdog: a graph
  /// that overlaps them meets within microseconds, one that does not never does).
  bool second_waits(std::int64_t index) {
    if (index != 0) return true;
    const auto until = std::chrono::steady_clock::now() + 60s;
    while (!met_ && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(1ms);
    return met_;
  }

 private:
  std::atomic<bool> met_{false};
};

class MeetingStage final : public Stage {
 public:
  MeetingStage(Meeting& m, bool first, std::atomic<bool>& missed)
      : m_(m), first_(first), missed_(missed) {}
  std::string name() const override { return first_ ? "first" : "second"; }
  bool serial() const override { return true; }
  FrameFormat configure(const FrameFormat& in) override { return in; }
  void process(FrameRecord& f) override {
    if (first_)
      m_.first_started(f.index);
    else if (!m_.second_waits(f.index))
      missed_ = true;
  }

 private:
  Meeting& m_;
  bool first_;
  std::atomic<bool>& missed_;
};

TEST_CASE("file policy: serial stages work on different frames at the same time", "[pipeline]") {
  if (std::thread::hardware_concurrency() < 2) {
    WARN("one core: nothing can overlap, not tested");
    return;
  }
  Meeting meeting;
  std::atomic<bool> missed{false};
  Pipeline p(stages_of(std::make_unique<MeetingStage>(meeting, true, missed),
                       std::make_unique<MeetingStage>(meeting, false, missed)),
             {SourcePolicy::file, 4, "decode", "encode"});
  p.configure({64, 48, 25});
  const RunStats& s = p.run(
      counting_source(8), [](const FrameRecord&) {}, [] { return false; });
  REQUIRE(s.frames_out == 8);
  REQUIRE_FALSE(missed);
}

TEST_CASE("file policy: every frame comes out once, in order, through parallel stages",
          "[pipeline]") {
  Pipeline p(stages_of(std::make_unique<Sleeper>(200us, false, true),
                       std::make_unique<Sleeper>(100us, true)),
             {SourcePolicy::file, 6, "decode", "encode"});
  REQUIRE(p.configure({64, 48, 25}).width == 64);
  std::vector<std::int64_t> seen;
  const RunStats& s = p.run(
      counting_source(300), [&](const FrameRecord& r) { seen.push_back(r.pts); },
      [] { return false; });
  REQUIRE(s.frames_in == 300);
  REQUIRE(s.frames_out == 300);
  REQUIRE(s.frames_dropped == 0);
  REQUIRE(seen.size() == 300);
  for (std::size_t i = 0; i < seen.size(); ++i) REQUIRE(seen[i] == static_cast<std::int64_t>(i));
  REQUIRE(s.stages.size() == 4);  // decode, two stages, encode
  REQUIRE(s.stages[0].name == "decode");
  REQUIRE(s.stages[3].name == "encode");
}

namespace {

// A camera with a clock of its own, counted in frames: frame n exists once the camera has
// captured n + 1 frames, and frames wait in its queue, oldest first, until they are read (a
// file-like backlog if nobody drops them). Its clock is advanced by the stage, `per_frame`
// camera frames per frame the stage processes, so "a source faster than the graph" holds
// however fast or loaded the machine is, and staleness is counted in frames, not ms.
class DeviceClock {
 public:
  DeviceClock(std::int64_t frames, std::int64_t per_frame)
      : frames_(frames), per_frame_(per_frame) {}

  /// The stage's frame: the camera captures `per_frame` more; with `wait_for_reader` the
  /// call returns once the reader has read all it captured (a capture thread keeping up with
  /// the device, as a live source's does). The wait is only a watchdog against a hang.
  void tick(bool wait_for_reader) {
    std::unique_lock lock(mutex_);
    captured_ = std::min(frames_, captured_ + per_frame_);
    changed_.notify_all();
    if (wait_for_reader) changed_.wait_for(lock, 60s, [&] { return read_ == captured_; });
  }
  /// The next frame in capture order, waiting for the camera to capture it; false at the end.
  bool read(FrameRecord& r) {
    std::unique_lock lock(mutex_);
    changed_.wait(lock, [&] { return read_ < captured_ || read_ == frames_; });
    if (read_ == frames_) return false;
    r.image = cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(static_cast<double>(read_ % 256)));
    r.pts = read_++;
    r.arrival = FrameClock::now();
    changed_.notify_all();
    return true;
  }
  /// Frames the camera has captured so far.
  std::int64_t captured() {
    std::lock_guard lock(mutex_);
    return captured_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable changed_;
  const std::int64_t frames_, per_frame_;
  std::int64_t captured_ = 1, read_ = 0;
};

class TickStage final : public Stage {
 public:
  TickStage(DeviceClock& camera, bool wait_for_reader) : camera_(camera), wait_(wait_for_reader) {}
  std::string name() const override { return "tick"; }
  bool serial() const override { return true; }
  FrameFormat configure(const FrameFormat& in) override { return in; }
  void process(FrameRecord&) override { camera_.tick(wait_); }

 private:
  DeviceClock& camera_;
  bool wait_;
};

struct CameraRun {
  RunStats stats;
  bool ordered = true;
  std::int64_t most_stale = 0;  // camera frames captured after a frame before it was written
};

constexpr int kInFlight = 2;
constexpr std::int64_t kCameraFrames = 400, kPerStageFrame = 4;

// The camera, 4x faster than the graph's one serial stage, through a graph of `policy`.
// The stage waits for a capture thread to keep up only where there is one (live).
CameraRun run_camera(SourcePolicy policy) {
  DeviceClock camera(kCameraFrames, kPerStageFrame);
  Pipeline p(stages_of(std::make_unique<TickStage>(camera, policy == SourcePolicy::live)),
             {policy, kInFlight, "capture", "write"});
  p.configure({64, 48, 30});
  CameraRun run;
  std::int64_t last = -1;
  run.stats = p.run([&](FrameRecord& r) { return camera.read(r); },
                    [&](const FrameRecord& r) {
                      run.ordered = run.ordered && r.pts > last;
                      last = r.pts;
                      run.most_stale = std::max(run.most_stale, camera.captured() - r.pts - 1);
                    },
                    [] { return false; });
  return run;
}

// What the live policy promises, in frames. A frame enters the graph at most K + 1 camera
// frames old (before a stage frame ends the capture thread has read all the camera had, all
// but the one it is handing over), and between its entry and its writing at most
// 2 * max_in_flight - 1 stage frames run, K camera frames each: the frames ahead of it, its
// own, and the frames let in by the tokens the ones ahead hand back. Frames older than that
// are dropped, so most of a source 4x faster than the graph never enters it.
void require_live_bounds(const CameraRun& run) {
  const RunStats& s = run.stats;
  REQUIRE(run.ordered);
  REQUIRE(s.frames_in == kCameraFrames);
  REQUIRE(s.frames_out + s.frames_dropped == s.frames_in);
  REQUIRE(s.frames_out <= s.frames_in / 2);
  REQUIRE(run.most_stale <= kPerStageFrame + 1 + kPerStageFrame * (2 * kInFlight - 1));
}

}  // namespace

TEST_CASE(
    "live policy: a source faster than the graph drops stale frames, a frame waits behind "
    "at most the frames in flight, order holds",
    "[pipeline]") {
  require_live_bounds(run_camera(SourcePolicy::live));
}

// The same camera read by the file policy: nothing is dropped, the backlog waits in the
// camera's queue and the frames written grow stale, hundreds of frames old.
TEST_CASE("file policy: the same source queues its backlog instead", "[pipeline]") {
  const CameraRun run = run_camera(SourcePolicy::file);
  REQUIRE(run.ordered);
  REQUIRE(run.stats.frames_dropped == 0);
  REQUIRE(run.stats.frames_out == kCameraFrames);
  REQUIRE(run.most_stale >= kCameraFrames / 2);
}

// The live bounds can fail: the file policy breaks them (Catch2 passes this test only when
// an assertion in it fails).
TEST_CASE("live bounds: the file policy fails them", "[pipeline][!shouldfail]") {
  require_live_bounds(run_camera(SourcePolicy::file));
}

TEST_CASE("a failing stage ends the run with its error after the graph drains", "[pipeline]") {
  Pipeline p(stages_of(std::make_unique<Sleeper>(0us, true, false, 10)),
             {SourcePolicy::file, 4, "decode", "encode"});
  p.configure({64, 48, 25});
  int written = 0;
  REQUIRE_THROWS_WITH(
      p.run(
          counting_source(100), [&](const FrameRecord&) { ++written; }, [] { return false; }),
      "stage failed at frame 10");
  REQUIRE(written == 10);
  REQUIRE(p.stats().frames_out == 10);
}

TEST_CASE("a failing source still gets the frames before the failure written", "[pipeline]") {
  Pipeline p(stages_of(std::make_unique<Passthrough>()),
             {SourcePolicy::file, 4, "decode", "encode"});
  p.configure({64, 48, 25});
  auto inner = counting_source(50);
  int written = 0;
  REQUIRE_THROWS_WITH(p.run(
                          [&](FrameRecord& r) {
                            if (!inner(r))
                              throw std::runtime_error("input.mp4: the file is cut short");
                            return true;
                          },
                          [&](const FrameRecord&) { ++written; }, [] { return false; }),
                      "input.mp4: the file is cut short");
  REQUIRE(written == 50);
}

TEST_CASE("stop ends the input and drains what is in flight", "[pipeline]") {
  Pipeline p(stages_of(std::make_unique<Sleeper>(1ms, true)),
             {SourcePolicy::file, 4, "decode", "encode"});
  p.configure({64, 48, 25});
  std::atomic<int> written{0};
  const RunStats& s = p.run(
      counting_source(1000), [&](const FrameRecord&) { ++written; }, [&] { return written >= 20; });
  REQUIRE(s.frames_out == s.frames_in);
  REQUIRE(s.frames_out < 1000);
}

TEST_CASE("percentiles are nearest-rank", "[pipeline]") {
  std::vector<double> v;
  for (int i = 1; i <= 100; ++i) v.push_back(i);
  const Percentiles p = percentiles(v);
  REQUIRE(p.p50 == 50);
  REQUIRE(p.p95 == 95);
  REQUIRE(p.p99 == 99);
  REQUIRE(p.max == 100);
  REQUIRE(percentiles({}).max == 0);
}

namespace {

// A transfer whose puppet opens its mouth `gain` times as far as the driver: frame i's driver
// gap is 0.01 i (inter-ocular), i its pts; every fourth frame has no face.
class MouthStage final : public Stage {
 public:
  explicit MouthStage(double gain) : gain_(gain) {}
  std::string name() const override { return "mouth"; }
  bool serial() const override { return false; }
  FrameFormat configure(const FrameFormat& in) override { return in; }
  void process(FrameRecord& f) override {
    const double driver = 0.01 * static_cast<double>(f.pts);
    if (f.pts % 4 != 3) f.mouth_gaps = {driver, 0.02 + gain_ * driver};
  }

 private:
  double gain_;
};

}  // namespace

TEST_CASE("geometry.mouth_gain is the puppet's opening over the driver's", "[pipeline]") {
  for (const double gain : {0.5, 1.0}) {
    Pipeline p(stages_of(std::make_unique<MouthStage>(gain)),
               {SourcePolicy::file, 4, "decode", "encode"});
    p.configure({64, 48, 25});
    const RunStats& s = p.run(
        counting_source(40), [](const FrameRecord&) {}, [] { return false; });
    REQUIRE(s.frames_out == 40);
    CHECK(s.mouth_gain == Approx(gain).epsilon(1e-9));
  }
  // No transfer: no figure.
  Pipeline p(stages_of(std::make_unique<Passthrough>()),
             {SourcePolicy::file, 4, "decode", "encode"});
  p.configure({64, 48, 25});
  CHECK(std::isnan(p.run(
                        counting_source(10), [](const FrameRecord&) {}, [] { return false; })
                       .mouth_gain));
}

// libFuzzer entry for persona::fuzz::frame (frame_input.hpp); run by .ci/fuzz.
#include "frame_input.hpp"

// The models and stages before the first input, outside its timeout.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  persona::fuzz::prepare_frame();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  persona::fuzz::frame(data, size);
  return 0;
}

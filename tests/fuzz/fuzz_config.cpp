// libFuzzer entry for persona::fuzz::config (fuzz_inputs.hpp); run by .ci/fuzz.
#include "fuzz_inputs.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  persona::fuzz::config(data, size);
  return 0;
}

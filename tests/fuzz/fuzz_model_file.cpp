// libFuzzer entry for persona::fuzz::model_file (fuzz_inputs.hpp); run by .ci/fuzz.
#include "fuzz_inputs.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  persona::fuzz::model_file(data, size);
  return 0;
}

// libFuzzer entry for persona::fuzz::media (fuzz_inputs.hpp); run by .ci/fuzz.
// Some demuxers follow URLs found inside the input (an HLS playlist names its segments), so
// a mutated input could name any host: this target refuses to start unless the process is in
// a network namespace of its own (`unshare -n`, as .ci/fuzz runs it) with only loopback.
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include <ifaddrs.h>

#include "fuzz_inputs.hpp"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) std::abort();
  for (const ifaddrs* a = list; a; a = a->ifa_next)
    if (std::strcmp(a->ifa_name, "lo") != 0) {
      std::fprintf(stderr, "fuzz_media: interface %s is up; run under `unshare -n`\n", a->ifa_name);
      std::exit(2);
    }
  freeifaddrs(list);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  persona::fuzz::media(data, size);
  return 0;
}

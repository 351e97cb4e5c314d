#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <numeric>
#include <sstream>
#include <string>

#include "memory/huge_pages.hpp"

using namespace persona;

namespace {

// The kernel's transparent huge page mode: "always", "madvise" or "never" (the bracketed one).
std::string thp_mode() {
  std::ifstream in("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string line;
  std::getline(in, line);
  const auto open = line.find('['), close = line.find(']');
  return open == std::string::npos ? "never" : line.substr(open + 1, close - open - 1);
}

// The "THPeligible" field of the mapping of /proc/self/smaps that holds `p` (-1: not found).
int thp_eligible(const void* p) {
  const auto at = reinterpret_cast<std::uintptr_t>(p);
  std::ifstream in("/proc/self/smaps");
  std::string line;
  bool inside = false;
  while (std::getline(in, line)) {
    std::uintptr_t begin = 0, end = 0;
    char dash = 0;
    std::istringstream head(line);
    if (head >> std::hex >> begin >> dash >> end && dash == '-') {
      inside = begin <= at && at < end;
    } else if (inside && line.rfind("THPeligible:", 0) == 0) {
      return std::stoi(line.substr(12));
    }
  }
  return -1;
}

}  // namespace

TEST_CASE("huge pages: a large table sits on 2 MB pages the kernel may back it with",
          "[huge_pages]") {
  // A shape predictor's leaves are 65 MB; 3 MB is enough to span two huge pages.
  HugeVector<float> big(3 << 18);
  std::iota(big.begin(), big.end(), 0.f);
  CHECK(reinterpret_cast<std::uintptr_t>(big.data()) % kHugePage == 0);
  CHECK(big[12345] == 12345.f);
  const std::string mode = thp_mode();
  INFO("transparent huge pages: " << mode);
  if (mode == "always" || mode == "madvise") CHECK(thp_eligible(big.data()) == 1);

  // A small vector is an ordinary one: no 2 MB of memory for a few floats.
  HugeVector<float> small(100, 1.f);
  CHECK(thp_eligible(small.data()) != -1);
  if (mode == "madvise") CHECK(thp_eligible(small.data()) == 0);  // what the advice changes
  CHECK(small[99] == 1.f);

  // Growing across the threshold moves the data to the huge-page block intact.
  HugeVector<int> grown(10, 7);
  grown.resize(1 << 20, 7);
  CHECK(reinterpret_cast<std::uintptr_t>(grown.data()) % kHugePage == 0);
  CHECK(std::all_of(grown.begin(), grown.end(), [](int v) { return v == 7; }));
}

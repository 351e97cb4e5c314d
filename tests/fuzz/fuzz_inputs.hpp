// One input of each fuzz target: what the libFuzzer programs call and what test_fuzz_corpus
// replays in every build. Bad input must end in std::runtime_error, which is caught here;
// anything else escaping (another exception, a crash, a sanitizer report) is a bug. Each
// returns how much of the input was accepted, for the corpus test to check the valid seeds.
#pragma once

#include <cstddef>
#include <cstdint>

namespace persona::fuzz {

/// io::read_model on a file holding the input. The first byte modulo 3 (ASCII '0', '1', '2')
/// picks how the rest is used: 0 the file as it is; 1 the file with its trailing CRC-32 recomputed
/// (so mutations reach the header and payload checks); 2 the file up to its JSON header followed by
/// the payload uncompressed, which is compressed and framed (sizes, CRC) here, so mutations reach
/// the array parsing. Returns 1 when a model was read, else 0.
int model_file(const std::uint8_t* data, std::size_t size);

/// Config: the first byte picks merge_string (even, ASCII '0') or set (odd, '1') of the rest
/// over the defaults; the result must serialise (to_toml) to text that parses again as a
/// configuration. Returns 1 when the input was accepted, else 0.
int config(const std::uint8_t* data, std::size_t size);

/// io::MediaInput on a file holding the input: open it and decode up to 32 video frames.
/// Returns the number of frames decoded.
int media(const std::uint8_t* data, std::size_t size);

}  // namespace persona::fuzz

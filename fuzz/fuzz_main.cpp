// libFuzzer entry point of one target; QUADTRACK_FUZZ_TARGET names the harness function.
#include <cstddef>
#include <cstdint>

#include "harnesses.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return quadtrack::fuzz::QUADTRACK_FUZZ_TARGET(data, size);
}

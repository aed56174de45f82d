#include "allocator.h"

#include <cstdlib>
#include <cstring>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace quadtrack::ui {

bool keepFreedHeapMapped() {
#if defined(__GLIBC__)
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (tunables && std::strstr(tunables, "glibc.malloc.")) return false;
  const bool trim = mallopt(M_TRIM_THRESHOLD, kKeptFreeHeapBytes) == 1;
  const bool map = mallopt(M_MMAP_THRESHOLD, kOwnMappingFromBytes) == 1;
  return trim && map;
#else
  return false;
#endif
}

}  // namespace quadtrack::ui

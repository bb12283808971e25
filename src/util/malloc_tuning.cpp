#include "util/malloc_tuning.h"

#include <climits>
#include <cstdlib>
#include <cstring>

#if defined(HSURE_HAVE_JEMALLOC)
#include <jemalloc/jemalloc.h>

// Read by jemalloc when it starts (before main): transparent huge pages for
// its memory and its metadata, and freed pages never purged (decay -1).
extern "C" JEMALLOC_EXPORT const char* malloc_conf = "thp:always,metadata_thp:auto,dirty_decay_ms:-1,muzzy_decay_ms:-1";
#elif defined(__GLIBC__)
#include <malloc.h>
#endif

namespace hsure {

namespace {
bool glibc_tuned = false;
}

void configure_allocator() {
#if !defined(HSURE_HAVE_JEMALLOC) && defined(__GLIBC__)
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (tunables && std::strstr(tunables, "glibc.malloc.")) return;
  // M_MMAP_MAX 0: every block from the heap, which freed blocks return to;
  // M_TRIM_THRESHOLD at its largest: the heap's top is never trimmed.
  glibc_tuned = mallopt(M_MMAP_MAX, 0) == 1 && mallopt(M_TRIM_THRESHOLD, INT_MAX) == 1;
#endif
}

std::string allocator_description() {
#if defined(HSURE_HAVE_JEMALLOC)
  const char* version = "?";
  const char* thp = "?";
  ssize_t dirty = 0;
  size_t n = sizeof(version);
  mallctl("version", &version, &n, nullptr, 0);
  n = sizeof(thp);
  mallctl("opt.thp", &thp, &n, nullptr, 0);
  n = sizeof(dirty);
  mallctl("opt.dirty_decay_ms", &dirty, &n, nullptr, 0);
  std::string v = version;
  v = v.substr(0, v.find('-'));
  return "jemalloc " + v + " (thp " + thp + ", dirty_decay_ms " + std::to_string(dirty) + ")";
#else
  return glibc_tuned ? "glibc malloc (freed memory kept)" : "glibc malloc (its defaults)";
#endif
}

}  // namespace hsure

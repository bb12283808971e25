#include "util/malloc_tuning.h"

#include <dlfcn.h>

#include <sys/types.h>
#include <climits>
#include <cstdlib>
#include <cstring>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace hsure {

namespace {
bool glibc_tuned = false;

using Mallctl = int (*)(const char*, void*, size_t*, void*, size_t);
// jemalloc's control function where the executable links jemalloc
// (hsure_jemalloc), else null.
Mallctl jemalloc_mallctl() { return reinterpret_cast<Mallctl>(dlsym(RTLD_DEFAULT, "mallctl")); }
}  // namespace

void configure_allocator() {
#if defined(__GLIBC__)
  if (jemalloc_mallctl()) return;
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (tunables && std::strstr(tunables, "glibc.malloc.")) return;
  // M_MMAP_MAX 0: every block from the heap, which freed blocks return to;
  // M_TRIM_THRESHOLD at its largest: the heap's top is never trimmed.
  glibc_tuned = mallopt(M_MMAP_MAX, 0) == 1 && mallopt(M_TRIM_THRESHOLD, INT_MAX) == 1;
#endif
}

std::string allocator_description() {
  if (const Mallctl mallctl = jemalloc_mallctl()) {
    const char* version = "?";
    const char* thp = "?";
    ssize_t dirty = 0;
    // mallctl writes the string's address: the size is a pointer's.
    size_t n = sizeof(const char*);
    mallctl("version", &version, &n, nullptr, 0);
    n = sizeof(const char*);
    mallctl("opt.thp", &thp, &n, nullptr, 0);
    n = sizeof(dirty);
    mallctl("opt.dirty_decay_ms", &dirty, &n, nullptr, 0);
    std::string v = version;
    v = v.substr(0, v.find('-'));
    return "jemalloc " + v + " (thp " + thp + ", dirty_decay_ms " + std::to_string(dirty) + ")";
  }
  return glibc_tuned ? "glibc malloc (freed memory kept)" : "glibc malloc (its defaults)";
}

}  // namespace hsure

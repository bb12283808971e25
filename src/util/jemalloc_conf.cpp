// Linked into the executables that train and run networks (src/util/CMakeLists.txt),
// never into a library: its presence selects jemalloc for the process.
#include <jemalloc/jemalloc.h>

// Read by jemalloc when it starts (before main): transparent huge pages for
// its memory and its metadata, and freed pages never purged (decay -1), so
// that the activations of every step reuse memory already mapped.
// MALLOC_CONF in the environment still overrides these (e.g.
// MALLOC_CONF=dirty_decay_ms:10000 for jemalloc's own purging).
extern "C" {
JEMALLOC_EXPORT const char* malloc_conf = "thp:always,metadata_thp:auto,dirty_decay_ms:-1,muzzy_decay_ms:-1";

// A reference to a symbol only jemalloc has: the executable then needs
// libjemalloc even where the linker drops unreferenced libraries (--as-needed).
JEMALLOC_EXPORT int (*hsure_jemalloc_mallctl)(const char*, void*, size_t*, void*, size_t) = mallctl;
}

#pragma once
// The allocator of every executable. LibTorch allocates and frees the same
// large activations every training step; glibc's malloc returns such blocks
// to the kernel when they are freed, so each step page-faults them in again,
// and on a virtual machine a page fault is expensive (about 10 us per 4 KiB
// page on the 2-core machines of docs/performance.md, where training steps
// ran 1.7-2.3x faster without it, and the one-time preparation of inference
// networks, mostly first touches of new memory, 5-15x faster with huge
// pages). The executables that train and run networks (hsure-train,
// hsure-infer, the benchmarks, the GPU check) link jemalloc where the build
// found it (Debian's libjemalloc-dev; src/util/jemalloc_conf.cpp configures
// it at link time to keep freed memory and to back its memory with
// transparent huge pages); everywhere else glibc's malloc is told to keep
// freed memory (no mmap for large blocks, no trimming). Either way peak memory is what the program needs at its peak;
// it is simply not given back before the exit. The sanitizer builds use
// their own allocator and get neither.
#include <string>

namespace hsure {

// Called first thing in every executable's main. With glibc's malloc:
// mallopt as above, unless the user set malloc tunables of their own
// (GLIBC_TUNABLES naming glibc.malloc.*: theirs win). With jemalloc,
// nothing (its settings are linked in; MALLOC_CONF still overrides them).
void configure_allocator();

// The allocator in use and its settings, for benchmark records, e.g.
// "jemalloc 5.3.0 (thp always, dirty_decay_ms -1)" or "glibc malloc
// (freed memory kept)".
std::string allocator_description();

}  // namespace hsure

#pragma once
// glibc's malloc returns large blocks to the kernel when they are freed
// (blocks over the dynamic mmap threshold are unmapped, the heap's top is
// trimmed), so a LibTorch program that allocates the same activations every
// step page-faults them in again every step. On a virtual machine a page
// fault is expensive (about 10 us per 4 KiB page on the 2-core machines of
// docs/performance.md, where training steps ran 1.7-2.3x faster without
// it). keep_freed_memory() makes the process keep what it frees for reuse:
// no mmap for large blocks and no trimming. The process's peak memory is
// unchanged (the blocks are those it had at its peak); it is simply not
// given back before the exit.
namespace hsure {

// Called first thing in every executable's main. Does nothing where the C
// library is not glibc, or where the user set malloc tunables of their own
// (GLIBC_TUNABLES naming glibc.malloc.*: theirs win). Returns whether it
// changed the settings.
bool keep_freed_memory();

}  // namespace hsure

// Internal: std::vector for the large arrays of the voxelizer and the field solver, backed by
// transparent huge pages, whose elements are not zeroed unless asked (see HugeAllocator).
#pragma once

#include <cstddef>
#include <cstdlib>
#include <new>
#include <utility>
#include <vector>

#include <sys/mman.h>

namespace topomatch {

/// Allocator for large arrays: blocks from 1 MiB up are 2 MiB aligned and marked for
/// transparent huge pages, which cuts the page faults of first touch by 512×. On this
/// project's virtual machines a 4 KiB page fault costs several microseconds (5–12 µs measured),
/// and before this allocator the faults of the solver's arrays were a third of the 500K-voxel
/// ball's solve (docs/benchmarks/log.md, "`field` against the bare reference solver, second
/// pass"). Smaller blocks come from operator new.
template <class T>
struct HugeAllocator {
    using value_type = T;
    static constexpr std::size_t kHuge = std::size_t(2) << 20;
    static constexpr std::size_t kMinBytes = kHuge / 2;
    HugeAllocator() = default;
    template <class U>
    HugeAllocator(const HugeAllocator<U>&) {}
    T* allocate(std::size_t n) {
        const std::size_t bytes = n * sizeof(T);
        if (bytes < kMinBytes) return static_cast<T*>(::operator new(bytes));
        const std::size_t rounded = (bytes + kHuge - 1) / kHuge * kHuge;
        void* p = std::aligned_alloc(kHuge, rounded);
        if (!p) throw std::bad_alloc();
        ::madvise(p, rounded, MADV_HUGEPAGE);
        return static_cast<T*>(p);
    }
    void deallocate(T* p, std::size_t n) {
        if (n * sizeof(T) < kMinBytes) ::operator delete(p);
        else std::free(p);
    }
    /// Elements made without a value are left uninitialised (`HugeVector<double> v(n)`
    /// reserves; `v.assign(n, 0.0)` zeroes): the solver writes its arrays in full before it
    /// reads them, and zeroing them first only doubled the kernel's own zeroing of new pages.
    template <class U>
    void construct(U* p) noexcept {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
    template <class U>
    bool operator==(const HugeAllocator<U>&) const { return true; }
    template <class U>
    bool operator!=(const HugeAllocator<U>&) const { return false; }
};

template <class T>
using HugeVector = std::vector<T, HugeAllocator<T>>;

} // namespace topomatch

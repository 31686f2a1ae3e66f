// A 4-ary min-heap (internal to the library): shallower than a binary heap, so a pop reads
// fewer scattered entries, which is what fast marching and decimation wait on. Entries order
// by operator<; the order among equal entries is the heap's (callers use total orders).
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

namespace topomatch {

template <class T>
class QuadHeap {
public:
    bool empty() const { return heap_.empty(); }
    std::size_t size() const { return heap_.size(); }
    void clear() { heap_.clear(); }
    void reserve(std::size_t n) { heap_.reserve(n); }
    const T& top() const { return heap_.front(); }

    void push(const T& entry) {
        std::size_t i = heap_.size();
        heap_.push_back(entry);
        while (i > 0) {
            const std::size_t parent = (i - 1) / 4;
            if (!(entry < heap_[parent])) break;
            heap_[i] = heap_[parent];
            i = parent;
        }
        heap_[i] = entry;
    }

    T pop() {
        const T first = heap_.front();
        heap_.front() = heap_.back();
        heap_.pop_back();
        siftDown(0);
        return first;
    }

    /// Drops the entries for which keep(entry) is false and restores the heap order (linear in
    /// the size); pop() then hands out the kept entries in the order it would have.
    template <class Keep> void compact(Keep keep) {
        heap_.erase(std::remove_if(heap_.begin(), heap_.end(), [&](const T& e) { return !keep(e); }), heap_.end());
        for (std::size_t i = heap_.size() / 4 + 1; i-- > 0;) siftDown(i);
    }

private:
    void siftDown(std::size_t i) {
        const std::size_t n = heap_.size();
        if (i >= n) return;
        const T entry = heap_[i];
        for (;;) {
            const std::size_t child = 4 * i + 1;
            if (child >= n) break;
            std::size_t best = child;
            const std::size_t end = std::min(child + 4, n);
            for (std::size_t c = child + 1; c < end; ++c)
                if (heap_[c] < heap_[best]) best = c;
            if (!(heap_[best] < entry)) break;
            heap_[i] = heap_[best];
            i = best;
        }
        heap_[i] = entry;
    }

    std::vector<T> heap_;
};

} // namespace topomatch

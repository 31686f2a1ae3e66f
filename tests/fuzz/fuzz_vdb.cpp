// libFuzzer target: reading a FIELD.vdb (OpenVDB's reader behind readField's checks).
#include "topomatch/field.h"
#include "topomatch/io.h"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <cstdio>
#include <fstream>
#include <string>
#include <unistd.h>

// OpenVDB's decompressors allocate the sizes a file declares (bloscFromStream: new char[n]
// for any 64-bit n). Outside the fuzzer such a request throws std::bad_alloc, which readField
// turns into an InputError (exit 2); AddressSanitizer's operator new aborts instead, which
// stopped every fuzzing run within minutes on this one known class. Here new and delete go
// through malloc and free (still checked by AddressSanitizer) and refuse blocks above 64 MB: a
// field's reader needs none that large (its largest are node tables of a few hundred KB), and
// blocks of 1-4 GB declared by damaged files made single inputs take 18 s and 7 GB under ASan.
namespace {
constexpr std::size_t kLimit = std::size_t(64) << 20;
void* allocate(std::size_t n, std::size_t align = 0) {
    if (n > kLimit) throw std::bad_alloc();
    void* p = align > alignof(std::max_align_t) ? std::aligned_alloc(align, (n + align - 1) / align * align)
                                                : std::malloc(n ? n : 1);
    if (!p) throw std::bad_alloc();
    return p;
}
void* allocateNoThrow(std::size_t n, std::size_t align = 0) noexcept {
    try {
        return allocate(n, align);
    } catch (...) {
        return nullptr;
    }
}
} // namespace

void* operator new(std::size_t n) { return allocate(n); }
void* operator new[](std::size_t n) { return allocate(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return allocateNoThrow(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return allocateNoThrow(n); }
void* operator new(std::size_t n, std::align_val_t a) { return allocate(n, std::size_t(a)); }
void* operator new[](std::size_t n, std::align_val_t a) { return allocate(n, std::size_t(a)); }
void* operator new(std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
    return allocateNoThrow(n, std::size_t(a));
}
void* operator new[](std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
    return allocateNoThrow(n, std::size_t(a));
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string path = "/tmp/topomatch-fuzz-" + std::to_string(::getpid()) + ".vdb";
    {
        std::ofstream out(path, std::ios::binary | std::ios::trunc);
        out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
    }
    try {
        (void)topomatch::readField(path);
    } catch (const topomatch::InputError&) {
    }
    std::remove(path.c_str());
    return 0;
}

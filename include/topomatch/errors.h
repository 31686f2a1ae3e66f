// topomatch/errors.h — the errors every stage throws, and the cancel check.
//
// InputError: bad input or usage, its message "FILE: problem" (the command line prints it in one
// line and exits 2). MemoryLimitError: a job refused before it starts because it would need more
// memory than allowed. Cancelled: a long call stopped because its caller set the `cancel` flag of
// its options; throwIfCancelled(flag) is the check the stages make.
//
//   try { topomatch::matchShapes(a, b); } catch (const topomatch::InputError& e) { ... } // method.h
#pragma once

#include <atomic>
#include <stdexcept>

namespace topomatch {

/// Bad input or usage: the message names the file and the problem; the CLI exits 2.
struct InputError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// A job refused before it starts because it would need more memory than allowed
/// (`--max-memory`); thrown by the voxelizer and the field solver.
struct MemoryLimitError : InputError {
    using InputError::InputError;
};

/// A long call stopped because its caller asked (a `cancel` flag in the options was set):
/// thrown at the call's next check (a stage, a solver iteration, a shell), nothing written.
struct Cancelled : std::runtime_error {
    Cancelled() : std::runtime_error("cancelled") {}
};

/// Throws Cancelled when `flag` is set (nullptr: never).
inline void throwIfCancelled(const std::atomic<bool>* flag) {
    if (flag && flag->load(std::memory_order_relaxed)) throw Cancelled();
}

} // namespace topomatch

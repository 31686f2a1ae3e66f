// topomatch/defaults.h — the defaults shared by several stages, the command line and the
// Python module, in one place: each option struct below takes its default from here, the
// command line shows these in its help, and the Python module reads them from the library.
//
//   topomatch::MethodOptions o;                 // (method.h) o.fields.voxels == defaults::voxels
#pragma once

#include <cstddef>

namespace topomatch::defaults {

constexpr std::size_t voxels = 500000;        ///< inner fields: interior voxels (the paper's size)
constexpr std::size_t outer_voxels = 1000000; ///< outer fields: voxels of the padded box
constexpr double padding = 0.1;               ///< outer fields: box margin, fraction of the largest extent
constexpr double tolerance = 1e-6;            ///< field solve: relative residual
constexpr double step = 0.01;                 ///< levels: spacing in t
constexpr int dense_anchors = 12;             ///< dense fit: matched samples each vertex is fitted to

} // namespace topomatch::defaults

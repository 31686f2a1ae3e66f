// topomatch/shapes.h — shapes the project makes itself, for tests, data/ and benchmarks.
//
// Exact parametric meshes (icosphere, torus) and implicit solids meshed at a given resolution
// (double torus, capsule unions: figures built from capsules, glued or cut on purpose).
//
//   topomatch::Mesh ball = topomatch::makeSphere(1.0, 5);     // 10242 vertices on the sphere
//   topomatch::Mesh ring = topomatch::makeTorus(1.0, 0.35, 96, 48);
#pragma once

#include "topomatch/mesh.h"

#include <functional>
#include <vector>

namespace topomatch {

/// Icosphere: an icosahedron subdivided `subdivisions` times, vertices projected on the sphere.
Mesh makeSphere(double radius, int subdivisions);

/// Torus around the z axis: major radius R, minor radius r.
Mesh makeTorus(double R, double r, int majorSegments, int minorSegments);

struct Capsule {
    Eigen::Vector3d a, b;
    double radius;
};

/// Surface of the union of capsules, meshed from its signed distance at spacing `h`.
Mesh makeCapsuleUnion(const std::vector<Capsule>& capsules, double h);

/// A genus-2 solid: the union of two tori (major radius R, tube radius r, r > 0.2 R) whose
/// centres lie 1.6 R apart on the x axis; meshed at spacing h.
Mesh makeDoubleTorus(double R, double r, double h);

/// Any implicit solid {f < 0} inside [lo, hi], meshed at spacing h (f: world → signed value).
Mesh meshImplicit(const std::function<double(const Eigen::Vector3d&)>& f,
                  const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double h);

} // namespace topomatch

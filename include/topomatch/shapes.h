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

/// Each triangle split into four at its edges' midpoints, `times` times; `place` (if given)
/// moves each new midpoint (the icosphere projects it on the sphere). The input's vertices keep
/// their indices, so a ground truth on them still holds (the benchmarks' fine meshes).
Mesh subdivideMidpoints(Mesh mesh, int times, const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& place = {});

/// Icosphere: an icosahedron subdivided `subdivisions` times, vertices projected on the sphere.
Mesh makeSphere(double radius, int subdivisions);

/// Torus around the z axis: major radius R, minor radius r.
Mesh makeTorus(double R, double r, int majorSegments, int minorSegments);

struct Capsule {
    Eigen::Vector3d a, b;
    double radius;
};

/// The project's capsule figure (data/figure_glued.off and figure_free.off), standing along
/// +z and facing +y: torso, head, legs, upper arms, forearms, feet, a nose and a tail, in the
/// order of FigurePart (left, x < 0, before right). The tail breaks the front/back symmetry for
/// geodesic distances too, so that no half turn (orientation kept) maps the figure onto
/// itself and its left arm cannot pass for its right one.
/// Its poses, each a class of topological noise (or none):
///   Free            the arms hanging free (genus 0)
///   HandsOnHips     the forearms bent onto the hips: two handles (genus 2), glued where they touch
///   ArmsAlongTorso  the arms hanging straight, pressed into the torso's sides along their whole
///                   length: glued, yet no handle (genus 0, as the free figure); what the genus
///                   alone cannot tell from a clean shape (issue 39's kneeling child)
/// figureCapsules(bool glued): HandsOnHips when glued, else Free.
enum FigurePart { Torso, Head, LeftLeg, RightLeg, LeftUpperArm, RightUpperArm, LeftForearm, RightForearm,
                  LeftFoot, RightFoot, Nose, Tail, FigurePartCount };
enum class FigurePose { Free, HandsOnHips, ArmsAlongTorso };
std::vector<Capsule> figureCapsules(FigurePose pose);
std::vector<Capsule> figureCapsules(bool glued);

/// The part a point of the figure lies on: the capsule whose surface is nearest.
FigurePart figurePartOf(const Eigen::Vector3d& p, const std::vector<Capsule>& capsules);

/// The figure's mirror partner of a part (left ↔ right).
FigurePart mirroredPart(FigurePart part);

/// The figure's ground truth by construction: for each vertex of `from` (a figure, glued or
/// not), the vertex of `to` at the same place on the same capsule: the capsule its point lies
/// on (figurePartOf()), its distance along the capsule's axis (scaled to the other capsule's
/// length; on the end caps the distance beyond the end is kept) and its offset across the
/// axis, in a frame whose first direction is the figure's y (its x for the feet and nose,
/// which point along y). mirrored: the vertex nearest that point's mirror image x → −x (the
/// figures are their own mirror images: left and right swapped).
std::vector<int> figureCorrespondence(const Mesh& from, FigurePose fromPose, const Mesh& to, FigurePose toPose,
                                      bool mirrored = false);
/// The same with glued meaning HandsOnHips and otherwise Free.
std::vector<int> figureCorrespondence(const Mesh& from, bool fromGlued, const Mesh& to, bool toGlued, bool mirrored = false);

/// Surface of the union of capsules, meshed from its signed distance at spacing `h`.
Mesh makeCapsuleUnion(const std::vector<Capsule>& capsules, double h);

/// A genus-2 solid: the union of two tori (major radius R, tube radius r, r > 0.2 R) whose
/// centres lie 1.6 R apart on the x axis; meshed at spacing h.
Mesh makeDoubleTorus(double R, double r, double h);

/// Any implicit solid {f < 0} inside [lo, hi], meshed at spacing h (f: world → signed value).
Mesh meshImplicit(const std::function<double(const Eigen::Vector3d&)>& f,
                  const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double h);

} // namespace topomatch

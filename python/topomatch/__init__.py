"""topomatch from Python: correspondences between two shapes with topological noise.

Meshes are numpy arrays: V, an (n, 3) float array of vertex positions, and F, an (m, 3) int
array of triangles (0-based vertex indices), as trimesh, igl and polyscope use them.

    import topomatch
    V1, F1 = topomatch.read_mesh("a.off")
    V2, F2 = topomatch.read_mesh("b.off")
    result = topomatch.match(V1, F1, V2, F2)          # the command line's defaults
    result["dense"][v]                                # target vertex of source vertex v
    result["report"]["side"]                          # the report of `match --json`, as a dict

The options of match() are the command line's (`topomatch match --help`), with '_' for '-'
and the same defaults. Long calls release the GIL and stop with KeyboardInterrupt on Ctrl-C
(at their next stage, solver iteration or refinement shell). Bad input raises ValueError with
the command line's one-line message. `progress` callbacks may be called from worker threads;
they are called with the GIL held, one at a time, and an exception they raise stops the call
and is raised from it.
"""

import numpy as _np

from . import _topomatch
from ._topomatch import Field

__all__ = ["read_mesh", "write_mesh", "topology", "match", "field", "read_field", "levels", "evaluate", "Field"]


def _mesh(V, F, what):
    """(V, F) as float64 and int64 arrays; ValueError for what cannot be a mesh (no silent casts)."""
    if _np.iscomplexobj(V):
        raise ValueError(f"{what}: vertices must be real numbers, not complex")
    try:
        V = _np.asarray(V, dtype=_np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: vertices must be an (n, 3) array of numbers") from None
    if V.ndim != 2 or V.shape[1] != 3:
        raise ValueError(f"{what}: vertices must be an (n, 3) array, not of shape {V.shape}")
    F = _np.asarray(F)
    if F.size > 0 and F.dtype.kind not in "iu":
        raise ValueError(f"{what}: faces must be an (m, 3) array of integer vertex indices, not {F.dtype}")
    return V, F.astype(_np.int64, copy=False) if F.size > 0 else _np.zeros((0, 3), _np.int64)


def _indices(x, what):
    x = _np.asarray(x)
    if x.size > 0 and x.dtype.kind not in "iu":
        raise ValueError(f"{what}: must be integer vertex indices, not {x.dtype}")
    return x.astype(_np.int64, copy=False)


def read_mesh(path):
    """Reads OFF, OBJ, PLY (ASCII or binary) or STL; returns (V, F) as float64 and int64 arrays."""
    return _topomatch.read_mesh(str(path))


def write_mesh(path, V, F, colors=None):
    """Writes OFF, OBJ or PLY by the extension, atomically; colors: (n, 3) uint8, one per vertex."""
    V, F = _mesh(V, F, str(path))
    _topomatch.write_mesh(str(path), V, F, colors)


def topology(V, F):
    """Edges, boundary and non-manifold edges, components, closed manifold, genus (-1 if not one)."""
    return _topomatch.topology(*_mesh(V, F, "mesh"))


_D = _topomatch.defaults()  # the library's defaults: the command line's too


def match(V1, F1, V2, F2, *, side=_D["side"], level_policy=_D["level_policy"], level_choice=_D["level_choice"],
          consensus_levels=_D["consensus_levels"], voxels=_D["voxels"], outer_voxels=_D["outer_voxels"],
          padding=_D["padding"], max_memory=0.0, distance=_D["distance"], samples=_D["samples"],
          eigenpairs=_D["eigenpairs"], vertices_per_sample=_D["vertices_per_sample"], refine=_D["refine"],
          landmarks=None, cache=None, progress=None):
    """Matches the source (V1, F1) to the target (V2, F2): the whole method, as `topomatch match`.

    side: "auto", "inner" (deflate), "outer" (inflate) or "none" (the input meshes as they are).
    level_policy: "same" or "any"; level_choice: "first" or "consensus" (consensus_levels).
    voxels / outer_voxels / padding: the fields' sizes; max_memory: GB (0: 90% of what is free).
    distance: "geodesic" or "biharmonic" (eigenpairs); samples: 0 for the paper's count.
    refine: "shells" (the refinement on the input meshes) or "none" (the paper's map).
    landmarks: a (k, 2) int array of (source vertex, target vertex), k >= 3, trusted.
    cache: a folder where fields are kept between calls (and shared with `topomatch --cache`).
    progress: called as progress(stage) as each stage begins.

    Returns a dict: "found" (False: no comparable levels, see "suggestion"), "dense" (int64 array,
    the target vertex of each source vertex), "rival" (the same for the rival map when the
    refinement's choice is uncertain, as MAP.rival.txt; else None), "sparse" ((k, 2) array of
    matched samples), "report" (dict, the figures of `match --json`), "warnings" (list of str).
    """
    V1, F1 = _mesh(V1, F1, "source")
    V2, F2 = _mesh(V2, F2, "target")
    if landmarks is not None:
        landmarks = _indices(landmarks, "landmarks")
    options = dict(side=side, level_policy=level_policy, level_choice=level_choice,
                   consensus_levels=int(consensus_levels), voxels=int(voxels), outer_voxels=int(outer_voxels),
                   padding=float(padding), max_memory=float(max_memory), distance=distance, samples=int(samples),
                   eigenpairs=int(eigenpairs), vertices_per_sample=int(vertices_per_sample), refine=refine)
    return _topomatch.match(V1, F1, V2, F2, options, landmarks, "" if cache is None else str(cache), progress)


def field(V, F, *, side=_D["field_side"], voxels=_D["field_voxels"], voxel_size=0.0, padding=_D["field_padding"],
          tolerance=_D["field_tolerance"], solver="multigrid", max_memory=0.0, progress=None):
    """The deflation (inner) or inflation (outer) field of a mesh, as `topomatch field`.

    Returns a Field: .metadata (side, rho, vmax, voxel_size, origin, unit, active_voxels), .report
    (the figures of `field --json`), .density() and .sdf() (each an (n, 3) int array of active
    voxel index coordinates and an (n,) float array of values; world position = origin + index *
    voxel_size),
    .write(path) (a .vdb file, as the command writes it). progress(stage, iteration, residual).
    """
    V, F = _mesh(V, F, "mesh")
    return _topomatch.field(V, F, side, int(voxels), float(voxel_size), float(padding), float(tolerance), solver,
                            float(max_memory), progress)


def read_field(path):
    """A Field from a .vdb file written by `topomatch field` or Field.write."""
    return _topomatch.read_field(str(path))


def levels(field, *, step=_D["level_step"], progress=None):
    """The level surfaces of a field, t = 0, step, ... up to 1, as `topomatch levels`.

    Returns a list of dicts: t, isovalue, vertices, faces (the largest component's mesh),
    components, manifold, genus. progress(done, total).
    """
    return _topomatch.levels(field, float(step), progress)


def evaluate(V1, F1, V2, F2, dense, *, truth=None, gt=None, source_path="", target_path="", samples=0, radius=0.0,
             max_vertices=0):
    """Scores a dense map against ground truth, as `topomatch eval` (Princeton protocol, D_grd).

    truth: an int array, the correct target vertex of each source vertex (-1: none); or gt: the
    command's spec ("identity", "vts:A.vts,B.vts", "topkids:DIR" with source_path/target_path
    naming kidNN files). radius: the sampling radius for D_grd / r, or samples: the match's
    sample count to derive it from. Returns the report of `eval --json` as a dict.
    """
    if (truth is None) == (gt is None):
        raise ValueError("evaluate: give either truth (an array) or gt (a spec)")
    V1, F1 = _mesh(V1, F1, "source")
    V2, F2 = _mesh(V2, F2, "target")
    dense = _indices(dense, "map")
    if truth is not None:
        truth = _indices(truth, "truth")
    return _topomatch.evaluate(V1, F1, V2, F2, dense, truth, gt or "", str(source_path), str(target_path),
                               float(radius), int(samples), int(max_vertices))

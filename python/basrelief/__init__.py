"""basrelief: bas-relief meshes from normal images, with numpy arrays in and out.

    import basrelief
    r = basrelief.relief(normals)            # (H, W, 3) array -> Relief
    r.vertices, r.triangles, r.report        # (V, 3) float64, (F, 3) int32, dict
    h = basrelief.depth_relief(depth, mode="error", max_error_percent=0.2)  # a heightmap's mesh

See help(basrelief.relief) for every option and help(basrelief.ReliefSession) for live editing.
"""

from ._basrelief import (
    REPORT_SCHEMA_VERSION,
    Error,
    InvalidInputError,
    IOError,
    Relief,
    ReliefSession,
    SolverError,
    __doc__ as _extension_doc,
    __version__,
    depth_relief,
    load_normal_image,
    make_solid,
    read_mesh,
    relief,
    render,
    write_heightmap,
    write_mesh,
)

__doc__ = (__doc__ or "") + "\n" + (_extension_doc or "")

__all__ = [
    "Error",
    "IOError",
    "InvalidInputError",
    "REPORT_SCHEMA_VERSION",
    "Relief",
    "ReliefSession",
    "SolverError",
    "__version__",
    "depth_relief",
    "load_normal_image",
    "make_solid",
    "read_mesh",
    "relief",
    "render",
    "write_heightmap",
    "write_mesh",
]

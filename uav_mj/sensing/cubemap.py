"""The rendered spherical camera: a cubemap of 90-degree MuJoCo cameras fixed to the UAV body, segmentation images,
and each obstacle's pixels turned into a bearing and an angular width in the body's horizontal plane.

How it works (docs/camera.md):

- `models/uav.xml` fixes six 90-degree cameras at the body origin (`sensor/front`, `left`, `back`, `right`, `up`,
  `down`). The four horizon faces are rendered side by side into one offscreen buffer in the order front, right,
  back, left, so that one buffer row is a continuous ring of 4R pixel columns at *decreasing* body azimuth, from
  +45 deg round to +45 - 360 deg (the +-180 deg seam lies in the middle of the back face). With `faces = 6` the up and
  down faces are rendered too (they show the sky and the ground; planar bearings and widths come from the ring).
- Segmentation: MuJoCo's `mjRND_SEGMENT | mjRND_IDCOLOR` colour every pixel with its scene-geom index + 1; the
  vehicle's own geoms (geom group 1) are hidden, so it never sees itself; standing obstacles are world-body geoms and
  moving ones sit on mocap bodies, placed from the simulation's `mocap_pos`; the per-frame table maps scene geoms to
  obstacle indices.
- Vertical cylinders seen by cameras with vertical image planes have vertical silhouettes: every pixel column is
  either covered over the whole horizon band or not at all, so one row (the one just above the horizon) carries all
  the planar information. Column k's centre lies at azimuth -f pi/2 - atan(x_k) (face f, x_k its normalised image
  coordinate); its angular *span* runs between the midpoints to its neighbours' centres.
- Width = the sum of the spans of the covered columns (unbiased: each silhouette edge is located to within a
  uniformly distributed half column; the span between extreme column centres would be biased by about one pixel).
  Bearing = the middle of the smallest arc holding every covered column, so an obstacle split across two faces or the
  seam, or cut in two by a nearer one, is handled; a partially occluded obstacle reports its visible part; a fully
  hidden one is not visible.

GL is needed only here: `uav_mj.sensing.camera` imports this module lazily, so the geometric camera never starts OpenGL.
"""

from __future__ import annotations

import os
import warnings

import mujoco
import numpy as np

from uav_mj.errors import GLUnavailableError
from uav_mj.geometry import wrap_angle

HORIZON_FACES = ("front", "right", "back", "left")  # buffer order: one continuous ring of decreasing azimuth
EXTRA_FACES = ("up", "down")
CAMERA_PREFIX = "sensor/"
FACES_CHOICES = (4, 6)
VEHICLE_GEOM_GROUP = 1  # models/uav.xml puts the vehicle's geoms here
_DRAWN = mujoco.mjtCatBit.mjCAT_STATIC | mujoco.mjtCatBit.mjCAT_DYNAMIC  # world-body and mocap-body obstacles


def gl_help(detail: str) -> str:
    current = os.environ.get("MUJOCO_GL")
    return (
        f"the rendered sensor needs OpenGL, and no backend started (MUJOCO_GL={current!r}: {detail}); "
        "set MUJOCO_GL=egl (headless, Mesa or GPU) or MUJOCO_GL=glfw with a display, in the environment before "
        'Python starts, or use [sensor] mode = "geometric" / --sensor geometric'
    )


def ring_geometry(resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """Column centres (4R,) and column boundaries (4R + 1,) of the horizon ring, unwrapped body azimuth in rad.

    Column k (buffer order) lies between boundaries[k] (its high-azimuth side) and boundaries[k + 1];
    boundaries[4R] = boundaries[0] - 2 pi.
    """
    r = resolution
    k = np.arange(4 * r)
    face, j = np.divmod(k, r)
    x = -1.0 + (2.0 * j + 1.0) / r
    centres = -face * (np.pi / 2.0) - np.arctan(x)
    wrapped = np.concatenate([[centres[-1] + 2.0 * np.pi], centres, [centres[0] - 2.0 * np.pi]])
    boundaries = 0.5 * (wrapped[:-1] + wrapped[1:])
    return centres, boundaries


def extract(ids: np.ndarray, boundaries: np.ndarray, n_obstacles: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ring row of obstacle indices (-1: background) -> visible (N,), body-frame bearing (N,), width (N,) in rad."""
    m = len(ids)
    spans = boundaries[:-1] - boundaries[1:]
    width = np.bincount(ids + 1, weights=spans, minlength=n_obstacles + 1)[1 : n_obstacles + 1]
    visible = np.zeros(n_obstacles, dtype=bool)
    bearing = np.zeros(n_obstacles)
    for i in np.unique(ids):
        if i < 0 or i >= n_obstacles:
            continue
        cols = np.flatnonzero(ids == i)
        visible[i] = True
        if len(cols) == m:  # covers the whole ring: no bearing to speak of
            continue
        gaps = np.diff(cols)
        wrap_gap = cols[0] + m - cols[-1]
        if len(gaps) == 0 or wrap_gap >= gaps.max():
            high, low = boundaries[cols[0]], boundaries[cols[-1] + 1]
        else:  # the covered arc runs through column 0 (the ring's start)
            g = int(np.argmax(gaps))
            high, low = boundaries[cols[g + 1]], boundaries[cols[g] + 1] - 2.0 * np.pi
        bearing[i] = wrap_angle(0.5 * (high + low))
    return visible, bearing, np.where(visible, width, 0.0)


class CubemapCamera:
    """Offscreen segmentation rendering of the cubemap faces for one model, and the per-frame extraction."""

    panorama_index: np.ndarray  # set by its user (uav_mj.sensing.camera): `panorama_index()` for this camera

    def __init__(
        self,
        model: mujoco.MjModel,
        obstacle_geoms: np.ndarray,
        resolution: int = 256,
        faces: int = 4,
        compensate_roll: bool = False,
    ) -> None:
        """`compensate_roll`: read along the world horizon, derotating the rolled cameras with the known attitude
        (the fixed wing with roll compensation; docs/fixed_wing.md), instead of the image's horizon row."""
        if faces not in FACES_CHOICES:
            raise ValueError(f"faces must be one of {FACES_CHOICES}, got {faces!r}")
        self.model = model
        self.resolution = r = int(resolution)
        self.faces = faces
        names = HORIZON_FACES + (EXTRA_FACES if faces == 6 else ())
        self.width_px, self.height_px = len(names) * r, r
        if model.vis.global_.offwidth < self.width_px or model.vis.global_.offheight < self.height_px:
            raise ValueError(
                f"offscreen buffer {model.vis.global_.offwidth}x{model.vis.global_.offheight} is "
                f"smaller than the cubemap {self.width_px}x{self.height_px} (world.build sizes it)"
            )
        self.n_obstacles = len(obstacle_geoms)
        self._geom_to_obstacle = {int(g): i for i, g in enumerate(obstacle_geoms)}
        self._gl = None
        self._ctx = None
        cls = getattr(mujoco, "GLContext", None)
        if cls is None:
            raise GLUnavailableError(gl_help("mujoco has no GLContext for this MUJOCO_GL"))
        with warnings.catch_warnings(record=True) as caught:  # glfw reports its failures as warnings
            warnings.simplefilter("always")
            try:
                # mujoco's osmesa GLContext.__del__ reads `_context`, which its __init__ may fail before setting:
                # set it first, or a failed start prints an "Exception ignored in __del__" traceback after our line.
                gl = cls.__new__(cls)
                gl._context = None
                gl.__init__(self.width_px, self.height_px)
                self._gl = gl
                self._gl.make_current()
                self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
            except Exception as exc:  # glfw without a display, EGL without a device, a missing library ...
                self.close()
                first = str(caught[0].message) if caught else (str(exc).splitlines() or [""])[0]
                raise GLUnavailableError(gl_help(f"{type(exc).__name__}: {first}")) from None
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._scene = mujoco.MjvScene(model, maxgeom=max(16, self.n_obstacles + 8))
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        self._option = mujoco.MjvOption()
        self._option.geomgroup[VEHICLE_GEOM_GROUP] = 0
        self._perturb = mujoco.MjvPerturb()
        self._cameras = []
        for name in names:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = model.camera(CAMERA_PREFIX + name).id
            self._cameras.append(cam)
        self._viewports = [mujoco.MjrRect(i * r, 0, r, r) for i in range(len(names))]
        self._full = mujoco.MjrRect(0, 0, self.width_px, self.height_px)
        self.row = r // 2  # first row above the horizon (OpenGL rows count from the bottom)
        self._row_rect = mujoco.MjrRect(0, self.row, 4 * r, 1)
        self._row_rgb = np.empty((1, 4 * r, 3), dtype=np.uint8)
        self._image_rgb = np.empty((self.height_px, self.width_px, 3), dtype=np.uint8)
        self.centres, self.boundaries = ring_geometry(r)
        self._data = mujoco.MjData(model)  # the camera's own: rendering never touches the simulation's data
        self.compensate_roll = compensate_roll
        self._camera_ids = np.array([c.fixedcamid for c in self._cameras])
        # The level heading frame: the vehicle's root body (the cameras sit on it, or on the airframe rolling in it).
        self._heading_body = model.body_rootid[model.cam_bodyid[self._camera_ids[0]]]

    # -- rendering -------------------------------------------------------------------------------------------------
    def render(self, data: mujoco.MjData) -> None:
        """Draw every face into the offscreen buffer (positions from `data`'s last forward kinematics)."""
        assert self._gl is not None, "the camera is closed"
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, data, self._option, self._perturb, self._cameras[0], _DRAWN, self._scene)
        for i, (cam, rect) in enumerate(zip(self._cameras, self._viewports)):
            if i:
                mujoco.mjv_updateCamera(self.model, data, cam, self._scene)
            mujoco.mjr_render(rect, self._scene, self._ctx)

    def _lookup(self) -> np.ndarray:
        """Colour code (scene geom index + 1) -> obstacle index, -1 for background and anything else."""
        scene = self._scene
        lut = np.full(scene.ngeom + 2, -1, dtype=np.int64)
        for j in range(scene.ngeom):
            g = scene.geoms[j]
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.segid >= 0:
                lut[g.segid + 1] = self._geom_to_obstacle.get(int(g.objid), -1)
        return lut

    @staticmethod
    def _codes(rgb: np.ndarray) -> np.ndarray:
        c = rgb.astype(np.int64)
        return c[..., 0] | (c[..., 1] << 8) | (c[..., 2] << 16)

    def ring_ids(self) -> np.ndarray:
        """Read back the horizon row only: (4R,) obstacle index per column, -1 background."""
        mujoco.mjr_readPixels(self._row_rgb, None, self._row_rect, self._ctx)
        lut = self._lookup()
        return lut[np.minimum(self._codes(self._row_rgb[0]), len(lut) - 1)]

    def image_ids(self) -> np.ndarray:
        """Read back every face: (R, F R) obstacle index per pixel (-1 background), top row first."""
        mujoco.mjr_readPixels(self._image_rgb, None, self._full, self._ctx)
        lut = self._lookup()
        return lut[np.minimum(self._codes(self._image_rgb[::-1]), len(lut) - 1)]

    def pose(
        self, qpos: np.ndarray, mocap_ids: np.ndarray | None = None, mocap_xy: np.ndarray | None = None
    ) -> mujoco.MjData:
        """Place the cameras for a joint configuration, and the moving obstacles' mocap bodies `mocap_ids` at
        `mocap_xy` (K, 2), in the camera's own MjData, and return that data."""
        self._data.qpos[:] = qpos
        if mocap_ids is not None and len(mocap_ids):
            self._data.mocap_pos[mocap_ids, :2] = mocap_xy
        mujoco.mj_kinematics(self.model, self._data)
        mujoco.mj_camlight(self.model, self._data)
        return self._data

    def horizon_pixels(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where the world horizon crosses the faces, for the cameras as posed in `data`: for each ring column k
        the pixel that looks horizontally at azimuth centres[k] relative to the heading, as (buffer column, OpenGL
        row, inside). The heading frame is the level body the airframe rolls in; each direction is projected into
        the face it meets (the largest forward component among the rendered faces); `inside` is False where that
        face does not hold it (4 faces and a bank above 45 deg: it is in the up or down face)."""
        r = self.resolution
        frame = data.xmat[self._heading_body].reshape(3, 3)  # columns: the level frame's x, y, z in world
        a = self.centres
        d = np.cos(a)[:, None] * frame[:, 0] + np.sin(a)[:, None] * frame[:, 1]  # (4R, 3) world directions
        axes = data.cam_xmat[self._camera_ids].reshape(-1, 3, 3)  # (F, 3, 3), columns: camera x, y, z
        proj = np.einsum("kj,fji->kfi", d, axes)  # (4R, F, 3): components on camera axes
        forward = -proj[..., 2]  # cameras look along their -z
        face = np.argmax(forward, axis=1)
        k = np.arange(len(a))
        x, y, f = proj[k, face, 0] / forward[k, face], proj[k, face, 1] / forward[k, face], forward[k, face]
        inside = (f > 0) & (np.abs(x) <= 1.0) & (np.abs(y) <= 1.0)
        col = np.clip(np.floor((x + 1.0) * (r / 2.0)).astype(int), 0, r - 1) + face * r
        row = np.clip(np.floor((y + 1.0) * (r / 2.0)).astype(int), 0, r - 1)
        return col, row, inside

    def horizon_ids(self, data: mujoco.MjData) -> np.ndarray:
        """Read back the pixels along the world horizon (`horizon_pixels`): (4R,) obstacle index per ring column,
        -1 background (and -1 where no rendered face holds the direction). Level cameras: exactly `ring_ids`."""
        col, row, inside = self.horizon_pixels(data)
        low, high = int(row.min()), int(row.max())
        band = np.empty((high - low + 1, self.width_px, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(band, None, mujoco.MjrRect(0, low, self.width_px, high - low + 1), self._ctx)
        lut = self._lookup()
        ids = lut[np.minimum(self._codes(band[row - low, col]), len(lut) - 1)]
        return np.where(inside, ids, -1)

    def measure(
        self, qpos: np.ndarray, mocap_ids: np.ndarray | None = None, mocap_xy: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Render at `qpos` (moving obstacles' mocap bodies at `mocap_xy`) and extract: visible (N,), bearing (N,)
        rad relative to the heading, width (N,) rad. Level cameras (the unicycle) and the naive rolled camera read
        the image's horizon row; with `compensate_roll` the world horizon is read (`horizon_ids`)."""
        data = self.pose(qpos, mocap_ids, mocap_xy)
        self.render(data)
        ids = self.horizon_ids(data) if self.compensate_roll else self.ring_ids()
        return extract(ids, self.boundaries, self.n_obstacles)

    def panorama(self, index: np.ndarray) -> np.ndarray:
        """The last rendered frame as a uint8 class image (0 background, obstacle i -> i + 1) via `panorama_index`."""
        return (self.image_ids().ravel()[index] + 1).astype(np.uint8)

    def close(self) -> None:
        if self._ctx is not None:
            # MjrContext.free deletes GL objects in the *current* context: make it this camera's, or another
            # camera's framebuffer and textures (the same object ids in its own context) would be deleted instead.
            if self._gl is not None:
                self._gl.make_current()
            self._ctx.free()
            self._ctx = None
        if self._gl is not None:
            try:
                self._gl.free()
            except Exception:  # noqa: BLE001 - freeing a half-made context must not mask the original error
                pass
            self._gl = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass


# ---------------------------------------------------------------------------------------------------- panorama


def panorama_index(resolution: int, stride: int, width_px: int = 360, elevation_deg: float = 30.0) -> np.ndarray:
    """Flat indices into a face image (R, stride) for an equirectangular panorama, azimuth +180 (left) .. -180 deg
    (right, as a viewer facing forward sees it), elevation +elevation_deg (top) .. -elevation_deg."""
    r = resolution
    height_px = max(2, int(round(width_px * elevation_deg / 180.0)))
    az = np.pi - (np.arange(width_px) + 0.5) * (2.0 * np.pi / width_px)  # +pi .. -pi
    el = np.radians(elevation_deg) * (1.0 - 2.0 * (np.arange(height_px) + 0.5) / height_px)
    # face f looks at azimuth -f pi/2; relative azimuth a in [-pi/4, pi/4); x = -tan(a)
    face = np.mod(np.round(-az / (np.pi / 2.0)), 4).astype(int)
    rel = wrap_angle(az + face * (np.pi / 2.0))
    x = -np.tan(rel)
    col = np.clip(((x + 1.0) * r / 2.0).astype(int), 0, r - 1) + face * r
    y = np.tan(el)[:, None] / np.cos(rel)[None, :]  # up is +y
    row = np.clip(((1.0 - y) * r / 2.0).astype(int), 0, r - 1)
    return row * stride + col[None, :]


def pixel_size(resolution: int, body_azimuth: float | np.ndarray) -> np.ndarray:
    """Angular size (rad) of the ring column at a body azimuth: 2/R at a face centre, 1/R at its edges."""
    rel = (np.asarray(body_azimuth) + np.pi / 4.0) % (np.pi / 2.0) - np.pi / 4.0
    return (2.0 / resolution) * np.cos(rel) ** 2


__all__ = [
    "CubemapCamera",
    "GLUnavailableError",
    "extract",
    "ring_geometry",
    "panorama_index",
    "pixel_size",
    "gl_help",
    "HORIZON_FACES",
    "FACES_CHOICES",
]

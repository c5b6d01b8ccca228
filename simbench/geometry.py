"""Scene geometry as trimesh meshes: room, boxes, spheres, planes, a chair, mesh files,
the track-line plate and the LED board; plus camera and board poses.

Every surface is a :class:`Part`: a world-frame mesh with the instance id written
to ``truth/instance`` (0 = room structure / background) and its NIR reflectance
(diffuse albedo in [0, 1]). World frame: z up, metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rimproc.errors import input_error

__all__ = ["Part", "look_at", "board_pose", "quad", "room_parts", "object_parts", "chair_mesh",
           "trackline_plate_parts", "wall_part", "board_plate_part"]


@dataclass(frozen=True)
class Part:
    """A surface of the scene.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        World frame [m].
    instance : int
        Id written to ``truth/instance`` where this part is hit (0 = background).
    reflectance : float
        Diffuse NIR reflectance (albedo) in [0, 1].
    materials : tuple of simbench.materials.Material
        Empty: plain Lambertian ``reflectance``. One: the whole part. Several:
        ``face_material`` (int [F]) picks one for each face.
    face_material : int array or None
    """

    mesh: object
    instance: int
    reflectance: float
    materials: tuple = ()
    face_material: object = None


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    if n == 0:
        raise ValueError("zero-length direction")
    return v / n


def look_at(position_m, target_m, up=(0.0, 0.0, 1.0), roll_rad: float = 0.0) -> np.ndarray:
    """Camera pose ``T_world_cam`` (4x4) at ``position_m`` looking at ``target_m``.

    Parameters
    ----------
    position_m, target_m : (3,) float
        Projection centre and a point on the optical axis, world frame [m].
    up : (3,) float
        World direction that appears "up" (towards -y_cam) in the image.
    roll_rad : float
        Rotation of the camera about its optical axis (positive turns the image
        content anticlockwise as seen in the image, i.e. the camera turns clockwise).

    Returns
    -------
    (4, 4) float
        ``x_world = T_world_cam @ x_cam``; camera x right, y down, z forward.
    """
    c = np.asarray(position_m, dtype=float)
    z = _unit(np.asarray(target_m, dtype=float) - c)
    x = np.cross(z, _unit(up))
    if np.linalg.norm(x) < 1e-9:  # looking along up: pick any perpendicular
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x = _unit(x)
    y = np.cross(z, x)
    if roll_rad:
        cr, sr = np.cos(roll_rad), np.sin(roll_rad)
        x, y = cr * x + sr * y, -sr * x + cr * y
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = x, y, z, c
    return t


def board_pose(center_m, normal, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Board pose ``T_world_board``: board x right and y up as seen from the front, z = ``normal``.

    Parameters
    ----------
    center_m : (3,) float
        Board origin in the world [m].
    normal : (3,) float
        Direction the board's front face (LEDs) looks to.
    up : (3,) float
        World direction that the board's +y leans to.
    """
    z = _unit(normal)
    x = np.cross(_unit(up), z)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross([0.0, 1.0, 0.0], z)
    x = _unit(x)
    y = np.cross(z, x)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = x, y, z, np.asarray(center_m, dtype=float)
    return t


def quad(center_m, right, up, width_m: float, height_m: float):
    """A rectangle of two triangles centred at ``center_m`` spanning ``right`` x ``up``.

    Returns
    -------
    trimesh.Trimesh
        Four vertices, two faces; face normals along ``right x up``.
    """
    import trimesh

    c = np.asarray(center_m, dtype=float)
    r = _unit(right) * (0.5 * width_m)
    u = _unit(up) * (0.5 * height_m)
    v = np.array([c - r - u, c + r - u, c + r + u, c - r + u])
    return trimesh.Trimesh(vertices=v, faces=[[0, 1, 2], [0, 2, 3]], process=False)


def room_parts(room) -> list[Part]:
    """Floor, four walls and (optionally) the ceiling of a :class:`~simbench.scene.RoomSpec` (instance 0)."""
    o = np.asarray(room.origin_m, dtype=float)
    lx, ly, lz = room.size_m
    cx, cy = o[0] + lx / 2, o[1] + ly / 2
    ex, ey, ez = np.eye(3)
    parts = [Part(quad([cx, cy, o[2]], ex, ey, lx, ly), 0, room.floor_reflectance)]
    zc = o[2] + lz / 2
    walls = [([o[0], cy, zc], ey, ly), ([o[0] + lx, cy, zc], ey, ly),
             ([cx, o[1], zc], ex, lx), ([cx, o[1] + ly, zc], ex, lx)]
    for center, right, width in walls:
        parts.append(Part(quad(center, right, ez, width, lz), 0, room.wall_reflectance))
    if room.ceiling:
        parts.append(Part(quad([cx, cy, o[2] + lz], ex, ey, lx, ly), 0, room.ceiling_reflectance))
    return parts


def _yaw(yaw_rad: float, translation) -> np.ndarray:
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    t[:3, 3] = translation
    return t


def chair_mesh(position_m, yaw_rad: float = 0.0, seat_height_m: float = 0.45,
               seat_size_m: float = 0.45, back_height_m: float = 0.45):
    """A chair: seat slab, four legs and a backrest, as one mesh.

    The sitter faces ``yaw_rad`` (0 = world +x); the backrest is behind the
    seat centre, so a person seated at ``position_m`` with that heading sits on it.

    Returns
    -------
    trimesh.Trimesh
        World frame [m], floor at z = 0.
    """
    import trimesh

    s, th, leg = seat_size_m, 0.04, 0.04
    pieces = [trimesh.creation.box((s, s, th), _yaw(0.0, [0, 0, seat_height_m - th / 2]))]
    for dx in (-1, 1):
        for dy in (-1, 1):
            h = seat_height_m - th
            pieces.append(trimesh.creation.box((leg, leg, h),
                                               _yaw(0.0, [dx * (s - leg) / 2, dy * (s - leg) / 2, h / 2])))
    pieces.append(trimesh.creation.box((th, s, back_height_m),
                                       _yaw(0.0, [-(s - th) / 2, 0, seat_height_m + back_height_m / 2])))
    mesh = trimesh.util.concatenate(pieces)
    mesh.apply_transform(_yaw(yaw_rad, [position_m[0], position_m[1], 0.0]))
    return mesh


def object_parts(objects, base_dir: Path | str = ".", scene_path=None) -> list[Part]:
    """Meshes of the scene's ``objects`` entries (box, sphere, plane, chair, mesh).

    Raises
    ------
    InputError
        A mesh file that is missing or cannot be read as a triangle mesh.
    """
    import trimesh

    parts = []
    for i, o in enumerate(objects):
        if o.kind == "box":
            m = trimesh.creation.box(o.size_m, _yaw(o.yaw_rad, o.center_m))
        elif o.kind == "sphere":
            m = trimesh.creation.icosphere(subdivisions=o.subdivisions, radius=o.radius_m)
            m.apply_translation(o.center_m)
        elif o.kind == "plane":
            n = _unit(o.normal)
            right = np.cross(_unit(o.up), n)
            m = quad(o.center_m, right, np.cross(n, _unit(right)), *o.size_m)
        elif o.kind == "chair":
            m = chair_mesh(o.position_m, o.yaw_rad, o.seat_height_m)
        elif o.kind == "mesh":
            m = _load_mesh(Path(base_dir) / o.file, scene_path or o.file, f"objects[{i}].file")
            m.apply_scale(o.scale)
            m.apply_transform(_yaw(o.yaw_rad, o.position_m))
        else:  # the schema admits no other kind
            raise ValueError(o.kind)
        if getattr(o, "material", None):
            from simbench.materials import material

            mat = material(o.material)
            parts.append(Part(m, o.id, mat.reflectance, (mat,)))
        else:
            parts.append(Part(m, o.id, o.reflectance))
    return parts


def _load_mesh(file: Path, scene_path, key: str):
    import trimesh

    if not file.exists():
        raise input_error(scene_path, f"{key}: mesh file {file} does not exist")
    try:
        m = trimesh.load(file, force="mesh")
    except Exception as exc:  # trimesh raises many types for a bad file
        raise input_error(scene_path, f"{key}: cannot read mesh {file} ({type(exc).__name__})") from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise input_error(scene_path, f"{key}: {file} holds no triangles")
    return m


def trackline_plate_parts(T_world_cam: np.ndarray, distance_m: float, size_m, reflectance_left: float,
                          reflectance_right: float, instance: int) -> list[Part]:
    """The track-line plate: perpendicular to the optical axis at ``distance_m`` from the centre.

    Its left half (image u < cx) has ``reflectance_left``, the right half ``reflectance_right``.
    """
    r, d, c = T_world_cam[:3, 0], T_world_cam[:3, 2], T_world_cam[:3, 3]
    up = -T_world_cam[:3, 1]
    w, h = size_m
    center = c + distance_m * d
    return [Part(quad(center - r * w / 4, r, up, w / 2, h), instance, reflectance_left),
            Part(quad(center + r * w / 4, r, up, w / 2, h), instance, reflectance_right)]


def wall_part(T_world_cam: np.ndarray, distance_m: float, size_m, reflectance: float, instance: int) -> Part:
    """A wall perpendicular to the optical axis at ``distance_m`` (perpendicular distance)."""
    r, d, c = T_world_cam[:3, 0], T_world_cam[:3, 2], T_world_cam[:3, 3]
    return Part(quad(c + distance_m * d, r, -T_world_cam[:3, 1], *size_m), instance, reflectance)


def board_plate_part(T_world_board: np.ndarray, size_m, reflectance: float, instance: int) -> Part:
    """The LED board plate: a rectangle in the board's z = 0 plane."""
    return Part(quad(T_world_board[:3, 3], T_world_board[:3, 0], T_world_board[:3, 1], *size_m),
                instance, reflectance)


def checkerboard_corners(cb) -> tuple[list[str], np.ndarray]:
    """Inner-corner ids and board-frame coordinates (K, 3) [m] of a :class:`simbench.scene.CheckerboardSpec`.

    Corner ``r * cols + c`` at ``((c - (cols - 1) / 2) * square_m, (r - (rows - 1) / 2) * square_m, 0)``:
    the corner grid centred on the board origin.
    """
    r, c = np.divmod(np.arange(cb.cols * cb.rows), cb.cols)
    pts = np.stack([(c - (cb.cols - 1) / 2) * cb.square_m, (r - (cb.rows - 1) / 2) * cb.square_m,
                    np.zeros(len(r))], axis=1)
    return [str(k) for k in range(cb.cols * cb.rows)], pts


def checkerboard_outline(cb) -> np.ndarray:
    """The four outer corners (4, 3) of the board (squares and border), board frame [m]."""
    hw = 0.5 * (cb.cols + 1) * cb.square_m + cb.margin_m
    hh = 0.5 * (cb.rows + 1) * cb.square_m + cb.margin_m
    return np.array([[-hw, -hh, 0.0], [hw, -hh, 0.0], [hw, hh, 0.0], [-hw, hh, 0.0]])


def checkerboard_parts(T_world_board: np.ndarray, cb, instance: int) -> list[Part]:
    """A printed chessboard in the board's z = 0 plane: one part a square, four for the light border.

    The renderer draws reflectance per part (as the two-tone track-line plate), so each square is
    its own quad of ``dark_reflectance`` or ``light_reflectance``; square (i, j) (i across, j down
    the board's y) is dark when i + j is even.
    """
    R, o = T_world_board[:3, :3], T_world_board[:3, 3]
    ex, ey = R[:, 0], R[:, 1]
    sq, m = cb.square_m, cb.margin_m
    parts = []
    for j in range(cb.rows + 1):
        for i in range(cb.cols + 1):
            c = o + ((i - cb.cols / 2) * sq) * ex + ((j - cb.rows / 2) * sq) * ey
            refl = cb.dark_reflectance if (i + j) % 2 == 0 else cb.light_reflectance
            parts.append(Part(quad(c, ex, ey, sq, sq), instance, refl))
    if m > 0:
        w, h = (cb.cols + 1) * sq, (cb.rows + 1) * sq
        for sign in (-1, 1):  # top and bottom strips span the full width, left and right the squares' height
            parts.append(Part(quad(o + sign * (h / 2 + m / 2) * ey, ex, ey, w + 2 * m, m), instance,
                              cb.light_reflectance))
            parts.append(Part(quad(o + sign * (w / 2 + m / 2) * ex, ex, ey, m, h), instance, cb.light_reflectance))
    return parts

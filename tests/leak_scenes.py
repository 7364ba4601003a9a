"""The leak scenes live in the package (vbct/leak_scenes.py) since ``vbct report`` measures them too; the tests
keep importing them from here."""

from vbct.leak_scenes import (
    FLOOR_HALF,
    GROUND_HALF,
    MARGIN_VOXELS,
    ROOM_HALF,
    ROOM_HEIGHT,
    ROOM_WALL,
    SUN_IRRADIANCE,
    SUNLIT_GROUND,
    WALL_HEIGHT,
    _Turned,
    clipmap_extent_holding,
    lattice_voxel,
    room_bounds,
    sealed_room,
    thin_wall,
    thin_wall_extent,
    yaw_matrix,
)

__all__ = ["FLOOR_HALF", "GROUND_HALF", "MARGIN_VOXELS", "ROOM_HALF", "ROOM_HEIGHT", "ROOM_WALL", "SUNLIT_GROUND",
           "SUN_IRRADIANCE", "WALL_HEIGHT", "_Turned", "clipmap_extent_holding", "lattice_voxel", "room_bounds",
           "sealed_room", "thin_wall", "thin_wall_extent", "yaw_matrix"]

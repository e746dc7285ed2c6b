"""ctypes mirrors of the public structs of include/hemosph/*.h (version 1.0.0) and the prototypes of the
functions this package calls.

Each mirror copies its C struct field for field, in order: ctypes lays them out as the C compiler does,
and tests/python/test_hemosph.py checks every offset and size against the ABI baseline
(tests/abi/layout.txt), so a mirror that drifts from the header fails there rather than reading garbage.
The getters take the size of the caller's struct (types.h: "the library reads or writes only that many
bytes"), which is what lets this 1.0.0 mirror work with any later 1.x library: we pass ctypes.sizeof of
the mirror, never the library's size.
"""

import ctypes
from ctypes import (POINTER, c_char_p, c_double, c_float, c_int, c_int32, c_size_t, c_uint8, c_uint32,
                    c_uint64, c_void_p)

# The header version this package mirrors (base.h: HSPH_VERSION_MAJOR / _NUMBER). A library of the same
# major and at least this number has every symbol and field used here.
VERSION_MAJOR = 1
VERSION_NUMBER = 10000

# base.h, hsph_result: pinned values.
RESULT_NAMES = {
    0: "HSPH_OK",
    1: "HSPH_ERROR_INVALID_ARGUMENT",
    2: "HSPH_ERROR_OUT_OF_MEMORY",
    3: "HSPH_ERROR_IO",
    4: "HSPH_ERROR_PARSE",
    5: "HSPH_ERROR_UNSTABLE",
    6: "HSPH_ERROR_LIMIT",
    7: "HSPH_ERROR_STATE",
    8: "HSPH_ERROR_NOT_FOUND",
    9: "HSPH_ERROR_UNSUPPORTED",
}
OK = 0
ERROR_INVALID_ARGUMENT = 1
ERROR_IO = 3
ERROR_STATE = 7

ALL_PHASES = 0xFFFFFFFF      # sources.h, HSPH_ALL_PHASES
TOOL_SHAPES = {"sphere": 0, "capsule": 1, "box": 2}   # host.h, hsph_tool_shape
SOLVERS = {0: "wcsph", 1: "dfsph"}                     # types.h, hsph_solver
DT_LIMITS = {0: "fixed", 1: "cfl", 2: "force", 3: "viscous", 4: "max", 5: "target", 6: "capillary"}


class WorldDef(ctypes.Structure):
    """types.h, hsph_world_def (read-only here: a scene's definition)."""
    _fields_ = [
        ("struct_size", c_uint32), ("internal_cookie", c_uint32),
        ("gravity", c_float * 3), ("domain_min", c_float * 3), ("domain_max", c_float * 3),
        ("rest_density", c_float), ("stiffness", c_float), ("viscosity", c_float), ("spacing", c_float),
        ("support", c_float), ("cfl", c_float), ("max_dt", c_float),
        ("clamp_negative_pressure", c_int32), ("density_kernel", c_int32), ("pressure_form", c_int32),
        ("gradient_correction", c_int32), ("num_threads", c_int32), ("max_particles", c_uint32),
        ("surface_tension", c_float), ("surface_tension_model", c_int32), ("surface_threshold", c_float),
        ("on_instability", c_int32), ("max_memory_mib", c_uint32), ("solver", c_int32),
        ("density_tolerance", c_float), ("divergence_tolerance", c_float),
        ("max_solver_iterations", c_uint32), ("step_budget_ms", c_float),
    ]


class ParticleView(ctypes.Structure):
    """types.h, hsph_particle_view."""
    _fields_ = [
        ("count", c_size_t),
        ("x", POINTER(c_float)), ("y", POINTER(c_float)), ("z", POINTER(c_float)),
        ("vx", POINTER(c_float)), ("vy", POINTER(c_float)), ("vz", POINTER(c_float)),
        ("density", POINTER(c_float)), ("pressure", POINTER(c_float)),
        ("id", POINTER(c_uint32)), ("phase", POINTER(c_uint8)),
    ]


class StepStats(ctypes.Structure):
    """types.h, hsph_step_stats."""
    _fields_ = [
        ("step", c_uint64), ("time", c_double), ("dt", c_double), ("dt_limit", c_int32),
        ("particles", c_uint32), ("rho_mean", c_float), ("rho_min", c_float), ("rho_max", c_float),
        ("v_max", c_float), ("neighbours_mean", c_float), ("wall_clamps", c_uint32),
        ("mass", c_double), ("e_kin", c_double), ("e_pot", c_double), ("e_int", c_double),
        ("wall_ms", c_double), ("grid_ms", c_double), ("density_ms", c_double), ("forces_ms", c_double),
        ("integrate_ms", c_double), ("gradient_scale", c_float), ("fem_ms", c_double),
        ("coupling_ms", c_double), ("sources_ms", c_double), ("recovered_removed", c_uint32),
        ("recovered_clamped", c_uint32), ("recovered_meshes", c_uint32), ("density_iterations", c_uint32),
        ("density_error_mean", c_float), ("density_error_max", c_float),
        ("divergence_iterations", c_uint32), ("divergence_error_mean", c_float),
        ("divergence_error_max", c_float), ("solver_capped", c_uint32), ("surface_contacts", c_uint32),
    ]


class WorldInfo(ctypes.Structure):
    """types.h, hsph_world_info."""
    _fields_ = [
        ("particles", c_uint32), ("particle_mass", c_float), ("spacing", c_float), ("support", c_float),
        ("sound_speed", c_float), ("expected_neighbours", c_float), ("dt_cfl_at_rest", c_double),
        ("dt_viscous", c_double), ("max_dt", c_double), ("time", c_double), ("steps", c_uint64),
        ("domain_min", c_float * 3), ("domain_max", c_float * 3), ("memory_bytes", c_uint64),
        ("recovered_particles", c_uint64), ("solver", c_int32),
    ]


class FailureInfo(ctypes.Structure):
    """types.h, hsph_failure_info."""
    _fields_ = [
        ("result", c_int32), ("kind", c_int32), ("step", c_uint64), ("time", c_double),
        ("particle_id", c_uint32), ("mesh_index", c_int32), ("element", c_uint32), ("node", c_uint32),
        ("position", c_float * 3), ("value", c_float), ("count", c_uint32), ("recovered", c_int32),
    ]


class RunSettings(ctypes.Structure):
    """scene.h, hsph_run_settings."""
    _fields_ = [("end_time", c_double), ("dt", c_double)]


class SceneLimits(ctypes.Structure):
    """scene.h, hsph_scene_limits."""
    _fields_ = [
        ("struct_size", c_uint32), ("internal_cookie", c_uint32), ("max_particles", c_uint32),
        ("max_memory_mib", c_uint32), ("max_mesh_nodes", c_uint32), ("max_mesh_tets", c_uint32),
        ("allow_plugins", c_int32),
    ]


class _Id(ctypes.Structure):
    # id.h: every kind has this layout; the kinds are distinct types in C, and so here.
    _fields_ = [("index", c_uint32), ("generation", c_uint32)]


class ToolId(_Id):
    """id.h, hsph_tool_id."""


class SuctionId(_Id):
    """id.h, hsph_suction_id."""


class ToolDef(ctypes.Structure):
    """host.h, hsph_tool_def."""
    _fields_ = [
        ("struct_size", c_uint32), ("internal_cookie", c_uint32), ("shape", c_int32), ("radius", c_float),
        ("half_length", c_float), ("half_extents", c_float * 3), ("position", c_float * 3),
        ("orientation", c_float * 4), ("stiffness", c_float),
    ]


class ToolFeedback(ctypes.Structure):
    """host.h, hsph_tool_feedback."""
    _fields_ = [("force", c_double * 3), ("torque", c_double * 3), ("time", c_double), ("step", c_uint64)]


class SinkStats(ctypes.Structure):
    """sources.h, hsph_sink_stats."""
    _fields_ = [
        ("removed_particles", c_uint64), ("removed_volume", c_double), ("last_step_particles", c_uint64),
        ("last_step_volume", c_double), ("force", c_double * 3), ("drawn_particles", c_uint32),
        ("carry_volume", c_double), ("position", c_float * 3), ("velocity", c_float * 3),
    ]


class VolumeStats(ctypes.Structure):
    """sources.h, hsph_volume_stats."""
    _fields_ = [
        ("initial_particles", c_uint64), ("emitted_particles", c_uint64), ("outlet_particles", c_uint64),
        ("suction_particles", c_uint64), ("host_removed_particles", c_uint64),
        ("present_particles", c_uint64), ("particle_volume", c_double), ("initial_volume", c_double),
        ("emitted_volume", c_double), ("outlet_volume", c_double), ("suction_volume", c_double),
        ("host_removed_volume", c_double), ("present_volume", c_double), ("unstable_particles", c_uint64),
        ("unstable_volume", c_double),
    ]


# The C names of the mirrors, for the layout check against tests/abi/layout.txt.
MIRRORS = {
    "hsph_world_def": WorldDef, "hsph_particle_view": ParticleView, "hsph_step_stats": StepStats,
    "hsph_world_info": WorldInfo, "hsph_failure_info": FailureInfo, "hsph_run_settings": RunSettings,
    "hsph_scene_limits": SceneLimits, "hsph_tool_id": ToolId, "hsph_suction_id": SuctionId,
    "hsph_tool_def": ToolDef, "hsph_tool_feedback": ToolFeedback, "hsph_sink_stats": SinkStats,
    "hsph_volume_stats": VolumeStats,
}

_world = c_void_p    # hsph_world * (opaque)
_scene = c_void_p    # hsph_scene * (opaque)
_result = c_int      # hsph_result (a C enum: int)

# name: (restype, argtypes). Only what the package calls; each is looked up when the library is loaded,
# so a library without one fails there, by name, and not in the middle of a study.
PROTOTYPES = {
    "hsph_version_number": (c_int, []),
    "hsph_version_string": (c_char_p, []),
    "hsph_result_string": (c_char_p, [_result]),
    "hsph_scene_load": (_result, [c_char_p, POINTER(_scene), c_char_p, c_size_t]),
    "hsph_scene_parse": (_result, [c_char_p, c_size_t, c_char_p, POINTER(_scene), c_char_p, c_size_t]),
    "hsph_scene_destroy": (None, [_scene]),
    "hsph_scene_world_def": (POINTER(WorldDef), [_scene]),
    "hsph_scene_get_run_settings": (_result, [_scene, POINTER(RunSettings), c_size_t]),
    "hsph_scene_block_count": (c_size_t, [_scene]),
    "hsph_scene_mesh_count": (c_size_t, [_scene]),
    "hsph_scene_limits_init": (None, [POINTER(SceneLimits), c_size_t]),
    "hsph_scene_create_world_limited": (_result, [_scene, POINTER(SceneLimits), POINTER(_world), c_char_p,
                                                  c_size_t]),
    "hsph_world_destroy": (None, [_world]),
    "hsph_world_last_error": (c_char_p, [_world]),
    "hsph_world_set_num_threads": (_result, [_world, c_int]),
    "hsph_world_get_particles": (_result, [_world, POINTER(ParticleView), c_size_t]),
    "hsph_world_step": (_result, [_world, c_double]),
    "hsph_world_step_toward": (_result, [_world, c_double]),
    "hsph_world_advance": (_result, [_world, c_double, c_uint32, POINTER(c_uint32)]),
    "hsph_world_time": (c_double, [_world]),
    "hsph_world_get_step_stats": (_result, [_world, POINTER(StepStats), c_size_t]),
    "hsph_world_get_info": (_result, [_world, POINTER(WorldInfo), c_size_t]),
    "hsph_world_get_failure": (_result, [_world, POINTER(FailureInfo), c_size_t]),
    "hsph_tool_def_init": (None, [POINTER(ToolDef), c_size_t]),
    "hsph_world_add_tool": (_result, [_world, POINTER(ToolDef), POINTER(ToolId)]),
    "hsph_tool_set_pose": (_result, [_world, ToolId, POINTER(c_float), POINTER(c_float), POINTER(c_float),
                                     POINTER(c_float)]),
    "hsph_tool_get_feedback": (_result, [_world, ToolId, POINTER(ToolFeedback), c_size_t]),
    "hsph_world_suction_at": (SuctionId, [_world, c_size_t]),
    "hsph_suction_get_stats": (_result, [_world, SuctionId, c_uint32, POINTER(SinkStats), c_size_t]),
    "hsph_world_get_volume_stats": (_result, [_world, c_uint32, POINTER(VolumeStats), c_size_t]),
}


def declare(lib):
    """Set restype and argtypes of every function of PROTOTYPES on the loaded CDLL `lib`; raises
    AttributeError naming the first symbol the library lacks."""
    for name, (restype, argtypes) in PROTOTYPES.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes

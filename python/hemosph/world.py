"""Worlds: step them and read particles, statistics and tool feedback as NumPy arrays."""

import ctypes
import functools
import threading
from dataclasses import dataclass

import numpy as np

from . import _abi
from ._library import HemosphError, library
from .scene import Scene, _struct_dict

# hsph_world_advance()'s cap on sub-steps when the caller gives none: far more than any frame takes,
# so that it only stops a run that has gone wrong (a step that shrank to nothing).
_DEFAULT_MAX_STEPS = 10_000_000


def _stats_dtype(struct):
    """The NumPy structured dtype of a ctypes mirror, with C's offsets and size: one row of it is the
    struct's bytes, so a history of steps is an array of the structs themselves."""
    names, formats, offsets = [], [], []
    for name, ctype in struct._fields_:
        field = getattr(struct, name)
        names.append(name)
        formats.append(np.dtype(ctype))
        offsets.append(field.offset)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": ctypes.sizeof(struct)})


#: dtype of World.run_until()'s history: one row per step, the fields of hsph_step_stats (types.h).
STEP_STATS_DTYPE = _stats_dtype(_abi.StepStats)


@dataclass(frozen=True)
class Particles:
    """A copy of the fluid particles (hsph_particle_view): the world may step on, these stay.

    Rows are in the library's order, which changes every step (it sorts by cell for locality); `id`
    follows a particle (World.particles(sort_by_id=True) returns them ordered by it)."""
    positions: np.ndarray    #: (n, 3) float32, m
    velocities: np.ndarray   #: (n, 3) float32, m/s
    density: np.ndarray      #: (n,) float32, kg/m^3, at the start of the last step
    pressure: np.ndarray     #: (n,) float32, Pa, at the start of the last step
    id: np.ndarray           #: (n,) uint32, stable identity
    phase: np.ndarray        #: (n,) uint8, 0 = the world's fluid

    def __len__(self):
        return len(self.id)


def _copy(pointer, count, dtype):
    if count == 0 or not pointer:
        return np.empty(0, dtype)
    return np.ctypeslib.as_array(pointer, shape=(count,)).astype(dtype, copy=True)


def _vec(values, n, what):
    if values is None:
        return None
    values = [float(v) for v in values]
    if len(values) != n:
        raise ValueError(f"{what}: expected {n} numbers, got {len(values)}")
    return (ctypes.c_float * n)(*values)


def _locked(method):
    # A world is not thread-safe (hemosph.h): two Python threads calling into one world at once could
    # crash the process. Each world's calls are serialised by its lock instead; different worlds
    # still step in parallel (ctypes releases the GIL during a call).
    @functools.wraps(method)
    def call(self, *args, **kwargs):
        with self._lock:
            return method(self, *args, **kwargs)
    return call


class World:
    """A simulation world (hemosph.h: hsph_world). Make one with World.from_scene() or
    Scene.create_world(); free it with close() or a `with` block.

    Every failing call raises HemosphError with the world's hsph_world_last_error() message. The C world
    is not thread-safe (hemosph.h); this one serialises the calls made on it (and its tools) by a lock.
    """

    def __init__(self, handle, name="<world>"):
        self._handle = handle
        self.name = name
        self._lib = library()
        self._lock = threading.RLock()

    @classmethod
    def from_scene(cls, path, overrides=None, num_threads=None, **limits):
        """Parse the scene file `path` (with `overrides`, Scene.load()) and build its world; the scene
        is freed again. `num_threads` overrides the scene's thread count (results do not depend on it).
        `limits`: max_particles, max_memory_mib, allow_plugins as in Scene.create_world()."""
        if isinstance(path, Scene) and overrides:
            raise ValueError("overrides apply to a scene file's text: pass a path, or parse the Scene with them")
        scene = path if isinstance(path, Scene) else Scene.load(path, overrides)
        try:
            world = scene.create_world(**limits)
        finally:
            if scene is not path:
                scene.close()
        if num_threads is not None:
            try:
                world.set_num_threads(num_threads)
            except BaseException:
                world.close()
                raise
        return world

    # -- errors and life cycle ------------------------------------------------------------------------

    def _live(self):
        if not self._handle:
            raise HemosphError(_abi.ERROR_STATE, f"world of {self.name} is closed")
        return self._handle

    def _check(self, result, function):
        if result != _abi.OK:
            detail = self._lib.hsph_world_last_error(self._handle).decode(errors="replace")
            if not detail:
                detail = self._lib.hsph_result_string(result).decode()
            raise HemosphError(result, detail, function)

    @property
    @_locked
    def last_error(self):
        """hsph_world_last_error(): detail of the world's last error, "" if none."""
        return self._lib.hsph_world_last_error(self._live()).decode(errors="replace")

    @_locked
    def close(self):
        """Destroy the world (hsph_world_destroy()); closing twice is a no-op."""
        if self._handle:
            self._lib.hsph_world_destroy(self._handle)
            self._handle = None

    @property
    def closed(self):
        return not self._handle

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass    # at interpreter shutdown the library may be gone already

    @_locked
    def set_num_threads(self, num_threads):
        """Threads of later steps (0: OMP_NUM_THREADS or the cores); results are bitwise the same."""
        self._check(self._lib.hsph_world_set_num_threads(self._live(), int(num_threads)),
                    "hsph_world_set_num_threads")

    # -- stepping -------------------------------------------------------------------------------------

    @_locked
    def step(self, dt=None):
        """One step of `dt` seconds, or an adaptive one (None: HSPH_DT_AUTO). Returns step_stats()."""
        self._check(self._lib.hsph_world_step(self._live(), 0.0 if dt is None else float(dt)), "hsph_world_step")
        return self.step_stats()

    @_locked
    def step_toward(self, end_time):
        """One adaptive step toward the simulated time `end_time` (s), landing exactly on it at the end
        (hsph_world_step_toward()). Returns step_stats()."""
        self._check(self._lib.hsph_world_step_toward(self._live(), float(end_time)), "hsph_world_step_toward")
        return self.step_stats()

    @_locked
    def advance(self, duration, max_steps=_DEFAULT_MAX_STEPS):
        """Advance by `duration` seconds in adaptive sub-steps, the last one ending exactly on the target
        (hsph_world_advance()). Returns the number of steps taken."""
        steps = ctypes.c_uint32()
        self._check(self._lib.hsph_world_advance(self._live(), float(duration), int(max_steps), ctypes.byref(steps)),
                    "hsph_world_advance")
        return steps.value

    @_locked
    def run_until(self, end_time, callback=None):
        """Adaptive steps until the simulated time `end_time` (s), as `hemosph run` takes them
        (hsph_world_step_toward()). Returns the statistics of every step as a NumPy structured array
        (STEP_STATS_DTYPE: history["time"], history["v_max"], ...). `callback(world, stats)`, if given,
        is called after each step with its statistics (a dict); returning True stops the run early."""
        lib, handle = self._lib, self._live()
        rows = []
        raw = _abi.StepStats()
        while lib.hsph_world_time(handle) < end_time:
            self._check(lib.hsph_world_step_toward(handle, float(end_time)), "hsph_world_step_toward")
            self._check(lib.hsph_world_get_step_stats(handle, ctypes.byref(raw), ctypes.sizeof(raw)),
                        "hsph_world_get_step_stats")
            rows.append(bytes(raw))
            if callback is not None and callback(self, _struct_dict(raw)):
                break
        return np.frombuffer(b"".join(rows), dtype=STEP_STATS_DTYPE).copy()

    @property
    @_locked
    def time(self):
        """Simulated time, s."""
        return self._lib.hsph_world_time(self._live())

    # -- reading --------------------------------------------------------------------------------------

    @_locked
    def step_stats(self):
        """Statistics of the last step (hsph_step_stats, zeros before the first) as a dict."""
        raw = _abi.StepStats()
        self._check(self._lib.hsph_world_get_step_stats(self._live(), ctypes.byref(raw), ctypes.sizeof(raw)),
                    "hsph_world_get_step_stats")
        return _struct_dict(raw)

    @_locked
    def info(self):
        """Derived quantities (hsph_world_info: particle mass, sound speed, step limits, ...) as a dict."""
        raw = _abi.WorldInfo()
        self._check(self._lib.hsph_world_get_info(self._live(), ctypes.byref(raw), ctypes.sizeof(raw)),
                    "hsph_world_get_info")
        return _struct_dict(raw)

    @_locked
    def failure(self):
        """The last blow-up (hsph_failure_info) as a dict, or None when there was none."""
        raw = _abi.FailureInfo()
        r = self._lib.hsph_world_get_failure(self._live(), ctypes.byref(raw), ctypes.sizeof(raw))
        if r != _abi.OK:
            self._check(r, "hsph_world_get_failure")
        return _struct_dict(raw) if raw.kind != 0 else None

    @_locked
    def particles(self, sort_by_id=False):
        """A copy of the fluid particles (Particles); `sort_by_id` orders the rows by particle id."""
        view = _abi.ParticleView()
        self._check(self._lib.hsph_world_get_particles(self._live(), ctypes.byref(view), ctypes.sizeof(view)),
                    "hsph_world_get_particles")
        n = view.count
        pos = np.stack([_copy(view.x, n, np.float32), _copy(view.y, n, np.float32), _copy(view.z, n, np.float32)], 1)
        vel = np.stack([_copy(view.vx, n, np.float32), _copy(view.vy, n, np.float32),
                        _copy(view.vz, n, np.float32)], 1)
        p = Particles(pos, vel, _copy(view.density, n, np.float32), _copy(view.pressure, n, np.float32),
                      _copy(view.id, n, np.uint32), _copy(view.phase, n, np.uint8))
        if sort_by_id:
            order = np.argsort(p.id, kind="stable")
            p = Particles(p.positions[order], p.velocities[order], p.density[order], p.pressure[order],
                          p.id[order], p.phase[order])
        return p

    @_locked
    def volume_stats(self, phase=None):
        """Where the fluid of one phase (None: all) came from and went (hsph_volume_stats) as a dict."""
        raw = _abi.VolumeStats()
        self._check(self._lib.hsph_world_get_volume_stats(self._live(), _abi.ALL_PHASES if phase is None else phase,
                                                          ctypes.byref(raw), ctypes.sizeof(raw)),
                    "hsph_world_get_volume_stats")
        return _struct_dict(raw)

    # -- tools ----------------------------------------------------------------------------------------

    @_locked
    def add_tool(self, shape="sphere", position=(0.0, 0.0, 0.0), radius=None, half_length=None,
                 half_extents=None, orientation=None, stiffness=None):
        """Add a rigid tool (host.h: hsph_world_add_tool()) and return it as a Tool. `shape` is "sphere"
        (radius), "capsule" (radius, half_length along its local x) or "box" (half_extents); lengths in
        m, `orientation` a unit quaternion (x, y, z, w). Unset values keep hsph_tool_def_init()'s."""
        if shape not in _abi.TOOL_SHAPES:
            raise ValueError(f"tool shape {shape!r}: expected one of {', '.join(_abi.TOOL_SHAPES)}")
        d = _abi.ToolDef()
        self._lib.hsph_tool_def_init(ctypes.byref(d), ctypes.sizeof(d))
        d.shape = _abi.TOOL_SHAPES[shape]
        d.position[:] = list(_vec(position, 3, "position"))
        if radius is not None:
            d.radius = radius
        if half_length is not None:
            d.half_length = half_length
        if half_extents is not None:
            d.half_extents[:] = list(_vec(half_extents, 3, "half_extents"))
        if orientation is not None:
            d.orientation[:] = list(_vec(orientation, 4, "orientation"))
        if stiffness is not None:
            d.stiffness = stiffness
        tool = _abi.ToolId()
        self._check(self._lib.hsph_world_add_tool(self._live(), ctypes.byref(d), ctypes.byref(tool)),
                    "hsph_world_add_tool")
        return Tool(self, tool)

    @_locked
    def suction_tools(self):
        """The world's suction tools (a scene's [suction NAME] sections, in file order), as Suction."""
        out = []
        while True:
            sid = self._lib.hsph_world_suction_at(self._live(), len(out))
            if sid.index == 0:
                return out
            out.append(Suction(self, sid))


class Tool:
    """A rigid tool of a world (host.h), with force feedback."""

    def __init__(self, world, tool_id):
        self.world = world
        self.id = (tool_id.index, tool_id.generation)
        self._id = tool_id
        self._lock = world._lock   # its calls are calls on the world

    @_locked
    def set_pose(self, position, orientation=None, velocity=None, angular_velocity=None):
        """Pose (m, unit quaternion x y z w) and velocity (m/s, rad/s) during the next step."""
        w = self.world
        w._check(w._lib.hsph_tool_set_pose(w._live(), self._id, _vec(position, 3, "position"),
                                           _vec(orientation, 4, "orientation"), _vec(velocity, 3, "velocity"),
                                           _vec(angular_velocity, 3, "angular_velocity")), "hsph_tool_set_pose")

    @_locked
    def feedback(self):
        """Force (N) and torque (N m, about the tool's position) of the fluid on the tool in the last
        step, as {"force": array(3), "torque": array(3), "time": s, "step": n}."""
        w = self.world
        raw = _abi.ToolFeedback()
        w._check(w._lib.hsph_tool_get_feedback(w._live(), self._id, ctypes.byref(raw), ctypes.sizeof(raw)),
                 "hsph_tool_get_feedback")
        return {"force": np.array(raw.force[:]), "torque": np.array(raw.torque[:]), "time": raw.time,
                "step": raw.step}


class Suction:
    """A suction tool of a world (sources.h)."""

    def __init__(self, world, suction_id):
        self.world = world
        self.id = (suction_id.index, suction_id.generation)
        self._id = suction_id
        self._lock = world._lock   # its calls are calls on the world

    @_locked
    def stats(self, phase=None):
        """Counters of the tool (hsph_sink_stats) for one phase (None: all) as a dict; force, position
        and velocity as arrays."""
        w = self.world
        raw = _abi.SinkStats()
        w._check(w._lib.hsph_suction_get_stats(w._live(), self._id, _abi.ALL_PHASES if phase is None else phase,
                                               ctypes.byref(raw), ctypes.sizeof(raw)), "hsph_suction_get_stats")
        out = _struct_dict(raw)
        for k in ("force", "position", "velocity"):
            out[k] = np.array(out[k])
        return out

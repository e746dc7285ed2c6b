"""hemosph for Python: build worlds from scene files, step them, read particles, statistics and tool
feedback as NumPy arrays. ctypes over the public C ABI of libhemosph (include/hemosph/*.h); no
compiled extension. See python/README.md.

    import hemosph
    with hemosph.World.from_scene("scenes/dam_break.ini", {"fluid.viscosity": 0.05}) as world:
        history = world.run_until(0.1)
        p = world.particles()
        print(p.positions[:, 0].max(), history["v_max"].max())
"""

from ._library import HemosphError, LibraryError, load_library, version
from .scene import Scene, with_overrides, with_value
from .world import STEP_STATS_DTYPE, Particles, Suction, Tool, World

__all__ = ["HemosphError", "LibraryError", "load_library", "version", "Scene", "with_overrides", "with_value",
           "World", "Particles", "Tool", "Suction", "STEP_STATS_DTYPE"]

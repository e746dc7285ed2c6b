"""Scenes: parse a scene file (or its text, edited for a parameter sweep) and build worlds from it."""

import ctypes
import os

from . import _abi
from ._library import HemosphError, check, library

_ERROR_SIZE = 1024


def _format_value(value):
    # Scene values are text: numbers as Python writes them (repr of a float reads back to the same
    # double, and the parser rounds it to the float the C field holds), vectors as space-separated
    # numbers, booleans as the format's true/false.
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)) or (hasattr(value, "shape") and getattr(value, "ndim", 0) == 1):
        return " ".join(_format_value(v) for v in value)
    if hasattr(value, "item"):          # a NumPy scalar
        value = value.item()
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if any(c in text for c in "\r\n;#"):
        raise ValueError(f"scene value {text!r}: a value cannot hold a line break or a comment character")
    return text


def _section_of(stripped):
    """`[kind name]` with an optional comment after it -> "kind name" (inner spaces collapsed); else None."""
    if not stripped.startswith("["):
        return None
    end = stripped.find("]")
    if end < 0:
        return None
    return " ".join(stripped[1:end].split())


def _key_of(stripped):
    for i, c in enumerate(stripped):
        if c in "=:":
            return stripped[:i].strip()
    return None


def with_value(text, section, key, value):
    """The scene text `text` with `key = value` in its `[section]` (e.g. "fluid", "block water"), as
    tools/hemosph/bench_realtime.c sets the solver key: the library hands out a parsed scene read-only,
    so a sweep edits the text and parses that. Keeps the line numbers of the library's messages those of
    the file where it can: an existing key of the section is replaced on its own line; else the key
    takes the place of the section's first blank or comment-only line; else it goes right after the
    section's header (the lines below move down by one); a scene without the section gets it appended.
    """
    section = " ".join(section.split())
    line = f"{key} = {_format_value(value)}"
    lines = text.split("\n")
    # After a final line break split() gives an empty piece that is no line of the file.
    real = len(lines) - 1 if lines[-1] == "" else len(lines)
    current, header, blank, found = None, None, None, False
    for i, raw in enumerate(lines[:real]):
        stripped = raw.strip()
        name = _section_of(stripped)
        if name is not None:
            current = name
            if name == section and header is None:
                header = i
        elif current == section:
            if stripped == "" or stripped[0] in ";#":
                if blank is None:
                    blank = i
            elif _key_of(stripped) == key:
                lines[i] = line
                found = True
    if found:
        return "\n".join(lines)
    if blank is not None:
        lines[blank] = line
    elif header is not None:
        lines.insert(header + 1, line)
    else:
        lines[real:] = [f"[{section}]", line, ""]
    return "\n".join(lines)


def _split_override(name):
    # "fluid.viscosity" -> ("fluid", "viscosity"); "block water.max" -> ("block water", "max").
    if isinstance(name, tuple):
        return name
    section, dot, key = name.rpartition(".")
    if not dot or not section or not key:
        raise ValueError(f"override {name!r}: expected 'section.key', e.g. 'fluid.viscosity'")
    return section, key


def with_overrides(text, overrides):
    """`text` with each `"section.key": value` of `overrides` (a mapping) applied by with_value()."""
    for name, value in overrides.items():
        section, key = _split_override(name)
        text = with_value(text, section, key, value)
    return text


def _struct_dict(struct):
    out = {}
    for name, ctype in struct._fields_:
        v = getattr(struct, name)
        out[name] = list(v) if isinstance(v, ctypes.Array) else v
    return out


class Scene:
    """A parsed scene (scene.h: hsph_scene). Immutable; build any number of worlds from it.

    Close it with close() or a `with` block; a world made from it does not need the scene afterwards.
    """

    def __init__(self, handle, name):
        self._handle = handle
        self.name = name

    @classmethod
    def load(cls, path, overrides=None):
        """Parse the scene file `path`. With `overrides` ({"fluid.viscosity": 0.1, ...}) its text is
        edited first (with_overrides()) and parsed under the file's own name, so that messages and the
        paths the scene names relative to itself (plugins, meshes) stay the file's.
        Raises HemosphError (the message names the file, line and key)."""
        path = os.fspath(path)
        if not overrides:
            lib = library()
            handle = ctypes.c_void_p()
            error = ctypes.create_string_buffer(_ERROR_SIZE)
            r = lib.hsph_scene_load(path.encode(), ctypes.byref(handle), error, _ERROR_SIZE)
            check(r, "hsph_scene_load", lambda: error.value.decode(errors="replace"))
            return cls(handle, path)
        try:
            with open(path, "r", encoding="utf-8", newline="") as f:
                text = f.read()
        except OSError as e:
            raise HemosphError(_abi.ERROR_IO, f"{path}: cannot read: {e.strerror}", "Scene.load")
        return cls.parse(with_overrides(text, overrides), path)

    @classmethod
    def parse(cls, text, name="<scene>", overrides=None):
        """Parse scene text; `name` stands for the file in messages and for relative paths."""
        if overrides:
            text = with_overrides(text, overrides)
        lib = library()
        data = text.encode() if isinstance(text, str) else bytes(text)
        handle = ctypes.c_void_p()
        error = ctypes.create_string_buffer(_ERROR_SIZE)
        r = lib.hsph_scene_parse(data, len(data), os.fspath(name).encode(), ctypes.byref(handle), error,
                                 _ERROR_SIZE)
        check(r, "hsph_scene_parse", lambda: error.value.decode(errors="replace"))
        return cls(handle, os.fspath(name))

    def _live(self):
        if not self._handle:
            raise HemosphError(_abi.ERROR_STATE, f"scene {self.name} is closed")
        return self._handle

    @property
    def world_def(self):
        """The world definition the scene describes, as a dict of hsph_world_def's fields."""
        return _struct_dict(library().hsph_scene_world_def(self._live()).contents)

    @property
    def run_settings(self):
        """The [simulation] section's run settings: {"end_time": s, "dt": s or 0 for adaptive}."""
        s = _abi.RunSettings()
        check(library().hsph_scene_get_run_settings(self._live(), ctypes.byref(s), ctypes.sizeof(s)),
              "hsph_scene_get_run_settings", "cannot read the run settings")
        return {"end_time": s.end_time, "dt": s.dt}

    @property
    def block_count(self):
        return library().hsph_scene_block_count(self._live())

    @property
    def mesh_count(self):
        return library().hsph_scene_mesh_count(self._live())

    def create_world(self, max_particles=0, max_memory_mib=0, allow_plugins=True):
        """A new World from the scene (hsph_scene_create_world_limited(): 0 = no cap)."""
        from .world import World
        lib = library()
        limits = _abi.SceneLimits()
        lib.hsph_scene_limits_init(ctypes.byref(limits), ctypes.sizeof(limits))
        limits.max_particles = max_particles
        limits.max_memory_mib = max_memory_mib
        limits.allow_plugins = 1 if allow_plugins else 0
        handle = ctypes.c_void_p()
        error = ctypes.create_string_buffer(_ERROR_SIZE)
        r = lib.hsph_scene_create_world_limited(self._live(), ctypes.byref(limits), ctypes.byref(handle),
                                                error, _ERROR_SIZE)
        check(r, "hsph_scene_create_world", lambda: error.value.decode(errors="replace"))
        return World(handle, self.name)

    def close(self):
        """Free the scene (hsph_scene_destroy()); closing twice is a no-op."""
        if self._handle:
            library().hsph_scene_destroy(self._handle)
            self._handle = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass    # at interpreter shutdown the library may be gone already

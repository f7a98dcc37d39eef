"""Simulation helpers: the standalone MuJoCo scene the C++ sim bridge loads."""

__all__ = ["build_scene"]


def __getattr__(name):
    # Lazy so `python -m handoff_tools.sim.scene` does not import the module twice.
    if name == "build_scene":
        from handoff_tools.sim.scene import build_scene
        return build_scene
    raise AttributeError(name)

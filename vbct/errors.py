"""User-facing errors: one clear line, no traceback (the CLI prints ``str(error)``)."""


class VbctError(Exception):
    """An error caused by the user's input or machine, explained in one line."""


class SceneError(VbctError):
    """A scene file, mesh or texture is missing, corrupt or names something unknown."""


class CapabilityError(VbctError):
    """The OpenGL implementation lacks something a pass needs."""


class ShaderError(VbctError):
    """A GLSL file failed to compile or link; the message names the file and line."""



class MemoryBudgetError(VbctError):
    """An allocation would exceed the GPU memory budget (``--memory-budget``); checked before allocating."""

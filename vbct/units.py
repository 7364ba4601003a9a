"""One allocator for the texture units, image units and SSBO bindings a program uses while it is bound.

Every bind goes through a ``Units`` made for that program (``Units.for_program``): passes and structures ask for
the next free texture unit instead of hard-coding one, fixed bindings written in GLSL (``layout(binding = N)``)
are claimed so two users of one binding are caught, and every number is checked against the limits the
supported drivers expose (vbct.gl_limits.SUPPORTED_LIMITS), so what runs on llvmpipe also binds on a GPU.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from vbct.errors import CapabilityError

# GL 4.5 core minimums, used where the limits table does not name a value (GL 4.5 spec, table 23.53-23.67).
_SPEC_MINIMUMS = {"MAX_TEXTURE_IMAGE_UNITS": 16, "MAX_COMBINED_TEXTURE_IMAGE_UNITS": 80, "MAX_IMAGE_UNITS": 8,
                  "MAX_SHADER_STORAGE_BUFFER_BINDINGS": 8}


def limit(name: str) -> int:
    try:
        from vbct.gl_limits import SUPPORTED_LIMITS
    except ImportError:
        SUPPORTED_LIMITS = {}
    return int(SUPPORTED_LIMITS.get(name, _SPEC_MINIMUMS[name]))


@dataclass
class Units:
    """Unit numbers handed out for one program binding."""

    label: str = "program"
    textures: int = 0
    images: set[int] = field(default_factory=set)
    ssbos: set[int] = field(default_factory=set)

    @classmethod
    def for_program(cls, label: str = "program") -> Units:
        return cls(label)

    def texture(self) -> int:
        """The next free texture unit (a fragment or compute stage samples at most MAX_TEXTURE_IMAGE_UNITS)."""
        unit = self.textures
        if unit >= limit("MAX_TEXTURE_IMAGE_UNITS"):
            raise CapabilityError(f"{self.label}: needs more than {limit('MAX_TEXTURE_IMAGE_UNITS')} texture units, "
                                  "the most the supported drivers guarantee per stage")
        self.textures += 1
        # A sampler object left on this unit by an earlier program would override the filtering of whatever
        # texture is bound here next; users that want one bind it after this.
        _unbind_sampler(unit)
        return unit

    def image(self, binding: int) -> int:
        return self._claim(self.images, binding, "MAX_IMAGE_UNITS", "image unit")

    def ssbo(self, binding: int) -> int:
        return self._claim(self.ssbos, binding, "MAX_SHADER_STORAGE_BUFFER_BINDINGS", "shader storage binding")

    def _claim(self, taken: set[int], binding: int, limit_name: str, what: str) -> int:
        if not 0 <= binding < limit(limit_name):
            raise CapabilityError(f"{self.label}: {what} {binding} is outside the {limit(limit_name)} that the "
                                  "supported drivers guarantee")
        if binding in taken:
            raise CapabilityError(f"{self.label}: {what} {binding} is claimed twice")
        taken.add(binding)
        return binding


def _unbind_sampler(unit: int) -> None:
    import ctypes

    from vbct.gl_raw import raw_gl

    raw_gl().glBindSampler(ctypes.c_uint(unit), ctypes.c_uint(0))

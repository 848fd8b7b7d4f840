"""``Params``: the model parameters (``epi_params``) as a dict-like object, by name."""

from __future__ import annotations

import ctypes
from typing import Any, Dict, Iterator, List, Mapping, Optional, Tuple, Union

from . import _lib
from ._lib import Error


def names() -> List[str]:
    """Every parameter name, in the library's order (``epi_params_count`` / ``epi_params_name``)."""
    lib = _lib.lib()
    out = []
    for i in range(lib.epi_params_count()):
        n = lib.epi_params_name(i)
        if n is None:
            break
        out.append(n.decode())
    return out


class Params:
    """Model parameters, initialised to the paper's values (``epi_params_default``).

    Behaves like a dict whose keys are fixed: ``p["beta"]``, ``p["beta"] = 0.0``, ``"dt" in p``,
    ``list(p)``, ``dict(p)``, ``p.update(k=10)``. Values are set through ``epi_params_set``, so an unknown
    name, a non-finite value or one outside the parameter's domain raises :class:`epithelium.Error` with
    the library's message and leaves the parameters unchanged.

    ``Params(beta=0.0)``, ``Params({"k": 10.0})`` and ``Params(other_params)`` start from the defaults and
    apply the given values.
    """

    __slots__ = ("_raw",)

    def __init__(self, values: Union[None, "Params", Mapping[str, float]] = None, **kwargs: float):
        self._raw = _lib._Params()
        _lib.lib().epi_params_default(ctypes.byref(self._raw))
        if isinstance(values, Params):
            ctypes.memmove(ctypes.byref(self._raw), ctypes.byref(values._raw), ctypes.sizeof(self._raw))
        elif values is not None:
            self.update(values)
        self.update(kwargs)

    # -- dict protocol ----------------------------------------------------------------------------------

    def __getitem__(self, name: str) -> float:
        v = ctypes.c_double()
        _lib.check(_lib.lib().epi_params_get(ctypes.byref(self._raw), _encode(name), ctypes.byref(v)))
        return v.value

    def __setitem__(self, name: str, value: float) -> None:
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise _lib.invalid(f"Params: parameter `{name}` = {value!r} is not a number") from None
        _lib.check(_lib.lib().epi_params_set(ctypes.byref(self._raw), _encode(name), x))

    def __delitem__(self, name: str) -> None:
        raise TypeError("Params has a fixed set of names: parameters cannot be deleted")

    def __iter__(self) -> Iterator[str]:
        return iter(names())

    def __len__(self) -> int:
        return int(_lib.lib().epi_params_count())

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in names()

    def keys(self) -> List[str]:
        return names()

    def values(self) -> List[float]:
        return [self[n] for n in names()]

    def items(self) -> List[Tuple[str, float]]:
        return [(n, self[n]) for n in names()]

    def get(self, name: str, default: Any = None) -> Any:
        return self[name] if name in self else default

    def update(self, values: Union[None, Mapping[str, float]] = None, **kwargs: float) -> None:
        """Sets several parameters; stops at the first refused one (those before it stay set)."""
        pairs = list(values.items()) if values is not None else []
        for k, v in pairs + list(kwargs.items()):
            self[k] = v

    def to_dict(self) -> Dict[str, float]:
        return dict(self.items())

    def copy(self) -> "Params":
        return Params(self)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Params):
            return self.to_dict() == other.to_dict()
        if isinstance(other, Mapping):
            return self.to_dict() == dict(other)
        return NotImplemented

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.items())
        return f"Params({inner})"

    # -- for the tissue ---------------------------------------------------------------------------------

    def _ptr(self) -> "ctypes._Pointer[_lib._Params]":
        return ctypes.pointer(self._raw)


def as_params(params: Optional[Union[Params, Mapping[str, float]]]) -> Optional[Params]:
    """``None`` (library defaults), a :class:`Params`, or a mapping of overrides of the defaults."""
    if params is None or isinstance(params, Params):
        return params
    if isinstance(params, Mapping):
        return Params(params)
    raise _lib.invalid(f"`params` = {params!r} must be None, a Params or a mapping of names to values")


def _encode(name: object) -> bytes:
    if not isinstance(name, str):
        raise _lib.invalid(f"Params: the parameter name {name!r} is not a string")
    return name.encode()


__all__ = ["Params", "names", "Error"]

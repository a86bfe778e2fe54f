"""The register map, read from regmap.json and validated: the model that every consumer reads.

``regmap.json`` is the one source of the register map and of the protocol constants around it
(modes, the ack layout, error codes, core kinds, limits). Python reads it here
(:func:`regmap`); the other consumers (``rtl/pnlk_*.vh``, ``hls/pnlk_regs.h``, the tables in
``docs/protocol.md``) are written from this model by :mod:`pnlk.codegen` (``pnlk regmap
--write``). This module knows nothing of the core configurations, so the fixed-point model and
the configurations can both read the limits.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .errors import InputError

_JSON = Path(__file__).parent / "hw" / "regmap.json"


@dataclass(frozen=True)
class Field:
    name: str
    lsb: int
    msb: int
    access: str
    doc: str

    @property
    def width(self) -> int:
        return self.msb - self.lsb + 1

    @property
    def mask(self) -> int:
        return ((1 << self.width) - 1) << self.lsb

    def get(self, value: int) -> int:
        return (value & self.mask) >> self.lsb


@dataclass(frozen=True)
class Register:
    name: str
    offset: int
    access: str
    reset: str
    doc: str
    fields: tuple[Field, ...]
    count: int = 1
    stride: int = 4
    reset_doc: str = ""          # a reset value that depends on the build, in words

    def at(self, index: int = 0) -> int:
        """Byte offset of element ``index`` (arrays such as CFG_DIM)."""
        if not 0 <= index < self.count:
            raise IndexError(f"{self.name}[{index}]: index out of range 0..{self.count - 1}")
        return self.offset + index * self.stride

    def field(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"{self.name} has no field {name}")


@dataclass(frozen=True)
class ErrorCode:
    name: str
    code: int
    doc: str


@dataclass(frozen=True)
class Constant:
    """A named protocol value: a mode, a core kind or a limit."""

    name: str
    value: int
    doc: str


@dataclass(frozen=True)
class RegisterMap:
    protocol_version: tuple[int, int]
    core_id: int
    limits: tuple[Constant, ...]
    modes: tuple[Constant, ...]
    kinds: tuple[Constant, ...]
    ack_doc: str
    ack_fields: tuple[Field, ...]
    registers: tuple[Register, ...]
    errors: tuple[ErrorCode, ...]

    def __getitem__(self, name: str) -> Register:
        for r in self.registers:
            if r.name == name:
                return r
        raise KeyError(f"no register named {name}")

    def limit(self, name: str) -> int:
        return self.limit_entry(name).value

    def limit_entry(self, name: str) -> Constant:
        """The limit ``name`` with its doc."""
        return _lookup(self.limits, name, "limit")

    @property
    def addr_width(self) -> int:
        return self.limit("addr_width")

    @property
    def max_layers(self) -> int:
        return self.limit("max_layers")

    def mode(self, name: str) -> int:
        return _lookup(self.modes, name, "mode").value

    def kind_name(self, code: int) -> str:
        for k in self.kinds:
            if k.value == code:
                return k.doc
        return f"kind {code}"

    def ack_field(self, name: str) -> Field:
        return _lookup(self.ack_fields, name, "ack field")

    def error_name(self, code: int) -> str:
        e = self._error(code)
        return e.name if e else f"UNKNOWN({code})"

    def error_doc(self, code: int) -> str:
        e = self._error(code)
        return e.doc if e else "an error code this driver does not know"

    def _error(self, code: int) -> ErrorCode | None:
        return next((e for e in self.errors if e.code == code), None)

    def readonly_offsets(self) -> list[int]:
        return [r.at(i) for r in self.registers if r.access == "ro" for i in range(r.count)]


def _lookup(items, name: str, what: str):
    for item in items:
        if item.name == name:
            return item
    raise KeyError(f"no {what} named {name}")


def _bits(spec: str) -> tuple[int, int]:
    if ":" in spec:
        msb, lsb = (int(s) for s in spec.split(":"))
    else:
        msb = lsb = int(spec)
    return lsb, msb


#: Register and field access types (regmap.json's "access"), in the words docs/protocol.md uses.
ACCESS = {"rw": "R/W", "ro": "R", "rc": "R, clear on read", "w1s": "W1, self-clearing",
          "tow": "R, toggle on write"}
#: What the Verilog and C++ constants are declared as: error codes [3:0], kinds [7:0].
ERROR_CODE_BITS, KIND_BITS = 4, 8


@lru_cache(maxsize=1)
def regmap() -> RegisterMap:
    """The register map of ``regmap.json`` (parsed once, validated)."""
    return parse_regmap(json.loads(_JSON.read_text()))


def parse_regmap(raw: dict, source: str = "regmap.json") -> RegisterMap:
    """The :class:`RegisterMap` of a parsed regmap.json, after :func:`validate`; a malformed
    one raises :class:`~pnlk.errors.InputError` naming ``source`` and the entry."""
    try:
        rm = _parse(raw)
    except (KeyError, TypeError, ValueError) as e:
        raise InputError(f"{source}: malformed entry ({type(e).__name__}: {e})") from None
    problems = validate(rm)
    if problems:
        raise InputError(f"{source}: " + "; ".join(problems))
    return rm


def _parse(raw: dict) -> RegisterMap:
    regs = []
    for r in raw["registers"]:
        fields = tuple(
            Field(f["name"], *_bits(f["bits"]), f["access"], f["doc"]) for f in r["fields"]
        )
        regs.append(Register(r["name"], int(r["offset"], 16), r["access"], r["reset"], r["doc"],
                             fields, int(r.get("count", 1)), int(r.get("stride", 4)),
                             r.get("reset_doc", "")))
    major, minor = (int(v) for v in raw["protocol_version"].split("."))
    return RegisterMap(
        protocol_version=(major, minor), core_id=int(raw["core_id"], 16),
        limits=tuple(Constant(k, int(v["value"]), v["doc"]) for k, v in raw["limits"].items()),
        modes=tuple(Constant(m["name"], int(m["value"]), m["doc"]) for m in raw["modes"]),
        kinds=tuple(Constant(k["name"], int(k["code"]), k["doc"]) for k in raw["kinds"]),
        ack_doc=raw["ack"]["doc"],
        ack_fields=tuple(Field(f["name"], *_bits(f["bits"]), "ro", f["doc"])
                         for f in raw["ack"]["fields"]),
        registers=tuple(regs),
        errors=tuple(ErrorCode(e["name"], int(e["code"]), e["doc"]) for e in raw["errors"]),
    )


def validate(rm: RegisterMap) -> list[str]:
    """What is wrong with a register map, one line each (empty when it is sound): the limits
    the emitters need, registers inside the address window, word-aligned and apart, fields
    inside 32 bits and apart, known access types, and unique names and codes."""
    problems = [f"limit {name!r} is missing" for name in ("addr_width", "max_layers")
                if name not in {c.name for c in rm.limits}]
    if not 0 <= rm.core_id < 1 << 32:
        problems.append(f"core_id 0x{rm.core_id:X} does not fit 32 bits")
    problems += _duplicates("register", [r.name for r in rm.registers])
    problems += _register_problems(rm)
    problems += _field_problems("ack word", rm.ack_fields)
    problems += _duplicates("error name", [e.name for e in rm.errors])
    problems += _duplicates("error code", [e.code for e in rm.errors])
    problems += [f"error {e.name}: code {e.code} is outside 0..{(1 << ERROR_CODE_BITS) - 1}"
                 for e in rm.errors if not 0 <= e.code < 1 << ERROR_CODE_BITS]
    for what, items, bits in (("mode", rm.modes, 32), ("kind", rm.kinds, KIND_BITS)):
        problems += _duplicates(f"{what} name", [c.name for c in items])
        problems += _duplicates(f"{what} value", [c.value for c in items])
        problems += [f"{what} {c.name}: value {c.value} does not fit {bits} bits"
                     for c in items if not 0 <= c.value < 1 << bits]
    return problems


def _register_problems(rm: RegisterMap) -> list[str]:
    problems = []
    names = {c.name for c in rm.limits}
    window = 1 << rm.addr_width if "addr_width" in names else 1 << 32
    owner: dict[int, str] = {}      # byte offset of each register word -> the register's name
    for r in rm.registers:
        if r.access not in ("rw", "ro"):
            problems.append(f"register {r.name}: access {r.access!r} is not rw or ro")
        if r.reset != "build" and not _is_word(r.reset):
            problems.append(f"register {r.name}: reset {r.reset!r} is neither 'build' nor a "
                            "32-bit hex value")
        if r.count < 1 or (r.count > 1 and (r.stride < 4 or r.stride % 4)):
            problems.append(f"register {r.name}: count {r.count}, stride {r.stride} (a count "
                            "of at least 1, a stride of whole words)")
            continue
        for i in range(r.count):
            off, name = r.offset + i * r.stride, r.name if r.count == 1 else f"{r.name}[{i}]"
            if off % 4 or not 0 <= off < window:
                problems.append(f"register {name}: offset 0x{off:X} is not a word-aligned "
                                f"offset in the {window}-byte window")
            elif off in owner:
                problems.append(f"register {name}: offset 0x{off:X} is {owner[off]}'s too")
            owner.setdefault(off, name)
        problems += _field_problems(f"register {r.name}", r.fields)
    return problems


def _field_problems(where: str, fields: tuple[Field, ...]) -> list[str]:
    problems = _duplicates(f"{where}: field", [f.name for f in fields])
    used: dict[int, str] = {}       # bit -> the field that holds it
    for f in fields:
        if f.access not in ACCESS:
            problems.append(f"{where}: field {f.name}: access {f.access!r} is none of "
                            f"{', '.join(ACCESS)}")
        if not 0 <= f.lsb <= f.msb <= 31:
            problems.append(f"{where}: field {f.name}: bits {f.msb}:{f.lsb} are not inside 31:0")
            continue
        clash = sorted({used[b] for b in range(f.lsb, f.msb + 1) if b in used})
        if clash:
            problems.append(f"{where}: field {f.name} overlaps {', '.join(clash)}")
        used.update({b: f.name for b in range(f.lsb, f.msb + 1)})
    return problems


def _is_word(text: str) -> bool:
    """Whether ``text`` is a hex value (0x...) that fits 32 bits."""
    try:
        return text.startswith("0x") and 0 <= int(text, 16) < 1 << 32
    except ValueError:
        return False


def _duplicates(what: str, values: list) -> list[str]:
    seen, dup = set(), []
    for v in values:
        if v in seen and v not in dup:
            dup.append(v)
        seen.add(v)
    return [f"{what} {v!r} appears more than once" for v in dup]

"""Expand a gear's xacro source (``urdf/mlg.urdf.xacro``) into URDF text, in memory.

The bundled ``urdf/mlg.urdf`` is generated from the xacro by ``make urdf``: Table 1's numbers are
the xacro's args and every other number is an expression of them, so a design change is one
``name:=value`` (``xacro urdf/mlg.urdf.xacro l4:=0.3284``).  ``expand`` is the one place both the
generator and ``load_description`` go through, so the committed file and a fresh expansion are
the same text byte for byte.
"""
from __future__ import annotations

import math
import numbers
import os
import re
import xml.dom.minidom
import xml.parsers.expat
from dataclasses import dataclass

from .. import units
from ..errors import GearFileError, one_line
from .bundled import bundled_file, is_bundled

XACRO_SUFFIX = ".xacro"
_ARG = re.compile(r"<xacro:arg\s[^>]*>")
_ARG_UNIT = re.compile(r"<xacro:arg_unit\s[^>]*>")
_BOOLS = ("true", "false")
#: a number as xacro's args are written: decimal, no underscores, no nan/inf
_PLAIN_NUMBER = re.compile(r"^\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\s*$", re.ASCII)
_ATTR = re.compile(r"""(\w+)\s*=\s*(?:"([^"]*)"|'([^']*)')""")


def is_xacro(path: str | os.PathLike) -> bool:
    return os.fspath(path).endswith(XACRO_SUFFIX)


def declared_args(text: str) -> dict[str, str | None]:
    """The file's ``<xacro:arg>`` elements: name -> default text (None if it has none), in file order."""
    out = {}
    for m in _ARG.finditer(text):
        attrs = _attrs(m.group(0))
        if "name" in attrs:
            out[attrs["name"]] = attrs.get("default")
    return out


def _attrs(tag: str) -> dict[str, str]:
    return {a.group(1): a.group(2) if a.group(2) is not None else a.group(3) for a in _ATTR.finditer(tag)}


@dataclass(frozen=True)
class ArgDeclaration:
    """One ``<xacro:arg>`` of a gear's source, as the command line and the API read its values.

    ``kind``: "bool" (default true/false), "number" (default a number) or "text".  A number arg
    may declare (``<xacro:arg_unit arg unit [low] [high] [above]/>`` beside it) the ``unit`` a
    bare number means and its range: ``low <= value <= high``, ``value > above``, in that unit."""
    name: str
    default: str | None
    kind: str
    unit: str | None = None
    low: float | None = None
    high: float | None = None
    above: float | None = None

    def range_text(self) -> str:
        u = f" {self.unit}" if self.unit and self.unit != "1" else ""
        parts = []
        if self.above is not None:
            parts.append(f"> {self.above:g}{u}")
        if self.low is not None and self.high is not None:
            parts.append(f"{self.low:g}{u} to {self.high:g}{u}")
        elif self.low is not None:
            parts.append(f">= {self.low:g}{u}")
        elif self.high is not None:
            parts.append(f"<= {self.high:g}{u}")
        return ", ".join(parts)


def arg_declarations(text: str, path: str = "<xacro>") -> dict[str, ArgDeclaration]:
    """Every ``<xacro:arg>`` of the source ``text`` with its kind, declared unit and range, in
    file order.  A declaration naming an undeclared arg, an unknown unit or a range that is not
    a number is the file's error (GearFileError naming it)."""
    declared = {}
    for m in _ARG_UNIT.finditer(text):
        a = _attrs(m.group(0))
        name, unit = a.get("arg"), a.get("unit")
        if not name or not unit:
            raise GearFileError(f"{path}: <xacro:arg_unit> needs arg=\"NAME\" and unit=\"UNIT\": {m.group(0)}")
        if unit not in units.UNITS:
            raise GearFileError(f"{path}: <xacro:arg_unit arg=\"{name}\">: unknown unit '{unit}'")
        bounds = {}
        for key in ("low", "high", "above"):
            t = a.get(key)
            if t is None or t == "none":
                continue
            try:
                v, u = units.split_number(t)
            except units.UnitError:
                v, u = None, "?"
            if v is None or u:
                raise GearFileError(f"{path}: <xacro:arg_unit arg=\"{name}\">: {key}=\"{t}\" is not a number "
                                    f"(in {unit})")
            bounds[key] = v
        declared[name] = (unit, bounds)
    out = {}
    for name, default in declared_args(text).items():
        kind = ("bool" if (default or "").lower() in _BOOLS else
                "number" if _is_number(default) else "text")
        unit, bounds = declared.pop(name, (None, {}))
        if unit is not None and kind != "number":
            raise GearFileError(f"{path}: <xacro:arg_unit arg=\"{name}\">: the arg's default "
                                f"'{default}' is not a number")
        out[name] = ArgDeclaration(name, default, kind, unit, **bounds)
    if declared:
        raise GearFileError(f"{path}: <xacro:arg_unit> for undeclared arg(s) {', '.join(sorted(declared))}")
    return out


def _is_number(text: str | None) -> bool:
    """A plain decimal number as xacro and urdfdom read one (Python's float() also takes '1_0',
    'inf' and 'nan')."""
    return text is not None and _PLAIN_NUMBER.match(text) is not None


def normalize_arg(decl: ArgDeclaration, text, path: str = "<xacro>") -> str:
    """The value text xacro is given for ``decl``'s arg, from what a user wrote: the one strict
    reading of a value.

    - a bool arg takes true/false in any case, handed to xacro as ``true``/``false`` (xacro keeps
      any other text, which is truthy: 'FALSE' would build the true gear);
    - a number arg takes a finite decimal number (no '1_0', no nan/inf), with an optional unit of
      ``mlg_pin.units`` of the dimension its declaration names: a bare number is in the declared
      unit, a number with a unit is converted to it ('328.4mm' -> '0.3284' for an arg in m); an
      arg without a declared unit takes bare numbers only; the declared range is enforced;
    - a text arg takes any text.
    Raises GearFileError, one line naming the file, the arg and the value."""
    if not isinstance(text, (str, numbers.Real)) or isinstance(text, bool) and decl.kind != "bool":
        raise GearFileError(f"{path}: xacro arg {decl.name}: {type(text).__name__} {str(text)[:40]!r} is not "
                            f"a value (give text, e.g. '{decl.default}')")
    if isinstance(text, bool):
        text = "true" if text else "false"
    elif not isinstance(text, str):
        text = repr(float(text))             # a number from the API (numpy's too), at full precision
    value = text.strip()
    what = f"{path}: xacro arg {decl.name}:={value!r}"
    if decl.kind == "bool":
        if value.lower() not in _BOOLS:
            raise GearFileError(f"{what} is not true or false (default {decl.default})")
        return value.lower()
    if decl.kind == "text":
        return value
    unit = decl.unit
    try:
        number, written = units.split_number(value)
    except units.UnitError as exc:
        if "floating-point range" in str(exc):                   # 1e400
            raise GearFileError(f"{what} is out of the floating-point range") from None
        raise GearFileError(f"{what} is not a number (default {decl.default}"
                            f"{' ' + unit if unit and unit != '1' else ''})") from None
    if written:
        if unit is None:
            raise GearFileError(f"{what}: the file declares no unit for {decl.name}: give a bare number "
                                f"(default {decl.default})")
        try:
            same = units.si_unit(written) == units.si_unit(unit)
        except units.UnitError as exc:
            raise GearFileError(f"{what}: {exc}") from None
        if not same:
            raise GearFileError(f"{what}: {decl.name} is in {unit}, not {units.si_unit(written)}")
        number = units.from_si(units.to_si(number, written), unit)
        value = f"{number:.15g}"
    if not math.isfinite(number):
        raise GearFileError(f"{what} is out of the floating-point range")
    u = f" {unit}" if unit and unit != "1" else ""
    if ((decl.low is not None and number < decl.low) or (decl.high is not None and number > decl.high)
            or (decl.above is not None and not number > decl.above)):
        raise GearFileError(f"{what} is out of its range ({decl.range_text()}; {number:g}{u} given)")
    return value


def normalize_args(path: str | os.PathLike, args) -> dict[str, str]:
    """``args`` (name -> value) checked against the xacro file ``path`` and normalized
    (``normalize_arg``): what xacro is given, and what a result's provenance records."""
    path = os.fspath(path)
    if args is None:
        return {}
    if not isinstance(args, dict):
        raise GearFileError(f"{path}: xacro_args must be a dict of name -> value (e.g. {{'l4': '0.3284'}}), "
                            f"not a {type(args).__name__}")
    known = arg_declarations(read_source(path), path)
    out = {}
    for k, v in args.items():
        if not isinstance(k, str):
            raise GearFileError(f"{path}: xacro arg name {k!r} is not text")
        out[k.strip()] = v
    unknown = sorted(set(out) - set(known))
    if unknown:
        raise GearFileError(f"{path}: unknown xacro arg{'s' if len(unknown) > 1 else ''} "
                            f"{', '.join(unknown)} (the file declares: {', '.join(known)})")
    return {name: normalize_arg(known[name], value, path) for name, value in out.items()}


def read_source(path: str) -> str:
    """The text of the xacro file ``path``; GearFileError (one line naming it) if it cannot be
    read or is not UTF-8."""
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except OSError as exc:
        raise GearFileError(f"cannot read xacro '{path}': {exc.strerror}") from None
    except UnicodeDecodeError:
        raise GearFileError(f"{path}: not UTF-8 text; save the xacro as UTF-8") from None


def bundled_xacro() -> str:
    """Path of the bundled gear's xacro source: beside the bundled URDF it generates."""
    return bundled_file("mlg.urdf" + XACRO_SUFFIX)


def expand(path: str | os.PathLike, args: dict[str, str] | None = None) -> str:
    """URDF text of the xacro file ``path`` with ``args`` (name -> value text) set.

    Every value goes through ``normalize_arg`` (the one strict reading: booleans, numbers with
    units, declared ranges) before xacro sees it.  Raises GearFileError (one line, naming the
    file) on an unreadable file, an arg the file does not declare (xacro itself would ignore it
    silently: a typo would give the default gear), a bad value, or any xacro error."""
    import xacro  # imported here: only a .xacro source needs it

    path = os.fspath(path)
    args = normalize_args(path, args)
    try:
        # xacro adds the defaults to the mapping it is given: hand it a copy
        doc = xacro.process_file(path, mappings=dict(args))
    except xml.parsers.expat.ExpatError as exc:
        raise GearFileError(f"{path}: malformed XML ({exc})") from None
    except Exception as exc:  # xacro raises XacroException, and lets eval errors through it
        msg = one_line(exc)
        # xacro appends every enclosing expression; the innermost one (the first) is the cause
        head, sep, rest = msg.partition(" when evaluating expression ")
        inner = rest.split(" when evaluating expression ")[0]
        msg = head + (sep + inner if sep and not inner.startswith("'xacro.fatal(") else "")
        raise GearFileError(f"{path}: xacro error: {msg}") from None
    _replace_banner(doc, os.path.basename(path), args)
    return _pretty(doc)


_PARAMETER_ARG = re.compile(r"<mlg:parameter\s[^>]*>")


def parameter_args(text: str) -> dict[str, str]:
    """Parameter name -> xacro arg name, for each ``<mlg:parameter value="$(arg X)">`` of the
    source ``text``: the parameters that are one of its args, unchanged."""
    out = {}
    for m in _PARAMETER_ARG.finditer(text):
        a = _attrs(m.group(0))
        v = re.fullmatch(r"\s*\$\(arg\s+(\w+)\)\s*", a.get("value", ""))
        if a.get("name") and v:
            out[a["name"]] = v.group(1)
    return out


def source_of(description) -> tuple[str, dict[str, str]] | None:
    """(xacro path, args) a gear description was generated from: its own .xacro, or the bundled
    xacro for the bundled URDF; None for a URDF without a known source."""
    path = description.source_path
    if path and is_xacro(path):
        return path, dict(description.xacro_args)
    if path and is_bundled(path) and os.path.exists(bundled_xacro()):
        return bundled_xacro(), {}
    return None


def overrides_as_args(description, overrides: dict[str, float]) -> tuple[str, dict[str, str], dict[str, float]] | None:
    """Route the geometric parameters among ``overrides`` (name -> SI) that are xacro args of the
    gear's source to that source: (xacro path, args with them added, the other overrides), or None
    if there is none (or the gear has no xacro source).  ``--set l4=0.3284`` then builds the very
    gear ``--arg l4=0.3284`` builds, and is checked as it (``Gear.at`` builds the same mechanism
    from the file by moving its joint frames, with another zero pose: tests/test_units.py)."""
    geometric = set(getattr(description, "geometric_parameters", ()) or ())
    wanted = {n: v for n, v in overrides.items() if n in geometric}
    if not wanted:
        return None
    src = source_of(description)
    if src is None:
        return None
    path, args = src
    text = read_source(path)
    mapping, decls = parameter_args(text), arg_declarations(text, path)
    moved = {}
    for name, value in wanted.items():
        arg = mapping.get(name)
        if arg is None or arg in args:
            continue
        unit = decls[arg].unit or description.parameters[name].unit
        if units.UNITS[unit][1] != description.parameters[name].si_unit:
            continue                           # the arg is not the same quantity in another unit
        moved[arg] = f"{value / units.UNITS[unit][0]:.15g}"
    if not moved:
        return None
    return path, {**args, **moved}, {n: v for n, v in overrides.items() if n not in mapping or mapping[n] not in moved}


def echo_args(description) -> str:
    """The xacro args a gear was built with, each in its declared unit (``l4 = 0.3284 m,
    H_on_OB = false``), for the command line's echo; '' if none."""
    path, args = description.source_path, description.xacro_args
    if not args or not path or not is_xacro(path):
        return ""
    decls = arg_declarations(read_source(path), path)
    out = []
    for name, value in args.items():
        d = decls.get(name)
        unit = d.unit if d is not None and d.unit not in (None, "1") else ""
        out.append(f"{name} = {value}{' ' + unit if unit else ''}")
    return ", ".join(out)


def _pretty(doc) -> str:
    """The document as indented text, attributes in file order.  (xacro's own printer sorts them
    and is installed into minidom globally; we keep the source's order so the generated file
    reads like the source and a text edit of an attribute pair still finds it.)"""
    out = ['<?xml version="1.0" ?>\n']

    def text(data: str) -> str:
        return data.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")

    def write(node, indent: str) -> None:
        if node.nodeType == node.COMMENT_NODE:
            out.append(f"{indent}<!--{node.data}-->\n")
        elif node.nodeType == node.TEXT_NODE:
            if node.data.strip():
                out.append(f"{indent}{text(node.data.strip())}\n")
        elif node.nodeType == node.ELEMENT_NODE:
            # the parser lists namespace declarations first; the source writes them last
            ordered = sorted(node.attributes.values(), key=lambda a: a.name.startswith("xmlns"))
            attrs = "".join(f' {a.name}="{text(a.value).replace(chr(34), "&quot;")}"' for a in ordered)
            kids = [c for c in node.childNodes
                    if not (c.nodeType == c.TEXT_NODE and not c.data.strip())]
            if not kids:
                out.append(f"{indent}<{node.tagName}{attrs}/>\n")
            elif len(kids) == 1 and kids[0].nodeType == kids[0].TEXT_NODE:
                out.append(f"{indent}<{node.tagName}{attrs}>{text(kids[0].data)}</{node.tagName}>\n")
            elif len(kids) == 1 and kids[0].nodeType == kids[0].ELEMENT_NODE and not kids[0].childNodes:
                # <geometry><box .../></geometry>, <material ...><color .../></material>: one line
                out.append(f"{indent}<{node.tagName}{attrs}>")
                write(kids[0], "")
                out[-1] = out[-1].rstrip("\n") + f"</{node.tagName}>\n"
            else:
                out.append(f"{indent}<{node.tagName}{attrs}>\n")
                for c in kids:
                    write(c, indent + "  ")
                out.append(f"{indent}</{node.tagName}>\n")

    for child in doc.childNodes:
        write(child, "")
    return "".join(out)


def _replace_banner(doc, name: str, args: dict[str, str]) -> None:
    """xacro's banner quotes the path it was given; ours names the file only (the generated text
    must not depend on where the tree is checked out) and lists the args that were set."""
    first = doc.firstChild
    while first is not None and first.nodeType == first.COMMENT_NODE and (
            "autogenerated by xacro" in first.data or "EDITING THIS FILE" in first.data
            or set(first.data.strip()) <= {"="}):
        nxt = first.nextSibling
        doc.removeChild(first)
        first = nxt
    set_args = " ".join(f"{k}:={v}" for k, v in sorted(args.items()))
    lines = [f" Generated from {name} by xacro{' with ' + set_args if set_args else ''}: "
             f"edit the xacro and run `make urdf`, not this file. "]
    for line in lines:
        doc.insertBefore(xml.dom.minidom.Comment(line.replace("--", "-")), first)


def main(argv: list[str] | None = None) -> int:
    """``python -m mlg_pin.model.xacro_source SRC.xacro OUT.urdf [name:=value ...]`` (``make urdf``)."""
    import sys

    from ..files import write_text

    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 2:
        print("usage: python -m mlg_pin.model.xacro_source SRC.xacro OUT.urdf [name:=value ...]", file=sys.stderr)
        return 2
    args = {}
    for a in argv[2:]:
        name, sep, value = a.partition(":=")
        if not sep:
            print(f"error: '{a}' is not name:=value", file=sys.stderr)
            return 2
        args[name] = value
    try:
        write_text(argv[1], expand(argv[0], args))
    except GearFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

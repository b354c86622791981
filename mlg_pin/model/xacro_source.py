"""Expand a gear's xacro source (``urdf/mlg.urdf.xacro``) into URDF text, in memory.

The bundled ``urdf/mlg.urdf`` is generated from the xacro by ``make urdf``: Table 1's numbers are
the xacro's args and every other number is an expression of them, so a design change is one
``name:=value`` (``xacro urdf/mlg.urdf.xacro l4:=0.3284``).  ``expand`` is the one place both the
generator and ``load_description`` go through, so the committed file and a fresh expansion are
the same text byte for byte.
"""
from __future__ import annotations

import os
import re
import xml.dom.minidom
import xml.parsers.expat

from ..errors import GearFileError

XACRO_SUFFIX = ".xacro"
_ARG = re.compile(r"<xacro:arg\s[^>]*>")
_BOOLS = ("true", "false")
_ATTR = re.compile(r"""(\w+)\s*=\s*(?:"([^"]*)"|'([^']*)')""")


def is_xacro(path: str | os.PathLike) -> bool:
    return os.fspath(path).endswith(XACRO_SUFFIX)


def declared_args(text: str) -> dict[str, str | None]:
    """The file's ``<xacro:arg>`` elements: name -> default text (None if it has none), in file order."""
    out = {}
    for m in _ARG.finditer(text):
        attrs = {a.group(1): a.group(2) if a.group(2) is not None else a.group(3)
                 for a in _ATTR.finditer(m.group(0))}
        if "name" in attrs:
            out[attrs["name"]] = attrs.get("default")
    return out


def _is_number(text: str | None) -> bool:
    try:
        float(text)
    except (TypeError, ValueError):
        return False
    return True


def expand(path: str | os.PathLike, args: dict[str, str] | None = None) -> str:
    """URDF text of the xacro file ``path`` with ``args`` (name -> value text) set.

    Raises GearFileError (one line, naming the file) on an unreadable file, an arg the file does
    not declare (xacro itself would ignore it silently: a typo would give the default gear), or
    any xacro error."""
    import xacro  # imported here: only a .xacro source needs it

    path = os.fspath(path)
    args = {} if args is None else {str(k): str(v) for k, v in args.items()}
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as exc:
        raise GearFileError(f"cannot read xacro '{path}': {exc.strerror}") from None
    except UnicodeDecodeError:
        raise GearFileError(f"{path}: not UTF-8 text; save the xacro as UTF-8") from None
    known = declared_args(text)
    unknown = sorted(set(args) - set(known))
    if unknown:
        raise GearFileError(f"{path}: unknown xacro arg{'s' if len(unknown) > 1 else ''} "
                            f"{', '.join(unknown)} (the file declares: {', '.join(known)})")
    for name, value in args.items():
        # an arg whose default is a number takes a number: xacro would pass 'abc' on as text and
        # fail far from the cause, in some expression that uses it
        if _is_number(known[name]) and not _is_number(value):
            raise GearFileError(f"{path}: xacro arg {name}:={value!r} is not a number (default {known[name]})")
        if (known[name] or "").lower() in _BOOLS and value.lower() not in _BOOLS:
            raise GearFileError(f"{path}: xacro arg {name}:={value!r} is not true or false (default {known[name]})")
    try:
        # xacro adds the defaults to the mapping it is given: hand it a copy
        doc = xacro.process_file(path, mappings=dict(args))
    except xml.parsers.expat.ExpatError as exc:
        raise GearFileError(f"{path}: malformed XML ({exc})") from None
    except Exception as exc:  # xacro raises XacroException, and lets eval errors through it
        msg = " ".join(str(exc).split()) or type(exc).__name__
        # xacro appends every enclosing expression; the innermost one (the first) is the cause
        head, sep, rest = msg.partition(" when evaluating expression ")
        inner = rest.split(" when evaluating expression ")[0]
        msg = head + (sep + inner if sep and not inner.startswith("'xacro.fatal(") else "")
        raise GearFileError(f"{path}: xacro error: {msg}") from None
    _replace_banner(doc, os.path.basename(path), args)
    return _pretty(doc)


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

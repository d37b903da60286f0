"""The one place where names and text become C: identifiers, string literals and comments.

Every string that phsym writes into generated C goes through this module:

- :func:`c_string` -- a C string literal that denotes exactly the UTF-8 bytes of the text
  (quotes, backslashes, control characters, ``?`` (trigraphs) and non-ASCII are escaped);
- :func:`c_comment` -- text for the inside of a ``/* ... */`` comment: printable ASCII only,
  no ``*/``, ``/*``, ``??`` or line breaks (the rest is written as backslash escapes, so
  nothing is lost);
- :func:`identifier_problem` -- what is wrong with a name as a C identifier (None if nothing):
  the one rule every generator applies to the names it writes (prefixes, controller and output
  names, C locals named after symbols);
- :func:`check_c_identifier` -- a user-given prefix must already be a C identifier that is not
  a keyword or a reserved name; the error names the prefix;
- :func:`c_identifier` -- a derived name (a system or port name) made an identifier;
- :func:`unique_identifiers` -- several names made identifiers, refusing two names that
  become the same identifier.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

__all__ = [
    "C_KEYWORDS",
    "c_comment",
    "c_identifier",
    "c_string",
    "check_c_identifier",
    "identifier_problem",
    "unique_identifiers",
]

# C99 and C11 keywords (C23's are included: a generated name should not become one later)
C_KEYWORDS = frozenset(
    """auto break case char const continue default do double else enum extern float for goto if
    inline int long register restrict return short signed sizeof static struct switch typedef union
    unsigned void volatile while _Alignas _Alignof _Atomic _Bool _Complex _Generic _Imaginary
    _Noreturn _Static_assert _Thread_local alignas alignof bool constexpr false nullptr
    static_assert thread_local true typeof typeof_unqual""".split()
)
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_SIMPLE = {"\\": "\\\\", '"': '\\"', "?": "\\?", "\n": "\\n", "\t": "\\t", "\r": "\\r"}


def _error(message: str) -> Exception:
    from .casadi_export import ExportError  # casadi_export imports this module

    return ExportError(message)


def c_string(text: str) -> str:
    """``text`` as a C string literal (with its quotes) that denotes its UTF-8 bytes.

    Printable ASCII is kept except ``\\``, ``"`` and ``?`` (no trigraphs); everything else is
    a three-digit octal escape, which cannot run into the next character.

    Examples
    --------
    >>> print(c_string('q", "p"};'))
    "q\\", \\"p\\"};"
    >>> print(c_string("é\\n??="))
    "\\303\\251\\n\\?\\?="
    """
    if not isinstance(text, str):
        raise _error(f"a C string must be made from a str, found {text!r}")
    out = []
    for ch in text:
        if ch in _SIMPLE:
            out.append(_SIMPLE[ch])
        elif " " <= ch <= "~":
            out.append(ch)
        else:
            out.extend(f"\\{b:03o}" for b in ch.encode("utf-8", "surrogatepass"))
    return '"' + "".join(out) + '"'


def c_comment(text: str) -> str:
    """``text`` made safe inside a ``/* ... */`` comment (on one line), losing nothing.

    Backslashes, line breaks, other control characters and non-ASCII become Python-style
    escapes (``\\x5c``, ``\\n``, ``\\x07``, ``\\u00e9``); ``*/`` becomes ``*\\/``, ``/*``
    becomes ``/\\*`` and ``??`` becomes ``?\\?``. Every backslash in the result starts an
    escape, so the result never ends in one (a ``//`` comment cannot swallow the next line).

    Examples
    --------
    >>> print(c_comment("a */ b\\nc"))
    a *\\/ b\\nc
    """
    if not isinstance(text, str):
        raise _error(f"a C comment must be made from a str, found {text!r}")
    out = []
    for ch in text:
        if ch == "\\":
            out.append("\\x5c")  # not "\\\\": the text must not end in a backslash
        elif " " <= ch <= "~":
            out.append(ch)
        elif ch in "\n\t\r":
            out.append({"\n": "\\n", "\t": "\\t", "\r": "\\r"}[ch])
        elif ord(ch) < 0x100:
            out.append(f"\\x{ord(ch):02x}")
        elif ord(ch) < 0x10000:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(f"\\U{ord(ch):08x}")
    s = "".join(out).replace("*/", "*\\/")  # no "*/" is left, and the next step makes none
    s = s.replace("/*", "/\\*")
    return re.sub(r"\?(?=\?)", r"?\\", s)  # a backslash after every "?" that precedes a "?"


_CASADI_NAME = re.compile(r"[A-Za-z][A-Za-z0-9]*(_[A-Za-z0-9]+)*")


def identifier_problem(
    name: object, *, max_length: int | None = None, reserved: Iterable[str] = ()
) -> str | None:
    """What is wrong with ``name`` as a name phsym writes into C, or None if nothing.

    A name must be a C identifier, not a keyword, not start with ``_`` (reserved at file
    scope) and, as CasADi requires of function names, have no ``__`` and not end in ``_``.
    ``max_length`` bounds its length (C99 guarantees 63 significant characters of an internal
    identifier); ``reserved`` are further names the caller's generated code uses itself. The
    text completes a sentence that starts with the name.

    Examples
    --------
    >>> identifier_problem("robot_1") is None
    True
    >>> identifier_problem("int"), identifier_problem("a__b")
    ('is a C keyword', "cannot prefix CasADi function names (no '__', and no '_' at the end)")
    >>> identifier_problem("dt", reserved={"dt"})
    'clashes with a name of the generated C (rename it)'
    """
    if not isinstance(name, str):
        return f"is not a str but a {type(name).__name__}"
    if not _IDENT.fullmatch(name):
        return "is not a C identifier ([A-Za-z_][A-Za-z0-9_]*)"
    if name in C_KEYWORDS:
        return "is a C keyword"
    if name.startswith("_"):
        return "is reserved in C (names of functions that start with _ belong to the implementation)"
    if not _CASADI_NAME.fullmatch(name):
        return "cannot prefix CasADi function names (no '__', and no '_' at the end)"
    if max_length is not None and len(name) > max_length:
        return f"is longer than {max_length} characters (C99 guarantees {max_length} significant ones)"
    if name in set(reserved):
        return "clashes with a name of the generated C (rename it)"
    return None


def check_c_identifier(name: str, what: str = "prefix") -> str:
    """``name`` itself, if it can prefix the C functions phsym generates: a C identifier that
    is not a keyword, does not start with ``_`` (reserved at file scope) and, as CasADi
    requires of function names, has no ``__`` and does not end in ``_``.

    Raises
    ------
    ExportError
        Naming ``what`` and ``name`` and saying what is wrong.

    Examples
    --------
    >>> check_c_identifier("msd")
    'msd'
    >>> check_c_identifier("a b")
    Traceback (most recent call last):
    ...
    phsym.casadi_export.ExportError: prefix 'a b' is not a C identifier ([A-Za-z_][A-Za-z0-9_]*)
    """
    if not isinstance(name, str):
        raise _error(f"{what} must be a str, found {name!r}")
    problem = identifier_problem(name)
    if problem:
        raise _error(f"{what} {name!r} {problem}")
    return name


def c_identifier(name: str) -> str:
    """An identifier derived from ``name`` that :func:`check_c_identifier` accepts: every run of
    characters outside ``[A-Za-z0-9]`` becomes one ``_`` (none at the end), and ``m`` or
    ``m_`` is put in front of a name that would not start with a letter or would be a keyword.

    Examples
    --------
    >>> [c_identifier(s) for s in ("a.b", "a__b", "2dof", "int", "_X", "café", "x */ y", "")]
    ['a_b', 'a_b', 'm_2dof', 'm_int', 'm_X', 'caf', 'x_y', 'm']
    """
    out = re.sub(r"[^A-Za-z0-9]+", "_", name).rstrip("_")
    if out.startswith("_"):
        out = f"m{out}"
    elif not out or not out[0].isalpha() or out in C_KEYWORDS:
        out = f"m_{out}" if out else "m"
    return out


def unique_identifiers(names: Iterable[str], what: str) -> dict[str, str]:
    """``{name: c_identifier(name)}``, refusing two names that become the same identifier.

    Raises
    ------
    ExportError
        Naming every pair of ``what`` that collide.

    Examples
    --------
    >>> unique_identifiers(["a.b", "c"], "port")
    {'a.b': 'a_b', 'c': 'c'}
    >>> unique_identifiers(["a.b", "a_b"], "port")
    Traceback (most recent call last):
    ...
    phsym.casadi_export.ExportError: port 'a.b' and port 'a_b' both become the C identifier 'a_b'
    """
    out: dict[str, str] = {}
    seen: dict[str, str] = {}
    problems = []
    for name in names:
        ident = c_identifier(name)
        if ident in seen and seen[ident] != name:
            problems.append(
                f"{what} {seen[ident]!r} and {what} {name!r} both become the C identifier {ident!r}"
            )
        seen.setdefault(ident, name)
        out[name] = ident
    if problems:
        raise _error("; ".join(problems))
    return out

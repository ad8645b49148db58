"""The JavaScript of a Script node's url as tokens (the lexing GPAC's Script coder uses):
keywords, operators, identifiers, numbers, strings and booleans; comments are skipped."""

from __future__ import annotations

import re

from mp4fba.errors import Mp4fbaError

KEYWORDS = (
    "function",
    "if",
    "else",
    "for",
    "while",
    "return",
    "break",
    "continue",
    "new",
    "switch",
    "case",
    "default",
    "var",
)
OPERATORS = sorted(
    [
        "{",
        "}",
        "(",
        ")",
        "[",
        "]",
        ".",
        "!",
        "~",
        "++",
        "--",
        "*",
        "/",
        "%",
        "+",
        "-",
        "<<",
        ">>",
        ">>>",
        "<",
        "<=",
        ">",
        ">=",
        "==",
        "!=",
        "&",
        "^",
        "|",
        "&&",
        "||",
        "?",
        "=",
        "+=",
        "-=",
        "*=",
        "/=",
        "%=",
        "<<=",
        ">>=",
        ">>>=",
        "&=",
        "^=",
        "|=",
        ",",
        ";",
        ":",
    ],
    key=len,
    reverse=True,
)
VALUE_KINDS = ("identifier", "number", "string", "boolean")
PREFIXES = ("javascript:", "vrmlscript:", "ecmascript:", "mpeg4script:")


class Token:
    """One token: its kind (a keyword, an operator, or identifier/number/string/boolean)."""

    __slots__ = ("kind", "text")

    def __init__(self, kind: str, text: str) -> None:
        self.kind, self.text = kind, text

    def __repr__(self) -> str:
        return f"{self.kind}:{self.text}"


_NUMBER = re.compile(r"[0-9.][0-9a-fA-FxX.eE]*(?:(?<=[eE])-[0-9]+)?")


def tokens(text: str) -> list[Token]:
    """The tokens of a script (comments skipped), with GPAC's number and string rules."""
    found: list[Token] = []
    position = 0
    while position < len(text):
        char = text[position]
        if char in " \t\r\n":
            position += 1
        elif text.startswith("/*", position):
            end = text.find("*/", position + 2)
            if end < 0:
                raise Mp4fbaError("the script has a /* comment that does not end")
            position = end + 2
        elif char.isalpha() or char == "_":
            match = re.compile(r"[A-Za-z0-9_]+").match(text, position)
            assert match is not None
            word = match.group()
            kind = (
                word
                if word in KEYWORDS
                else ("boolean" if word.lower() in ("true", "false") else "identifier")
            )
            found.append(Token(kind, word))
            position = match.end()
        elif char.isdigit() or (char == "." and text[position + 1 : position + 2].isdigit()):
            match = _NUMBER.match(text, position)
            assert match is not None
            found.append(Token("number", match.group()))
            position = match.end()
        elif char in "'\"":
            end = text.find(char, position + 1)
            if end < 0:
                raise Mp4fbaError("the script has a string that does not end")
            found.append(Token("string", text[position + 1 : end]))
            position = end + 1
        else:
            operator = next((o for o in OPERATORS if text.startswith(o, position)), None)
            if text.startswith("===", position):
                raise Mp4fbaError("the script uses ===, which BIFS scripts cannot code")
            if operator is None:
                raise Mp4fbaError(f"the script has a symbol {char!r} BIFS scripts cannot code")
            found.append(Token(operator, operator))
            position += len(operator)
    return found


def script_text(url: str) -> str:
    """The script of a url item, without its `javascript:` (or similar) prefix."""
    for prefix in PREFIXES:
        if url[: len(prefix)].lower() == prefix:
            return url[len(prefix) :]
    return url


def script_tokens(url: str) -> tuple[tuple[str, str], ...] | str:
    """A comparable form of a script: its tokens without `;` (how statements are separated
    does not survive coding), or the text itself when it does not lex."""
    try:
        return tuple((t.kind, t.text) for t in tokens(script_text(url)) if t.kind != ";")
    except Mp4fbaError:
        return url

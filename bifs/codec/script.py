"""Script node coding: the interface declarations and the JavaScript of the url, coded token
by token as GPAC's encoder does (`script_enc.c`, the IM1 script coder; only GPAC is the
source, docs/decisions.md).

A script is a list of functions; a function is its name, its arguments and a statement
block; a statement has a 3-bit type; an expression a 6-bit type chosen by operator rank.
Identifiers are coded once by name, then by their index in the list of names met so far
(the interface field names come first). Numbers are integers (5-bit size + value) or
reals (4-bit characters), strings are zero-terminated.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from bifs.jstokens import VALUE_KINDS, Token, script_text, tokens
from mp4fba.bits import BitWriter, bits_for
from mp4fba.errors import Mp4fbaError

# statement types (3 bits) and expression types (6 bits)
ST_IF, ST_FOR, ST_WHILE, ST_RETURN, ST_COMPOUND, ST_BREAK, ST_CONTINUE, ST_SWITCH = range(8)
EXPRESSION_TYPES = (
    "curved",
    "negative",
    "!",
    "~",
    "++",
    "--",
    "post++",
    "post--",
    "?",
    "string",
    "number",
    "identifier",
    "call",
    "new",
    "member",
    "method",
    "index",
    "=",
    "+=",
    "-=",
    "*=",
    "/=",
    "%=",
    "&=",
    "|=",
    "^=",
    "<<=",
    ">>=",
    ">>>=",
    "==",
    "!=",
    "<",
    "<=",
    ">",
    ">=",
    "+",
    "-",
    "*",
    "/",
    "%",
    "&&",
    "||",
    "&",
    "|",
    "^",
    "<<",
    ">>",
    ">>>",
    "boolean",
    "var",
    "function",
)
ET = {name: code for code, name in enumerate(EXPRESSION_TYPES)}
# GPAC's operator ranks per expression type, and which ranks associate to the left
RANKS = (
    1,
    2,
    2,
    2,
    2,
    2,
    2,
    2,
    14,
    0,
    0,
    0,
    1,
    2,
    1,
    1,
    1,
    14,
    14,
    14,
    14,
    14,
    14,
    14,
    14,
    14,
    14,
    14,
    14,
    8,
    9,
    6,
    6,
    7,
    7,
    5,
    5,
    3,
    3,
    3,
    13,
    14,
    10,
    12,
    11,
    5,
    6,
    6,
    0,
    14,
    0,
)
LEFT_ASSOCIATIVE = (1, 1, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0)
BINARY = (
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
)
ASSIGNMENTS = ("=", "+=", "-=", "*=", "/=", "%=", "<<=", ">>=", ">>>=", "&=", "^=", "|=")


class ScriptEncoder:
    """Codes the functions of one script; `names` starts with the interface field names."""

    def __init__(self, out: BitWriter, names: list[str], text: str) -> None:
        self.out = out
        self.names = list(names)
        self.tokens = tokens(text)
        self.at = 0
        self.values: deque[str] = deque()  # texts of value tokens, in the order met
        self.emulating = False  # GPAC's first pass over a switch: nothing is written

    # -- token stream
    def peek(self) -> Token:
        if self.at >= len(self.tokens):
            return Token("eof", "")
        return self.tokens[self.at]

    def take(self, kind: str | None = None) -> Token:
        token = self.peek()
        if kind is not None and token.kind != kind:
            raise Mp4fbaError(
                f"the script has {token.text or 'its end'!r} where {kind!r} is expected"
            )
        self.at += 1
        return token

    # -- coding
    def write(self, value: int, bits: int) -> None:
        if not self.emulating:
            self.out.write(value, bits)

    def write_text(self, text: str) -> None:
        if not self.emulating:
            self.out.write_bytes(text.encode("utf-8") + b"\x00")

    def identifier(self, name: str) -> None:
        """received(1) index, or received(0) and the name (then known)."""
        if self.emulating:
            return
        if name in self.names:
            self.write(1, 1)
            self.write(self.names.index(name), (len(self.names) - 1).bit_length())
            return
        self.write(0, 1)
        self.names.append(name)
        self.write_text(name)

    def script(self) -> None:
        while self.peek().kind not in ("eof", "}"):
            self.write(1, 1)
            self.function()
        self.write(0, 1)

    def function(self) -> None:
        self.take("function")
        self.identifier(self.take("identifier").text)
        self.take("(")
        self.arguments()
        self.statement_block()

    def arguments(self) -> None:
        while True:
            token = self.take()
            if token.kind == ")":
                break
            if token.kind == ",":
                continue
            self.write(1, 1)
            self.identifier(token.text)
        self.write(0, 1)

    def statement_block(self) -> None:
        if self.peek().kind == "{":
            self.take()
            self.write(1, 1)
            while self.peek().kind != "}":
                if self.peek().kind == "eof":
                    raise Mp4fbaError("the script has a { block that does not end")
                self.write(1, 1)
                self.statement()
            self.take("}")
            self.write(0, 1)
        else:
            self.write(0, 1)
            self.statement()

    def statement(self) -> None:
        kind = self.peek().kind
        if kind == "if":
            self.write(ST_IF, 3)
            self.take()
            self.take("(")
            self.compound(self.expression_tokens())
            self.take(")")
            self.statement_block()
            if self.peek().kind == "else":
                self.take()
                self.write(1, 1)
                self.statement_block()
            else:
                self.write(0, 1)
        elif kind == "for":
            self.write(ST_FOR, 3)
            self.take()
            self.take("(")
            for end in (";", ";", ")"):
                self.optional_expression()
                self.take(end)
            self.statement_block()
        elif kind == "while":
            self.write(ST_WHILE, 3)
            self.take()
            self.take("(")
            self.compound(self.expression_tokens())
            self.take(")")
            self.statement_block()
        elif kind == "return":
            self.write(ST_RETURN, 3)
            self.take()
            if self.peek().kind == ";":
                self.write(0, 1)
            else:
                self.write(1, 1)
                self.compound(self.expression_tokens())
            self.take(";")
        elif kind in ("break", "continue"):
            self.write(ST_BREAK if kind == "break" else ST_CONTINUE, 3)
            self.take()
            if self.peek().kind == ";":
                self.take()
        elif kind == "switch":
            self.write(ST_SWITCH, 3)
            self.take()
            self.take("(")
            self.compound(self.expression_tokens())
            self.take(")")
            self.take("{")
            self.switch_body()
        else:
            self.write(ST_COMPOUND, 3)
            self.compound(self.expression_tokens())
            if self.peek().kind == ";":
                self.take()

    def switch_body(self) -> None:
        """caseNbBits(5) = 1 + the widest case value, then {value, block, hasMoreCases},
        hasDefault [block]: GPAC finds the width in a first pass that writes nothing."""
        start, emulating = self.at, self.emulating
        self.emulating = True
        widest = 0
        while self.peek().kind == "case":
            self.take()
            widest = max(widest, self.case_value(self.take("number").text, 0))
            self.take(":")
            self.case_block()
        self.at, self.emulating = start, emulating
        widest += 1
        self.write(widest, 5)
        while self.peek().kind == "case":
            self.take()
            self.case_value(self.take("number").text, widest)
            self.take(":")
            self.case_block()
            self.write(1 if self.peek().kind == "case" else 0, 1)
        if self.peek().kind == "default":
            self.take()
            self.write(1, 1)
            self.take(":")
            self.case_block()
        else:
            self.write(0, 1)
        self.take("}")

    def case_value(self, text: str, bits: int) -> int:
        """A case label in `bits` bits (or, in the first pass, its own width)."""
        value = _integer(text)
        if self.emulating:
            return bits_for(value)
        self.write(value, bits)
        return bits

    def case_block(self) -> None:
        self.write(1, 1)  # isCompoundStatement: GPAC always writes 1 here
        if self.peek().kind == "{":
            self.take()
            while self.peek().kind != "}":
                self.write(1, 1)
                self.statement()
            self.take("}")
        while self.peek().kind not in ("case", "default", "}", "eof"):
            self.write(1, 1)
            self.statement()
        self.write(0, 1)

    def optional_expression(self) -> None:
        if self.peek().kind in (";", ")"):
            self.write(0, 1)
        else:
            self.write(1, 1)
            self.compound(self.expression_tokens())

    def expression_tokens(self) -> list[Token]:
        """The tokens of one compound expression: up to `;` or `)` outside brackets, a
        `:` outside a `?`, or `}`; value texts queue up in `self.values`."""
        found: list[Token] = []
        open_tests = 0
        depth = 0
        while True:
            token = self.peek()
            if token.kind == "eof":
                raise Mp4fbaError("the script ends inside an expression")
            if depth == 0 and (
                token.kind in (";", ")", "}") or (token.kind == ":" and not open_tests)
            ):
                break
            if token.kind in ("(", "[", "{"):
                depth += 1
            elif token.kind in (")", "]", "}"):
                depth -= 1
            elif token.kind == "?" and depth == 0:
                open_tests += 1
            elif token.kind == ":" and depth == 0:
                open_tests -= 1
            if token.kind in VALUE_KINDS:
                self.values.append(token.text)
            if not (found and found[0].kind == "var" and token.kind == ","):
                found.append(token)
            self.take()
        return found

    def compound(self, items: list[Token], parameters: bool = False) -> None:
        """Expressions separated by top-level commas: first, then {has(1) expression}."""
        if items and items[0].kind == "var":
            self.expression(items)
            self.write(0, 1)
            return
        parts = _split_top_level(items)
        self.expression(parts[0])
        for part in parts[1:]:
            self.write(1, 1)
            self.expression(part)
        self.write(0, 1)

    def expression(self, items: list[Token]) -> str:
        """One expression: the operator of highest rank (the last one among equals that
        associate to the left) is coded first, then its operands."""
        if not items:
            raise Mp4fbaError("the script has an empty expression")
        best, where, rank = "", 0, -1
        previous = ""
        index = 0
        while index < len(items):
            token = items[index]
            kind = token.kind
            here = index
            current: str | None
            if kind in VALUE_KINDS:
                current = kind
            elif kind == "(":
                current = "call" if previous == "identifier" else "curved"
                index = _closing(items, index)
                kind = ")"
            elif kind == "[":
                current = "index"
                index = _closing(items, index)
                kind = "]"
            elif kind == ".":
                index += 1
                if index + 1 < len(items) and items[index + 1].kind == "(":
                    current = "method"
                    index = _closing(items, index + 1)
                    kind = ")"
                else:
                    current = "member"
                    kind = "identifier"
            elif kind == "new":
                current = "new"
                index = _closing(items, index + 2)
                kind = ")"
            elif kind in ("+", "-"):
                if previous in (")", "]", "identifier", "number", "string", "++", "--"):
                    current = kind
                elif kind == "-":
                    current, kind = "negative", "negative"
                else:
                    current = None
            elif kind == ":":
                previous = kind
                index += 1
                continue
            elif kind in ET:
                current = kind
            else:
                raise Mp4fbaError(f"the script has {token.text!r} inside an expression")
            if current is not None:
                current_rank = RANKS[ET[current]]
                if current_rank > rank or (current_rank == rank and LEFT_ASSOCIATIVE[current_rank]):
                    best, where, rank = current, here, current_rank
                previous = kind
            index += 1
        if best == "++" and where == len(items) - 1 and where != 0:
            best = "post++"
        elif best == "--" and where == len(items) - 1 and where != 0:
            best = "post--"
        self.write(ET[best], 6)
        self.operands(best, items, where)
        return best

    def operands(self, kind: str, items: list[Token], where: int) -> None:
        if kind in BINARY:
            self.expression(items[:where])
            self.expression(items[where + 1 :])
        elif kind in ASSIGNMENTS:
            target = self.expression(items[:where])
            if target not in ("identifier", "member", "index"):
                raise Mp4fbaError(f"the script assigns to a {target}, not a variable")
            self.expression(items[where + 1 :])
        elif kind == "identifier":
            self.identifier(self.values.popleft())
        elif kind == "number":
            self.number(self.values.popleft())
        elif kind == "boolean":
            self.write(0 if self.values.popleft().lower() in ("false", "0") else 1, 1)
        elif kind == "string":
            self.write_text(self.values.popleft())
        elif kind == "var":  # GPAC writes these flags even in a switch's first pass
            while self.values:
                self.out.write(1, 1)
                self.identifier(self.values.popleft())
            self.out.write(0, 1)
        elif kind in ("negative", "!", "~", "++", "--"):
            self.expression(items[where + 1 :])
        elif kind in ("post++", "post--"):
            self.expression(items[:where])
        elif kind == "curved":
            self.compound(items[where + 1 : -1])
        elif kind == "call":
            self.identifier(self.values.popleft())
            self.parameters(items[2:-1])
        elif kind == "member":
            self.expression(items[:where])
            self.identifier(self.values.popleft())
        elif kind == "method":
            self.expression(items[:where])
            self.identifier(self.values.popleft())
            self.parameters(items[where + 3 : -1])
        elif kind == "index":
            self.expression(items[:where])
            self.compound(items[where + 1 : -1])
        elif kind == "new":
            self.identifier(self.values.popleft())
            self.parameters(items[3:-1])
        elif kind == "?":
            self.expression(items[:where])
            separator = _condition_separator(items, where)
            self.expression(items[where + 1 : separator])
            self.expression(items[separator + 1 :])
        else:
            raise Mp4fbaError(f"the script uses a {kind} expression this coder does not code")

    def parameters(self, items: list[Token]) -> None:
        if not items:
            self.write(0, 1)
            return
        self.write(1, 1)
        self.compound(items, parameters=True)

    def number(self, text: str) -> None:
        """isInteger(1): nbBits(5) value, or 4-bit characters ending with 15."""
        if self.emulating:
            return
        if not any(c in text for c in ".eE-"):  # GPAC's test: 0x1e is a "real" too
            self.write(1, 1)
            value = _integer(text)
            bits = bits_for(value)
            self.write(bits, 5)
            self.write(value, bits)
            return
        self.write(0, 1)
        for char in text:
            code = {".": 10, "e": 11, "E": 11, "-": 12}.get(char)
            if code is None:
                if not char.isdigit():
                    raise Mp4fbaError(f"{text!r} is not a number a BIFS script can code")
                code = int(char)
            self.write(code, 4)
        self.write(15, 4)


def _integer(text: str) -> int:
    """An integer as GPAC reads it: 0x hexadecimal, a leading 0 octal, else decimal."""
    try:
        if text.lower().startswith("0x"):
            return int(text, 16)
        if len(text) > 1 and text[0] == "0" and text[1].isdigit():
            return int(text, 8)
        return int(text)
    except ValueError:
        raise Mp4fbaError(f"{text!r} is not an integer a BIFS script can code") from None


def _closing(items: list[Token], start: int) -> int:
    """The index of the bracket that closes the one at `start`."""
    pairs = {"(": ")", "[": "]", "{": "}"}
    opening = items[start].kind
    closing = pairs[opening]
    depth = 0
    for index in range(start, len(items)):
        if items[index].kind == opening:
            depth += 1
        elif items[index].kind == closing:
            depth -= 1
            if depth == 0:
                return index
    raise Mp4fbaError(f"the script has a {opening} that does not close")


def _condition_separator(items: list[Token], test: int) -> int:
    depth = 0
    for index in range(test, len(items)):
        if items[index].kind == "?":
            depth += 1
        elif items[index].kind == ":":
            depth -= 1
            if depth == 0:
                return index
    raise Mp4fbaError("the script has a ? without its :")


def _split_top_level(items: list[Token]) -> list[list[Token]]:
    parts: list[list[Token]] = [[]]
    depth = 0
    for token in items:
        if token.kind in ("(", "[", "{"):
            depth += 1
        elif token.kind in (")", "]", "}"):
            depth -= 1
        if token.kind == "," and depth == 0:
            parts.append([])
        else:
            parts[-1].append(token)
    return parts


def encode_script(out: BitWriter, names: list[str], url: Any) -> None:
    """reserved(1)=1, then the functions of the url's script (after the interface)."""
    out.write(1, 1)
    ScriptEncoder(out, names, script_text(str(url))).script()


# ================================================================== decoding

BINARY_BY_CODE = {ET[name]: name for name in (*BINARY, *ASSIGNMENTS)}
MAX_SCRIPT_ITEMS = 1 << 16


class ScriptDecoder:
    """Reads a coded script back into JavaScript text (inverse of `ScriptEncoder`): the
    text codes to the same bits again."""

    def __init__(self, reader: Any, names: list[str]) -> None:
        self.reader = reader
        self.names = list(names)
        self.count = 0

    def bit(self, what: str) -> bool:
        return bool(self.reader.read_bool(what))

    def bits(self, nbits: int, what: str) -> int:
        return int(self.reader.read(nbits, what))

    def text(self, what: str) -> str:
        data = bytearray()
        start = self.reader.pos
        while True:
            byte = self.reader.read(8, what)
            if byte == 0:
                break
            data.append(byte)
            if len(data) > MAX_SCRIPT_ITEMS:
                raise self.reader.error(f"{what} has no terminating zero byte", bit=start)
        return data.decode("utf-8", errors="replace")

    def guard(self) -> None:
        self.count += 1
        if self.count > MAX_SCRIPT_ITEMS:
            raise self.reader.error("the script does not end")

    def identifier(self) -> str:
        if self.bit("an identifier received flag"):
            start = self.reader.pos
            index = self.bits((len(self.names) - 1).bit_length(), "an identifier index")
            if index >= len(self.names):
                raise self.reader.error(f"identifier index {index} is not a known name", bit=start)
            return self.names[index]
        name = self.text("an identifier")
        self.names.append(name)
        return name

    def script(self) -> str:
        functions = []
        while self.bit("a hasFunction flag"):
            self.guard()
            name = self.identifier()
            arguments = []
            while self.bit("a hasArgument flag"):
                self.guard()
                arguments.append(self.identifier())
            functions.append(f"function {name}({', '.join(arguments)}) {self.block()}")
        return "\n".join(functions)

    def block(self) -> str:
        if self.bit("an isCompoundStatement flag"):
            return "{ " + " ".join(self.statements()) + " }"
        return self.statement()

    def statements(self) -> list[str]:
        found = []
        while self.bit("a hasStatement flag"):
            self.guard()
            found.append(self.statement())
        return found

    def statement(self) -> str:
        kind = self.bits(3, "a statement type")
        if kind == ST_IF:
            text = f"if ({self.compound()}) {self.block()}"
            if self.bit("a hasELSEStatement flag"):
                text += f" else {self.block()}"
            return text
        if kind == ST_FOR:
            parts = [
                self.compound() if self.bit("a hasCompoundExpression flag") else ""
                for _ in range(3)
            ]
            return f"for ({parts[0]}; {parts[1]}; {parts[2]}) {self.block()}"
        if kind == ST_WHILE:
            return f"while ({self.compound()}) {self.block()}"
        if kind == ST_RETURN:
            return f"return {self.compound()};" if self.bit("a returnValue flag") else "return;"
        if kind == ST_COMPOUND:
            return self.compound() + ";"
        if kind == ST_BREAK:
            return "break;"
        if kind == ST_CONTINUE:
            return "continue;"
        condition = self.compound()
        width = self.bits(5, "a case value size")
        cases = []
        while True:
            self.guard()
            value = self.bits(width, "a case value")
            self.bit("an isCompoundStatement flag")
            cases.append(f"case {value}: " + " ".join(self.statements()))
            if not self.bit("a hasMoreCases flag"):
                break
        if self.bit("a hasDefault flag"):
            self.bit("an isCompoundStatement flag")
            cases.append("default: " + " ".join(self.statements()))
        return f"switch ({condition}) {{ {' '.join(cases)} }}"

    def compound(self) -> str:
        parts = [self.expression()]
        while self.bit("a hasExpression flag"):
            self.guard()
            parts.append(self.expression())
        return ", ".join(parts)

    def parameters(self) -> str:
        return self.compound() if self.bit("a hasParam flag") else ""

    def expression(self) -> str:
        self.guard()
        start = self.reader.pos
        code = self.bits(6, "an expression type")
        if code >= len(EXPRESSION_TYPES):
            raise self.reader.error(f"expression type {code} is unknown", bit=start)
        kind = EXPRESSION_TYPES[code]
        if code in BINARY_BY_CODE:
            left = self.expression()
            return f"{left} {kind} {self.expression()}"
        simple = {"negative": "-", "!": "!", "~": "~", "++": "++", "--": "--"}
        if kind in simple:
            return simple[kind] + self.expression()
        if kind in ("post++", "post--"):
            return self.expression() + kind[4:]
        if kind == "?":
            test = self.expression()
            chosen = self.expression()
            return f"{test} ? {chosen} : {self.expression()}"
        if kind == "string":
            value = self.text("a string")
            quote = "'" if '"' in value else '"'
            return quote + value + quote
        if kind == "number":
            return self.number()
        if kind == "identifier":
            return self.identifier()
        if kind == "boolean":
            return "true" if self.bit("a boolean") else "false"
        if kind == "call":
            name = self.identifier()
            return f"{name}({self.parameters()})"
        if kind == "new":
            name = self.identifier()
            return f"new {name}({self.parameters()})"
        if kind == "member":
            target = self.expression()
            return f"{target}.{self.identifier()}"
        if kind == "method":
            target = self.expression()
            name = self.identifier()
            return f"{target}.{name}({self.parameters()})"
        if kind == "index":
            target = self.expression()
            return f"{target}[{self.compound()}]"
        if kind == "curved":
            return f"({self.compound()})"
        if kind == "var":
            names = []
            while self.bit("a hasArgument flag"):
                self.guard()
                names.append(self.identifier())
            return "var " + ", ".join(names)
        raise self.reader.error(
            f"a {kind} expression is not decoded by this Script decoder", bit=start
        )

    def number(self) -> str:
        if self.bit("an isInteger flag"):
            return str(self.bits(self.bits(5, "an integer size"), "an integer"))
        characters = []
        while True:
            self.guard()
            code = self.bits(4, "a real number character")
            if code == 15:
                break
            if code > 12:
                raise self.reader.error(f"real number character {code} is unknown")
            characters.append("0123456789.e-"[code])
        return "".join(characters)


def decode_script(reader: Any, names: list[str]) -> str:
    """reserved(1), then the functions, as `javascript:` text."""
    reader.read(1, "the Script reserved bit")
    return "javascript: " + ScriptDecoder(reader, names).script()

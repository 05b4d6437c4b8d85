#!/usr/bin/env python3
"""The size limits docs/design.md ("Size limits") sets for src/: no function over 80 lines except
the declarative tables named there, no .cpp file over 450 lines. Run by CTest (test "structure");
prints one line per breach and exits 1 if there is any.

    scripts/check-structure.py [SOURCE_DIR]

Functions are found by scope: a '{' closing a signature (a ')' then const/override/noexcept/a
trailing return type or a constructor's initialiser list) at namespace or class level opens a
function; its length is from that line to its '}' line, both counted. Lambdas and blocks inside
count towards the function that holds them; a signature on several lines counts from the line
of its '{'. Strings, characters and comments are skipped."""
import pathlib
import re
import sys

MAX_FUNCTION_LINES = 80
MAX_CPP_LINES = 450
# Declarative tables, each named in docs/design.md ("Size limits"): (file, start of signature).
TABLES = {
    ("src/train/train_config.cpp", "ParamSet TrainConfig::params()"),
}

SIGNATURE_END = re.compile(r"\)\s*(const|override|noexcept|final|mutable|->\s*[\w:<>,\s*&]+|\s)*$")
INITIALISERS = re.compile(r"\)\s*:\s*[\w:]+[({].*$", re.S)


def code_of(line):
    line = re.sub(r'"(\\.|[^"\\])*"', '""', line)
    line = re.sub(r"'(\\.|[^'\\])*'", "''", line)
    return line.split("//")[0]


def functions(text):
    """(first line, last line, signature) of every function body in a C++ file."""
    stack, sig, found, in_comment = [], "", [], False
    for number, raw in enumerate(text.split("\n"), start=1):
        line = code_of(raw)
        if in_comment:
            if "*/" not in line:
                continue
            line, in_comment = line.split("*/", 1)[1], False
        if "/*" in line and "*/" not in line:
            line, in_comment = line.split("/*")[0], True
        if line.strip().startswith("#"):
            continue
        for ch in line:
            if ch == "{":
                s = sig.strip()
                if (INITIALISERS.search(s) and re.search(r"[\w>]$", sig)
                        and not any(kind == "fn" for kind, _, _ in stack)):
                    # A member's braced initialiser in a constructor's list (w_{v}), not a body.
                    stack.append(("init", number, ""))
                    sig += ch
                    continue
                if any(kind == "fn" for kind, _, _ in stack):
                    kind = "block"
                elif re.match(r"^(inline\s+)?namespace\b", s) or s.startswith('extern "C"'):
                    kind = "namespace"
                elif re.search(r"\b(class|struct|union|enum)\b[^()]*$", s):
                    kind = "class"
                elif (SIGNATURE_END.search(s) or INITIALISERS.search(s)
                      or s.startswith(("PYBIND11_MODULE", "TEST"))):
                    kind = "fn"
                else:
                    kind = "block"
                stack.append((kind, number, " ".join(s.split())))
                sig = ""
            elif ch == "}":
                if stack and stack[-1][0] == "init":
                    stack.pop()
                    sig += ch
                    continue
                if stack:
                    kind, start, name = stack.pop()
                    if kind == "fn":
                        found.append((start, number, name))
                sig = ""
            elif ch == ";":
                sig = ""
            else:
                sig += ch
        sig += "\n"
    return found


def main():
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")
    breaches = []
    for path in sorted((root / "src").rglob("*.[ch]pp")):
        rel = path.relative_to(root).as_posix()
        text = path.read_text()
        lines = text.count("\n")
        if path.suffix == ".cpp" and lines > MAX_CPP_LINES:
            breaches.append(f"{rel}: {lines} lines (at most {MAX_CPP_LINES} in a .cpp file)")
        for start, end, name in functions(text):
            length = end - start + 1
            table = any(rel == f and f_sig in name for f, f_sig in TABLES)
            if length > MAX_FUNCTION_LINES and not table:
                breaches.append(f"{rel}:{start}: a function of {length} lines (at most "
                                f"{MAX_FUNCTION_LINES}; split it, or name a declarative table in "
                                f"docs/design.md and this script): {name[-80:]}")
    for b in breaches:
        print(b)
    return 1 if breaches else 0


if __name__ == "__main__":
    sys.exit(main())

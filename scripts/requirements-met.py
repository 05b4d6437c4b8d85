"""Exits 0 when every `name==version` pin of a requirements file is installed in this interpreter
(so scripts/setup.sh asks the package index nothing on a machine that has them), 1 otherwise."""
import re
import sys
from importlib import metadata


def main(path: str) -> int:
    for line in open(path, encoding="utf-8"):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        m = re.fullmatch(r"([A-Za-z0-9_.\-]+)==([A-Za-z0-9_.\-+]+)", line)
        if not m:
            print(f"{path}: not a name==version pin: {line!r}", file=sys.stderr)
            return 1
        try:
            if metadata.version(m.group(1)) != m.group(2):
                return 1
        except metadata.PackageNotFoundError:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))

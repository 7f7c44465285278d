"""``python -m analysis.missions --markdown | --update-docs FILE``: print the key reference of
docs/mission-format.md, or rewrite its generated part, from the schema."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from analysis.missions.schema import schema_markdown, update_docs


def _main(argv: Sequence[str]) -> int:
    args = list(argv)
    if args == ["--markdown"]:
        sys.stdout.write(schema_markdown())
        return 0
    if len(args) == 2 and args[0] == "--update-docs":
        update_docs(args[1])
        return 0
    print("usage: python -m analysis.missions --markdown | --update-docs FILE", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(_main(sys.argv[1:]))

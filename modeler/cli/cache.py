"""``modeler cache list|clean``: the artifact cache and the cached kernels."""
from __future__ import annotations

import json
import sys


def add_parser(sub) -> None:
    p = sub.add_parser("cache", help="list or clean the cache of built kernels",
                       description="The cache (under $MODELER_CACHE, default "
                       "~/.cache/modeler) holds artifact entries, keyed before derivation, "
                       "and the generated sources and libraries they point to. A cached run "
                       "of an unchanged model loads them without deriving anything, after "
                       "checking their checksums; the cache must be your own folder, "
                       "writable by no one else.")
    cmds = p.add_subparsers(dest="cache_command", metavar="{list,clean}", required=True)
    ls = cmds.add_parser("list", help="list entries and kernel folders with their sizes")
    ls.add_argument("--json", action="store_true", help="print JSON")
    cl = cmds.add_parser("clean", help="remove entries and kernel folders")
    cl.add_argument("--model", default=None, metavar="NAME",
                    help="only those of this model (default: all)")
    p.set_defaults(run=run)


def _mb(n: int) -> str:
    return f"{n / 1e6:.1f} MB"


def run(args) -> int:
    from ..build.artifacts import cache_root, clean, entries
    from ..build.safety import check_private

    root = cache_root()
    check_private(root, "cache root")     # never list or delete in another user's folder
    if args.cache_command == "list":
        items = entries(root)
        if args.json:
            print(json.dumps({"root": str(root), "items": items}, indent=2))
            return 0
        print(f"cache {root}: {len(items)} item(s), "
              f"{_mb(sum(i['size'] for i in items))}")
        for i in items:
            print(f"  {i['kind']:<8} {i['model']:<16} {i['backend']:<6} {_mb(i['size']):>9}  "
                  f"{i['when']:<25} {i['detail']}")
        return 0
    removed = clean(root, args.model)
    print(f"removed {len(removed)} item(s) from {root}", file=sys.stderr)
    return 0

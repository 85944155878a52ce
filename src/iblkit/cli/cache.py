"""``iblkit cache path | ls [CATEGORY] [--json] | clear [CATEGORY]``."""

from __future__ import annotations

import argparse
import json

from iblkit.cache import Cache

#: The categories iblkit writes (iblkit.ibl.bake.CATEGORY, iblkit.texture.process.
#: CACHE_CATEGORY), named here so that ``cache`` needs no GPU or codec import.
CATEGORIES = ("ibl", "textures")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``cache`` command and its subcommands to the top-level parser."""
    parser = subparsers.add_parser(
        "cache", help="inspect or clear the cache",
        description="Show where the cache is (path), list its entries (ls) or delete them "
        "(clear). Entries are named by content hash, so a cleared entry is rebuilt on use.")
    sub = parser.add_subparsers(dest="cache_command", required=True, metavar="SUBCOMMAND")

    p_path = sub.add_parser("path", help="print the cache folder")
    p_path.set_defaults(func=cmd_path)

    p_ls = sub.add_parser("ls", help="list cache entries")
    p_ls.add_argument("category", nargs="?", choices=CATEGORIES,
                      help="only this category (ibl or textures)")
    p_ls.add_argument("--json", action="store_true", help="machine-readable output")
    p_ls.set_defaults(func=cmd_ls)

    p_clear = sub.add_parser("clear", help="remove cache entries")
    p_clear.add_argument("category", nargs="?", choices=CATEGORIES,
                         help="only this category, ibl or textures (default: all)")
    p_clear.set_defaults(func=cmd_clear)


def cmd_path(args: argparse.Namespace) -> int:
    """Print the cache root."""
    print(Cache().root)
    return 0


def cmd_ls(args: argparse.Namespace) -> int:
    """Print a table (or JSON) of entries: category, file, size, and the total."""
    cache = Cache()
    entries = cache.entries(args.category)
    total = sum(e.size for e in entries)
    if args.json:
        doc = {
            "root": str(cache.root),
            "entries": [
                {"category": e.category, "file": e.name, "size": e.size, "mtime": e.mtime}
                for e in entries
            ],
            "total_size": total,
        }
        print(json.dumps(doc, indent=2))
        return 0
    print(f"cache: {cache.root}")
    if entries:
        cat_w = max(len("category"), *(len(e.category) for e in entries))
        file_w = max(len("file"), *(len(e.name) for e in entries))
        print(f"{'category':<{cat_w}}  {'file':<{file_w}}  {'size':>10}")
        for e in entries:
            print(f"{e.category:<{cat_w}}  {e.name:<{file_w}}  {_human(e.size):>10}")
    print(f"total: {_files(len(entries))}, {_human(total)}")
    return 0


def cmd_clear(args: argparse.Namespace) -> int:
    """Remove the entries of one category, or of all; print what was removed."""
    cache = Cache()
    # only a missing argument means "all": `clear ''` is an invalid category, not everything
    if args.category is None:
        cache.check_clearable()  # a foreign folder is an error even with nothing to clear
    categories = [args.category] if args.category is not None else cache.categories()
    removed = freed = 0
    for cat in categories:
        size = sum(e.size for e in cache.entries(cat))
        n = cache.clear(cat)
        print(f"removed {_files(n)} ({_human(size)}) from {cat}")
        removed += n
        freed += size
    print(f"total: removed {_files(removed)} ({_human(freed)}) from {cache.root}")
    return 0


def _files(n: int) -> str:
    return f"{n} file" if n == 1 else f"{n} files"


def _human(n: int) -> str:
    if n < 1024:
        return f"{n} B"
    size = n / 1024
    for unit in ("KiB", "MiB"):
        if size < 1024:
            return f"{size:.1f} {unit}"
        size /= 1024
    return f"{size:.1f} GiB"

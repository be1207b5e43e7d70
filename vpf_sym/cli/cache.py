"""``vpf cache info`` and ``vpf cache clear``: the disk cache of built band fields."""

from __future__ import annotations

import argparse
import datetime
import json
import os


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``vpf cache {info,clear}``."""
    p = subparsers.add_parser(
        "cache", help="show or clear the disk cache of built band fields",
        description="Harmonic band fields (BEM builds: seconds in 2-D/3-D, minutes at N = 5, 6) "
        "are cached on disk in $VPF_CACHE_DIR (default ~/.cache/vpf_sym/fields; "
        "VPF_CACHE_DIR=off disables the cache).")
    sub = p.add_subparsers(dest="cache_command", metavar="{info,clear}", required=True)
    info = sub.add_parser("info", help="the cache folder and its files")
    info.add_argument("--json", action="store_true", help="print JSON instead of a table")
    clear = sub.add_parser("clear", help="delete the cached fields")
    clear.add_argument("--stale", action="store_true",
                       help="only files that the current code would not use")
    p.set_defaults(run=run)
    return p


def _rows(folder) -> list[dict]:
    from vpf_sym.control import _field_cache as fc

    current = fc.fingerprint()
    rows = []
    for path, head in fc.entries(folder):
        h = head or {}
        rows.append({
            "file": path.name, "bytes": path.stat().st_size, "class": h.get("class"),
            "build_seconds": h.get("build_seconds"),
            "created": (datetime.datetime.fromtimestamp(h["created"]).isoformat(" ", "seconds")
                        if "created" in h else None),
            "state": ("temporary" if path.name.startswith(".tmp-") else "unreadable"
                      if head is None else "current" if h.get("fingerprint") == current
                      and h.get("format") == fc.FORMAT else "stale"),
        })
    return rows


def run(args: argparse.Namespace) -> int:
    """Print the cache folder and its files, or delete them. Returns 0."""
    from vpf_sym.control import _field_cache as fc

    folder = fc.cache_dir()
    if folder is None:
        print(f"field cache disabled ({fc.ENV}={os.environ.get(fc.ENV, '')!r})")
        return 0
    rows = _rows(folder)
    if args.cache_command == "info":
        if args.json:
            print(json.dumps({"folder": str(folder), "files": rows}, indent=2))
            return 0
        where = f"{fc.ENV}" if fc.ENV in os.environ else "default"
        total = sum(r["bytes"] for r in rows)
        print(f"field cache: {folder} ({where}); {len(rows)} files, {total / 1e6:.1f} MB")
        for r in rows:
            built = "" if r["build_seconds"] is None else f", built in {r['build_seconds']:.0f} s"
            print(f"  {r['file']}  {r['bytes'] / 1e6:.1f} MB  {r['class'] or '?'}  {r['state']}"
                  f"{built}{'' if r['created'] is None else ', ' + r['created']}")
        return 0
    gone = [r for r in rows if not args.stale or r["state"] != "current"]
    freed = 0
    for r in gone:
        try:
            (folder / r["file"]).unlink()
            freed += r["bytes"]
        except FileNotFoundError:  # removed meanwhile by another process
            pass
    print(f"removed {len(gone)} files ({freed / 1e6:.1f} MB) from {folder}")
    return 0

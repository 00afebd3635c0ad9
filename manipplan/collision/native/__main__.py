"""``python -m manipplan.collision.native [--force]``: build the compiled checker into the cache
and print where it is (exit 0), or why it cannot be built (exit 1)."""

from __future__ import annotations

import argparse
import os
import sys

from . import NativeUnavailable, build, compile_command


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m manipplan.collision.native", description=__doc__)
    ap.add_argument("--force", action="store_true", help="rebuild even if the cached library exists")
    ap.add_argument("--print-command", action="store_true", help="print the compiler command and exit")
    ap.add_argument("--background", action="store_true", help=argparse.SUPPRESS)  # spawned by library()
    args = ap.parse_args(argv)
    if args.background:
        try:
            os.nice(10)
        except OSError:
            pass
    try:
        if args.print_command:
            from pathlib import Path

            from . import _toolchain

            print(" ".join(compile_command(_toolchain(), Path("mpnative.so"))))
            return 0
        st = build(force=args.force)
    except NativeUnavailable as exc:
        if not args.background:
            print(f"manipplan native checker: unavailable: {exc}", file=sys.stderr)
        return 1
    if not args.background:
        from . import fast

        off = os.environ.get("MANIPPLAN_NATIVE_FAST", "1") == "0"
        calls = "its CPython module" if fast() is not None else \
            f"ctypes ({'MANIPPLAN_NATIVE_FAST=0' if off else 'the library has no CPython module'})"
        print(f"manipplan native checker: {st.path} ({st.reason}); per-state calls through {calls}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

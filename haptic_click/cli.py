"""The `haptic-click` command: simulate, train, evaluate, qlearn, reproduce, view.

Every subcommand validates its arguments and prints a one-line error (no
traceback) with a non-zero exit status on bad input. Outputs are never
overwritten without `--force`.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

KNOB_NAMES = ("stirrer", "speaker", "fan")


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {v}")
    return v


def _pos_int(text: str) -> int:
    v = _nonneg_int(text)
    if v == 0:
        raise argparse.ArgumentTypeError("expected a positive integer, got 0")
    return v


def cmd_simulate(args) -> None:
    """Collect a dataset with the chance controller and print its summary."""
    from .standard import build_standard

    if args.standard:
        out = Path(args.out)
        if out.exists() and any(out.iterdir()) and not args.force:
            raise CLIError(f"{out} exists and is not empty; pass --force to overwrite")
        manifest = build_standard(args.standard, out, overwrite=args.force, progress=not args.quiet)
        print(json.dumps(manifest, indent=2))
        return
    from .sim import collect

    if args.knob is None:
        raise CLIError("--knob is required (or --standard NAME)")
    out = Path(args.out)
    if out.suffix != ".npz":
        raise CLIError(f"--out must end in .npz, got {out}")
    if out.exists() and not args.force:
        raise CLIError(f"{out} exists; pass --force to overwrite")
    if not out.parent.exists():
        raise CLIError(f"folder {out.parent} does not exist")
    ds = collect(args.knob, args.success, args.failure, seed=args.seed, progress=not args.quiet)
    ds.meta["command"] = " ".join(["haptic-click", *sys.argv[1:]])
    ds.save(out, overwrite=args.force)
    summary = ds.summary()
    summary["path"] = str(out)
    print(json.dumps(summary, indent=2, default=str))


COMMANDS = {"simulate": cmd_simulate}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    p = argparse.ArgumentParser(prog="haptic-click", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="collect a dataset with the chance controller")
    s.add_argument("--knob", choices=KNOB_NAMES)
    s.add_argument("--success", type=_nonneg_int, default=100, help="successful episodes to keep")
    s.add_argument("--failure", type=_nonneg_int, default=100, help="failed episodes to keep")
    s.add_argument("--seed", type=_nonneg_int, default=0)
    s.add_argument("--out", required=True, help="output .npz (or folder with --standard)")
    s.add_argument("--standard", help="build a whole standard dataset (e.g. knobs-v1) into --out")
    s.add_argument("--force", action="store_true", help="overwrite existing output")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    for register in _EXTRA_PARSERS:
        register(sub)
    return p


_EXTRA_PARSERS: list = []


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `haptic-click` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        COMMANDS[args.command](args)
    except CLIError as e:
        print(f"haptic-click {args.command}: error: {e}", file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError, FileExistsError, RuntimeError) as e:
        print(f"haptic-click {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

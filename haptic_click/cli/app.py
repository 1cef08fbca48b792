"""The `haptic-click` command: simulate, import, train, evaluate, qlearn, reproduce, view.

Every subcommand validates its arguments and prints a one-line error (no
traceback) with a non-zero exit status on bad input. Outputs are never
overwritten without `--force`.
"""

from __future__ import annotations

import argparse
import sys

from ..sim.knobs import KNOB_NAMES
from .commands import COMMANDS
from .types import CLIError, fraction, nonneg_float, nonneg_int, port, pos_float, pos_int, seed_list


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block), exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    p = _Parser(prog="haptic-click", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("simulate", help="collect a dataset with the chance controller")
    s.add_argument("--knob", choices=KNOB_NAMES)
    s.add_argument("--success", type=nonneg_int, default=100, help="successful episodes to keep")
    s.add_argument("--failure", type=nonneg_int, default=100, help="failed episodes to keep")
    s.add_argument("--seed", type=nonneg_int, default=0)
    s.add_argument("--out", required=True, help="output .npz (or folder with --standard)")
    s.add_argument("--standard", help="build a whole standard dataset (e.g. knobs-v2) into --out")
    s.add_argument("--force", action="store_true", help="overwrite existing output")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    i = sub.add_parser("import", help="import CSV recordings (your own sensor) into a dataset .npz")
    i.add_argument("path", help="a CSV file, a folder of CSV files, or a folder of recording folders")
    i.add_argument("--out", required=True, help="output .npz")
    i.add_argument("--obs", required=True, help="observation columns: comma-separated names or globs (txl*)")
    i.add_argument("--actions", required=True, help="action columns (continuous unless --discrete-actions)")
    i.add_argument("--rewards", help="column of per-step expert labels in {-1, 0, 1} (default all 0)")
    i.add_argument("--success", help="column with one success flag per recording (1/0, true/false, yes/no)")
    i.add_argument("--fields", help="per-recording columns kept as truth (comma-separated)")
    i.add_argument(
        "--time", help="time column (s) joining the files of a recording (default: by row, cut to the shortest)"
    )
    i.add_argument("--rate", type=pos_float, help="resample to this many Hz (needs --time)")
    i.add_argument("--dedupe", action="store_true", help="drop rows whose observations repeat the previous row")
    i.add_argument("--max-trim", type=nonneg_int, default=2, help="rows the files of a recording may differ by")
    i.add_argument("--discrete-actions", action="store_true", help="the action column holds phases 0..n-1")
    i.add_argument("--n-actions", type=pos_int, help="number of phases (with --discrete-actions)")
    i.add_argument("--force", action="store_true", help="overwrite existing output")
    t = sub.add_parser("train", help="train a representation (ours, lstm, non_recurrent)")
    t.add_argument(
        "--knob",
        choices=KNOB_NAMES,
        default=None,
        help="the knob (default: the data's own, or stirrer for knobs-v2); must match --data",
    )
    t.add_argument("--data", help="a HapticDataset .npz (default: knobs-v2 for --knob)")
    t.add_argument("--model", choices=("ours", "lstm", "non_recurrent"), default="ours")
    t.add_argument("--val", help="held-out .npz for early stopping and evaluation (no split of --data)")
    t.add_argument(
        "--val-fraction",
        type=fraction,
        default=None,
        help="share of --data held out (default 0.2; 0 = none, no early stopping)",
    )
    t.add_argument("--split-by", help="a per-episode truth field (e.g. recording): whole groups on one side")
    t.add_argument(
        "--normalise",
        choices=("none", "zscore", "grasp"),
        default="none",
        help="fit a normaliser on the training split, apply it to every split (normaliser.json)",
    )
    t.add_argument("--epochs", type=pos_int, default=40)
    t.add_argument("--optimizer", choices=("adam", "adadelta"), default="adam")
    t.add_argument("--lr", type=pos_float, default=None, help="learning rate (default: reproduce's 3e-3 for adam)")
    t.add_argument("--batch-size", type=pos_int, default=None, help="sequences per batch (default 32)")
    t.add_argument("--patience", type=pos_int, default=None, help="early-stopping patience (default 20)")
    t.add_argument("--free-nats", type=nonneg_float, default=None, help="free nats (default: ours 3, else 0)")
    t.add_argument("--latent-dim", type=pos_int, default=None, help="state size (default 16)")
    t.add_argument("--hidden-dim", type=pos_int, default=None, help="network width (default 128)")
    t.add_argument("--seed", type=nonneg_int, default=0)
    t.add_argument("--out", required=True, help="run folder")
    t.add_argument("--force", action="store_true")
    t.add_argument("--quiet", action="store_true")
    e = sub.add_parser("evaluate", help="evaluate a run: prediction error or closed-loop success")
    e.add_argument("what", choices=("prediction", "closed-loop"))
    e.add_argument("--run", required=True)
    e.add_argument("--episodes", type=pos_int, default=200)
    e.add_argument("--seed", type=nonneg_int, default=0)
    q = sub.add_parser("qlearn", help="offline deep Q-learning (Algorithm 1) on a run's representation")
    q.add_argument("--run", required=True)
    q.add_argument("--iterations", type=pos_int, default=None, help="outer iterations (default 150)")
    q.add_argument("--no-explore", action="store_true", help="train on D_gt alone")
    q.add_argument(
        "--paper",
        action="store_true",
        help="Algorithm 1 as written (gamma 0.9, one network, Q picks every phase); default: reproduce's ours",
    )
    q.add_argument("--force", action="store_true")
    q.add_argument("--quiet", action="store_true")
    r = sub.add_parser("reproduce", help="train and evaluate every row of Tables I and II")
    r.add_argument("--quick", action="store_true", help="small budgets (about 3 min on 2 cores; seed 0 unless given)")
    r.add_argument("--seed", type=nonneg_int, default=None, help="one seed (data, models, evaluation)")
    r.add_argument(
        "--seeds",
        type=seed_list,
        default=None,
        help="comma-separated seeds, one full run each (default: 0,1,2; --quick: 0)",
    )
    r.add_argument("--out", default="runs/reproduce")
    r.add_argument("--knobs", nargs="+", choices=KNOB_NAMES)
    r.add_argument("--episodes", type=pos_int, help="evaluation episodes per cell (override)")
    r.add_argument("--epochs", type=pos_int, help="training epochs (override; for smoke tests)")
    r.add_argument("--q-iterations", type=pos_int, help="Algorithm 1 iterations (override)")
    r.add_argument(
        "--data-episodes",
        type=pos_int,
        help="successes and failures (each) collected per knob and seed (default 800; "
        "ReproduceConfig.data_episodes); the epochs follow, so training takes the same gradient steps",
    )
    r.add_argument(
        "--workers",
        type=pos_int,
        help="worker processes, one torch thread each (default 3: two cores kept busy); 1 = this process. "
        "The results do not depend on it",
    )
    r.add_argument("--force", action="store_true")
    r.add_argument("--quiet", action="store_true")
    v = sub.add_parser("view", help="3D viewer of episodes (viser, 127.0.0.1)")
    v.add_argument("--knob", choices=KNOB_NAMES, default="fan")
    v.add_argument("--run", help="a reproduce output folder: episodes under the learned policy")
    v.add_argument("--episode", type=nonneg_int, default=0)
    v.add_argument("--seed", type=nonneg_int, default=0)
    v.add_argument(
        "--port", type=port, default=None, help="serve on this port (an error if busy); default: any free port"
    )
    return p


class Terminated(BaseException):
    """SIGTERM, raised like KeyboardInterrupt so that every ``finally`` (temp files, locks) runs."""


RESEND_S = 0.05
"""How soon a signal that landed inside importlib's own code is delivered again (`on_signal`)."""


def on_signal(signum, frame):
    """Ctrl-C and SIGTERM as `KeyboardInterrupt` and `Terminated`, raised where the main thread is.

    Raised inside importlib's bootstrap (a module lock's weakref callback, say) the exception is
    printed as "Exception ignored" and dropped, and the command would run on as if never signalled
    (seen once in CI: ``train`` finished with status 0 after a Ctrl-C). There the signal is sent
    again `RESEND_S` later instead, when the main thread is elsewhere.
    """
    import os
    import signal
    import threading

    if frame is not None and frame.f_code.co_filename.startswith("<frozen importlib"):
        timer = threading.Timer(RESEND_S, os.kill, (os.getpid(), signum))
        timer.daemon = True
        timer.start()
        return
    raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated()


def _message(err: BaseException) -> str:
    """One line for an error: an OSError we built carries its text without the ``[Errno N]`` prefix."""
    if isinstance(err, OSError) and err.strerror and err.filename is None and len(err.args) == 2:
        return err.strerror
    return str(err).splitlines()[0] if str(err) else type(err).__name__


def _signal_behind(err: BaseException) -> BaseException | None:
    """The Ctrl-C or SIGTERM an error was raised from, if any.

    A signal that lands while Python builds a class (e.g. during torch's lazy imports) comes out as
    ``RuntimeError("Error calling __set_name__ ...")`` with the signal as its cause.
    """
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, (KeyboardInterrupt, Terminated)):
            return err
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return None


NEEDS_TORCH = frozenset({"train", "evaluate", "qlearn", "reproduce"})
"""Commands that import torch first thing: with signals held while it loads (`import_torch_holding_signals`)."""


def import_torch_holding_signals() -> None:
    """Import torch with Ctrl-C and SIGTERM held until it is in, then act on them.

    An exception raised inside torch's import (a signal handler runs between any two
    bytecodes) can reach C++ code that cannot pass it on, and the process aborts with
    ``terminate called after throwing an instance of 'pybind11::error_already_set'``
    instead of exiting with one line. While torch loads, the handlers only note the
    signal; the first noted one is raised as soon as the import is done. Call it in the
    main thread (where handlers are set); elsewhere it just imports.
    """
    import os
    import signal
    import threading

    if "torch" in sys.modules or threading.current_thread() is not threading.main_thread():
        import torch  # noqa: F401

        return
    noted: list[int] = []
    held = [s for s in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(s) not in (signal.SIG_IGN, None)]
    previous = {s: signal.signal(s, lambda signum, frame: noted.append(signum)) for s in held}
    try:
        import torch  # noqa: F401
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if noted:  # what the signal would have done, now that torch is in
        handler = previous[noted[0]]
        if callable(handler):
            handler(noted[0], None)
        else:
            os.kill(os.getpid(), noted[0])


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `haptic-click` console script.

    Exit status: 0 done, 2 bad input or a failed check (one line on stderr),
    130 interrupted (Ctrl-C), 143 terminated (SIGTERM); temp files are removed
    and output folders unlocked on every path.
    """
    import signal
    import threading

    in_main = threading.current_thread() is threading.main_thread()  # signals can only be set there
    # SIGTERM, and Ctrl-C unless it is ignored (a runner in the background) or someone else's
    ours = [signal.SIGTERM]
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        ours.append(signal.SIGINT)
    previous = {s: signal.signal(s, on_signal) for s in ours} if in_main else {}
    command = "?"
    try:
        parser = build_parser()
        argv = list(sys.argv[1:] if argv is None else argv)
        args = parser.parse_args(argv)
        args.argv, command = argv, args.command
        if command in NEEDS_TORCH:
            import_torch_holding_signals()
        COMMANDS[args.command](args)
    except (CLIError, ValueError, OSError, RuntimeError) as e:
        behind = _signal_behind(e)
        if behind is not None:
            interrupted = isinstance(behind, KeyboardInterrupt)
            print(f"haptic-click {command}: {'interrupted' if interrupted else 'terminated'}", file=sys.stderr)
            return 130 if interrupted else 143
        print(f"haptic-click {command}: error: {_message(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"haptic-click {command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"haptic-click {command}: terminated", file=sys.stderr)
        return 143
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The ``sb3-peril`` console script: ``sb3-peril <command> [arguments]``.

=================  ==========================================================================================
command            what it runs
=================  ==========================================================================================
``train``          rl-zoo3's train with the project's algorithms (:mod:`sb3_peril.zoo.train`)
``enjoy``          rl-zoo3's enjoy (:mod:`sb3_peril.zoo.enjoy`; ``--meta-test`` for K-shot metrics)
``record_video``   rl-zoo3's record_video (:mod:`sb3_peril.zoo.record_video`); ``record-video`` works too
``demos``          expert demonstrations to a local Minari dataset (:mod:`sb3_peril.minari_demos`)
``plot-curves``    learning curves of test-task success (paper Figure 4, :func:`sb3_peril.plots.plot_curves`)
``plot-latents``   t-SNE of adaptation latents (paper Figures 5-6, :func:`sb3_peril.plots.plot_latents`)
``plot-train``     rl-zoo3's plot_train written to a PNG (``-o``), for headless machines (:mod:`sb3_peril.plots`)
=================  ==========================================================================================

``sb3-peril <command> --help`` lists a command's flags.

A user error (a bad flag value, an unknown env, settings out of range, a missing run folder, a dataset id that is
taken) prints one line, ``sb3-peril <command>: error: ...``, on stderr and exits with status 2, without a traceback;
``SB3_PERIL_TRACEBACK=1`` shows the traceback instead. A training run that fails so leaves no run folder behind
(:class:`sb3_peril.zoo.experiment.PERILExperimentManager`).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence

#: the exceptions a command reports as user errors (one line, exit status 2); an ImportError is a missing extra
#: (Meta-World's, Minari's), whose message says what to install
USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, TypeError, FileNotFoundError, ImportError)


def _train(argv: Sequence[str]) -> int | None:
    from sb3_peril.zoo.train import main

    main(argv)
    return 0


def _enjoy(argv: Sequence[str]) -> int | None:
    from sb3_peril.zoo.enjoy import main

    main(argv)
    return 0


def _record_video(argv: Sequence[str]) -> int | None:
    from sb3_peril.zoo.record_video import main

    main(argv)
    return 0


def _demos(argv: Sequence[str]) -> int | None:
    from sb3_peril.minari_demos import main

    return main(argv)


def _plot_curves(argv: Sequence[str]) -> int | None:
    from sb3_peril.plots import main_curves

    return main_curves(argv)


def _plot_latents(argv: Sequence[str]) -> int | None:
    from sb3_peril.plots import main_latents

    return main_latents(argv)


def _plot_train(argv: Sequence[str]) -> int | None:
    from sb3_peril.plots import main_train

    return main_train(argv)


#: the commands, with a one-line description
COMMANDS: dict[str, tuple[Callable[[Sequence[str]], int | None], str]] = {
    "train": (_train, "train with rl-zoo3 (every rl_zoo3.train flag; --budget cpu for the CPU entries)"),
    "enjoy": (_enjoy, "run a trained agent with rl-zoo3's enjoy (--meta-test: K-shot on the test tasks)"),
    "record_video": (_record_video, "record a video of a trained agent with rl-zoo3's record_video"),
    "demos": (_demos, "write expert demonstrations as a local Minari dataset"),
    "plot-curves": (_plot_curves, "learning curves: test-task success vs collected transitions (Figure 4)"),
    "plot-latents": (_plot_latents, "t-SNE of adaptation latents by task and family (Figures 5-6)"),
    "plot-train": (_plot_train, "rl-zoo3's plot_train (training episodes) written to a PNG (-o)"),
}
_ALIASES = {
    "record-video": "record_video",
    "plot_curves": "plot-curves",
    "plot_latents": "plot-latents",
    "plot_train": "plot-train",
}


def usage() -> str:
    """The top-level help text."""
    lines = ["usage: sb3-peril <command> [arguments]", "", "commands:"]
    lines += [f"  {name:<14} {description}" for name, (_, description) in COMMANDS.items()]
    lines += ["", "sb3-peril <command> --help shows the flags of a command."]
    lines += ["A user error prints one line and exits 2; SB3_PERIL_TRACEBACK=1 shows its traceback instead."]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sb3-peril``.

    :param argv: the arguments (default ``sys.argv[1:]``).
    :return: exit status.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help", "help"):
        print(usage())
        return 0 if args else 2
    command = _ALIASES.get(args[0], args[0])
    if command not in COMMANDS:
        print(f"sb3-peril: unknown command {args[0]!r}\n\n{usage()}", file=sys.stderr)
        return 2
    try:
        status = COMMANDS[command][0](args[1:])
    except SystemExit as stop:
        if isinstance(stop.code, str):  # a message of ours (an int code is argparse's or a command's status)
            return user_error(command, stop.code)
        raise
    except USER_ERRORS as error:
        if os.environ.get("SB3_PERIL_TRACEBACK"):
            raise
        return user_error(command, str(error) or type(error).__name__)
    return int(status or 0)


def user_error(command: str, message: str) -> int:
    """Print ``message`` as one line on stderr and return the exit status of a user error (2).

    :param command: the command that failed.
    :param message: what went wrong.
    """
    line = " ".join(str(message).split())
    print(f"sb3-peril {command}: error: {line}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())

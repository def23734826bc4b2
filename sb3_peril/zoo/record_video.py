"""Record a video of a trained agent with rl-zoo3: ``sb3-peril record_video --algo peril --env Peg2D-v0``.

Every flag of ``python -m rl_zoo3.record_video`` works (``-n`` frames, ``-o`` output folder, ``--exp-id``,
``--load-best``, ...). On top: the project's algorithms are registered (and ``peril_envs`` imported), ``--algo``
defaults to ``peril`` and ``-f`` to ``logs``. The zoo renders with ``render_mode="rgb_array"`` and writes
``<run>/videos/final-model-<algo>-<env>-step-0-to-step-<n>.mp4`` (needs ``moviepy``).
"""

from __future__ import annotations

import runpy
import sys
from collections.abc import Sequence

from sb3_peril.zoo.argv_rewriting import patched_argv, with_run_defaults
from sb3_peril.zoo.registration import register


def prepare_argv(argv: Sequence[str]) -> list[str]:
    """The command line handed to ``rl_zoo3.record_video`` for ``argv``.

    :param argv: the arguments (without the program name).
    """
    return with_run_defaults(argv)


def main(argv: Sequence[str] | None = None) -> None:
    """Run rl-zoo3's ``record_video`` script with the project's algorithms registered.

    :param argv: the arguments (default ``sys.argv[1:]``).
    """
    args = prepare_argv(sys.argv[1:] if argv is None else argv)

    register()
    # rl_zoo3.record_video is a script (its code runs under ``if __name__ == "__main__"``)
    with patched_argv(["sb3_peril.record_video", *args]):
        runpy.run_module("rl_zoo3.record_video", run_name="__main__", alter_sys=False)


if __name__ == "__main__":
    main()

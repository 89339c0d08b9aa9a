"""Command-line plumbing shared by the three jobs (``huddle-rollout``, ``huddle-train``, ``huddle-evaluate``).

Bad input ends a job with one line on stderr, ``<prog>: error: <what is wrong and what is allowed>``, and exit
status 2 (argparse's convention), before anything is written.
"""

from __future__ import annotations

import argparse
import ast
import json
import math
import os
import sys
from typing import Any, NoReturn

#: the accepted form of ``--set`` items, quoted in its help and in its error messages
SET_FORMAT = ("FIELD=VALUE, VALUE a number, true/false, a word or a tuple "
              "(e.g. air_temperature=-40 placement=clump \"placement_region=(10,90,5,45)\")")


def prog_name(module_form: str) -> str:
    """The name the job was started by: the console script's (``huddle-…``) or ``python -m <module>``."""
    base = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    return base if base.startswith("huddle-") else module_form


def fail(prog: str, message: str) -> NoReturn:
    """One line on stderr and exit status 2."""
    sys.stderr.write(f"{prog}: error: {message}\n")
    raise SystemExit(2)


#: exit status of a job stopped by Ctrl-C (128 + SIGINT, the shell's convention)
INTERRUPTED_STATUS = 130


def interrupted(prog: str, kept: str = "") -> NoReturn:
    """One line on stderr for a job stopped by Ctrl-C (``kept``: what it leaves behind), exit status 130."""
    sys.stderr.write(f"{prog}: interrupted (Ctrl-C){'; ' + kept if kept else ''}\n")
    raise SystemExit(INTERRUPTED_STATUS)


def run_job(prog: str, job) -> int:
    """Run ``job()`` (a console script's main); a simulation that became numerically unstable ends the job
    with one line on stderr (the error names the field, place, simulation time and decision) and exit status 1;
    Ctrl-C with one line and exit status 130 (the compiled loops return to Python within a fraction of a
    second, huddle_env.colony.bodies.BodyIntegrator.CHUNK_BIRD_STEPS)."""
    from huddle_env.errors import NumericalInstabilityError

    try:
        job()
    except NumericalInstabilityError as err:
        sys.stderr.write(f"{prog}: error: {err}\n")
        raise SystemExit(1) from None
    except KeyboardInterrupt:
        interrupted(prog)
    return 0


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage block), exit status 2."""

    def error(self, message: str) -> NoReturn:
        fail(self.prog, f"{message} (see {self.prog} --help)")


def parse_value(text: str) -> Any:
    """A ``--set`` value: JSON (``-40``, ``true``, ``[10, 90, 5, 45]``), a Python literal (``(10,90,5,45)``,
    ``True``), else the word itself (``clump``). Lists become tuples."""
    try:
        val = json.loads(text)
    except json.JSONDecodeError:
        try:
            val = ast.literal_eval(text.strip())
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            val = text
    return tuple(val) if isinstance(val, list) else val


def parse_set(items: list[str], prog: str) -> dict[str, Any]:
    """``["air_temperature=-40", "placement_region=(10,90,5,45)"]`` → ``{"air_temperature": -40,
    "placement_region": (10, 90, 5, 45)}``; an item without ``=`` or without a field name ends the job."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            fail(prog, f"--set: expected {SET_FORMAT}; got {item!r}")
        out[key.strip()] = parse_value(value)
    return out


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0 (seeds)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0; got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0; got {v}")
    return v


#: keys of the metric records that count something (whole numbers, written as JSON integers)
COUNT_KEYS = ("n_penguins", "n_huddles", "largest_n_members", "n_interior", "n_windward", "n_leeward", "n_side",
              "wind_refreshes", "seed")


def add_threads_argument(ap: argparse.ArgumentParser) -> None:
    """``--threads N``: the threads the wind's kernels use (huddle_env.threads)."""
    from huddle_env import threads

    ap.add_argument("--threads", type=int, default=None, metavar="N",
                    help=f"threads the wind's kernels use, 1 to {threads.available()} (default: "
                         f"${threads.ENV}, else 1; more than one: the threaded kernels, whose last bits differ "
                         "from the serial ones, the same on any count)")


def apply_threads(args: argparse.Namespace, prog: str) -> None:
    """Set ``--threads`` (or check ``$HUDDLE_ENV_THREADS``); a bad value ends the command with one line."""
    from huddle_env import threads

    try:
        if getattr(args, "threads", None) is not None:
            threads.set_threads(args.threads)
        threads.current()
    except ValueError as err:
        fail(prog, str(err).replace("threads must", "--threads must", 1))


def json_ready(value: Any, key: str = "") -> Any:
    """``value`` as strict JSON (RFC 8259) holds it: non-finite numbers → ``None`` (null: not defined, e.g. no
    huddle yet, or an infinite time scale), counts (:data:`COUNT_KEYS`) → ``int``, numpy scalars and arrays →
    Python numbers and lists, tuples and paths → lists and strings."""
    if isinstance(value, dict):
        return {str(k): json_ready(v, str(k)) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):  # numpy scalar or array
        return json_ready(value.tolist(), key)
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            return None
        if key in COUNT_KEYS and value.is_integer():
            return int(value)
        return value
    if isinstance(value, int):
        return value
    return str(value)


def write_json(path, obj: Any) -> None:
    """Write ``obj`` as strict JSON (:func:`json_ready`; ``allow_nan=False`` proves it)."""
    from pathlib import Path

    Path(path).write_text(json.dumps(json_ready(obj), indent=1, allow_nan=False) + "\n")

"""One base class for the project's expected errors, and one way for a CLI to report them.

Interface (small on purpose, so every command can adopt it):

- `AtgError`: raise it (or a subclass) for anything a user can cause and fix: bad input, a bad
  file, a refused operation. Its message is one line that names the file, field or value, e.g.
  `AtgError(f"{path}: column 'step' has type string, expected int64")`. The module-specific
  errors (ConfigError, RunError, TableError, DeriveError, ReplayError) derive from it.
- `one_line(exc)`: the message of any exception as a single line (pyarrow and DuckDB messages
  span several lines; an OSError gets its file name).
- `cli_main(prog, body, argv)`: runs `body(argv) -> int` and turns the expected failures into
  `prog: error: <one line>` on stderr and exit code 2: an AtgError, or an OSError (a folder that
  is a file, a read-only folder, a full disk), which at this level is the user's environment,
  not a bug. Ctrl-C becomes `prog: interrupted` and exit code 130. Anything else is a bug and
  keeps its traceback.

Usage in a `__main__.py`:

    def main(argv=None) -> int:
        return cli_main("python -m collect", _main, argv)
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class AtgError(Exception):
    """An expected error: bad input or a refused operation. The message is one line."""


def one_line(exc: BaseException) -> str:
    """`exc` as one line: the OS error with its file name, else the message's lines joined."""
    if isinstance(exc, OSError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename is not None else ""
        return f"{where}{exc.strerror}"
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def cli_main(
    prog: str,
    body: Callable[[Sequence[str] | None], int],
    argv: Sequence[str] | None = None,
) -> int:
    """Run `body(argv)`; report an AtgError or OSError as one line and return 2."""
    try:
        return body(argv)
    except (AtgError, OSError) as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED

"""Where the lines of a `jaxspread` command go: progress, results, errors, the run's log, JSON.

- **progress** (what the command is doing: its stage lines and the library's step and
  iteration lines): stderr, unless `--quiet`;
- **results** (what it found: tables, "wrote …"): stdout; with `--json` stdout holds only the
  one JSON document (`Console.document`), and the result lines are shown like progress;
- **errors** (one line each): stderr, always.

Every line of the three also goes to the run's log (`LOG_FILE` in the output folder), opened
once the folder is known (`Console.open_log`); what was written before is kept and written
first. The library reports progress by printing to `sys.stdout`; `Console.capture` points
`sys.stdout` at the progress stream and `sys.stderr` at the error stream while a command runs,
so stdout stays clean for the results and the JSON document.
"""

from __future__ import annotations

import contextlib
import io
import pathlib
import sys

from . import output

LOG_FILE = "run.log"


class _Stream(io.TextIOBase):
    """A text stream to one terminal stream (or none) and to the console's log."""

    def __init__(self, console, terminal):
        self._console = console
        self._terminal = terminal

    def writable(self):
        return True

    def write(self, text):
        if self._terminal is not None:
            self._terminal.write(text)
        self._console.log(text)
        return len(text)

    def flush(self):
        if self._terminal is not None:
            self._terminal.flush()
        self._console.flush_log()


class Console:
    """The streams of one command (module docstring).

    **Arguments:** `quiet`: no progress on stderr; `json`: stdout holds only the JSON document;
    `stdout`, `stderr`: the terminal streams (default: `sys.stdout` and `sys.stderr` now, so
    a test's captured streams are used).
    """

    def __init__(self, quiet=False, json=False, stdout=None, stderr=None):
        self.json = json
        self._stdout = sys.stdout if stdout is None else stdout
        stderr = sys.stderr if stderr is None else stderr
        self._pending = []
        self._log = None
        self.log_path = None
        self.progress = _Stream(self, None if quiet else stderr)
        self.errors = _Stream(self, stderr)
        self._results = self.progress if json else _Stream(self, self._stdout)

    def log(self, text):
        """Append `text` to the log (kept until the log is opened)."""
        if self._log is None:
            self._pending.append(text)
        else:
            self._log.write(text)

    def flush_log(self):
        if self._log is not None:
            self._log.flush()

    def open_log(self, path, append=False):
        """Start the log at `path` (appended to with `append`, for a resumed run), beginning
        with what was written so far."""
        self.log_path = pathlib.Path(path)
        self._log = open(self.log_path, "a" if append else "w", encoding="utf-8")
        self._log.write("".join(self._pending))
        self._pending = []
        self._log.flush()

    def drop_log(self):
        """Close and delete the log, for a run that then writes nothing (so that the folder it
        created can be removed as empty)."""
        if self._log is not None:
            self._log.close()
            self._log = None
            self.log_path.unlink(missing_ok=True)

    def result(self, *lines):
        """Print result lines: stdout (with `--json`: like progress) and the log."""
        print(*lines, sep="\n", file=self._results, flush=True)

    def document(self, payload):
        """With `--json`, print `payload` on stdout as the command's one JSON document
        (`output.dumps`: null for NaN); without, nothing."""
        if self.json:
            print(output.dumps(payload), file=self._stdout, flush=True)

    @contextlib.contextmanager
    def capture(self):
        """While the block runs, `sys.stdout` is the progress stream and `sys.stderr` the error
        stream; the log is closed at the end."""
        try:
            with contextlib.redirect_stdout(self.progress), contextlib.redirect_stderr(self.errors):
                yield self
        finally:
            if self._log is not None:
                self._log.close()
                self._log = None

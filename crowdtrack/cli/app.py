"""The ``crowdtrack`` command line: thin commands that parse options, call one job and render its result.

Errors the user can fix come out here, in one place (:class:`_Commands`): crowdtrack's own
input and configuration errors, a usage error of the command line itself, and the operating
system's refusals (a file that cannot be read or written) are printed as one line on stderr,
``crowdtrack: error: <where>: <problem>``, with exit code 2. Anything else is a bug and keeps its
traceback.
"""

from __future__ import annotations

import sys

import typer
from typer.core import TyperGroup

from crowdtrack.cli import annotate, batch, data, evaluate, geo, live, localise, track
from crowdtrack.errors import CrowdtrackError, RunInterruptedError


def one_line(text: str) -> str:
    """``text`` on one line: a parser's message pasted into ours may hold line breaks.

    >>> one_line("bad\\n  value:  here")
    'bad value: here'
    """
    return " ".join(str(text).split())


#: The command line's own usage errors (an unknown option, a value out of its range): click's
#: ``UsageError``, which typer re-exports only as the base of ``BadParameter``.
_UsageError = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")


#: Exit code of a run the user interrupted (128 + SIGINT, as shells report it).
INTERRUPTED = 130


def fail(message: str) -> None:
    """Print ``crowdtrack: error: <message>`` on stderr and leave with exit code 2."""
    typer.echo(f"crowdtrack: error: {one_line(message)}", err=True)
    raise typer.Exit(code=2)


def os_error_message(err: OSError) -> str:
    """The file and the system's reason, e.g. ``out/tracks.txt: Permission denied``."""
    reason = err.strerror or type(err).__name__
    return f"{err.filename}: {reason}" if err.filename else reason


class _Commands(TyperGroup):
    """The command group, with the one handler that turns a user's mistake into one line and exit code 2."""

    def invoke(self, ctx: typer.Context) -> object:
        try:
            return super().invoke(ctx)
        except RunInterruptedError as err:
            typer.echo(f"crowdtrack: interrupted: {one_line(str(err))}", err=True)
            raise typer.Exit(code=INTERRUPTED) from None
        except KeyboardInterrupt:
            typer.echo("crowdtrack: interrupted", err=True)
            raise typer.Exit(code=INTERRUPTED) from None
        except CrowdtrackError as err:
            fail(str(err))
        except _UsageError as err:
            command = err.ctx.command_path if err.ctx is not None else "crowdtrack"
            fail(f"{err.format_message()} (see {command} --help)")
        except (OSError, UnicodeDecodeError) as err:
            if isinstance(err, BrokenPipeError):
                raise
            fail(os_error_message(err) if isinstance(err, OSError) else f"a file is not UTF-8 text ({err.reason})")
        return None


app = typer.Typer(cls=_Commands, add_completion=False, no_args_is_help=True,
                  help="Track and count people in drone video.")
train_app = typer.Typer(cls=_Commands, no_args_is_help=True, help="Train the localiser or the crop classifier.")

app.command("eval")(evaluate.eval_command)
app.command("eval-loc")(evaluate.eval_loc_command)
app.command("perturb")(data.perturb_command)
app.command("sample")(data.sample_command)
app.command("sim")(data.sim_command)
app.command("localise")(localise.localise_command)
app.command("detsim")(data.detsim_command)
app.command("track-dets")(track.track_dets_command)
app.command("ablation")(track.ablation_command)
app.command("geo")(geo.geo_command)
app.command("track")(track.track_command)
app.command("demo")(track.demo_command)
app.command("annotate")(annotate.annotate_command)
app.command("batch")(batch.batch_command)
app.command("serve")(live.serve_command)
app.add_typer(train_app, name="train")
train_app.command("localiser")(localise.train_localiser_command)
train_app.command("classifier")(localise.train_classifier_command)


def main() -> None:
    """Console-script entry point."""
    app(prog_name="crowdtrack")


if __name__ == "__main__":
    sys.exit(main())

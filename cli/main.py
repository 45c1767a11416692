"""The ``g1fall`` command: parse, validate, call the library, print. No physics here."""

from __future__ import annotations

import atexit
import contextlib
import csv
import dataclasses
import io
import math
import os
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer
import yaml
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.text import Text
from typer.core import TyperCommand, TyperGroup

# Where stdout is no terminal (a log file, a pipe, CI), rich would lay tables out at 80 columns and cut numbers to
# "0.…": there lines are as wide as their content (a COLUMNS the user sets still applies; cells then fold).
UNLIMITED = 100_000


def _make_console(stderr: bool = False) -> Console:
    stream = sys.stderr if stderr else sys.stdout
    try:
        terminal = stream.isatty()
    except (AttributeError, ValueError):
        terminal = False
    return Console(stderr=stderr, width=None if terminal or "COLUMNS" in os.environ else UNLIMITED)


console = _make_console()
err = _make_console(stderr=True)
if console.width == UNLIMITED and not os.environ.get("TERMINAL_WIDTH"):
    import typer.rich_utils

    typer.rich_utils.MAX_WIDTH = 120  # --help piped: boxes at a readable width, wide enough that nothing is cut


def _click_exceptions():
    """click's exception module: typer >= 0.2x vendors click as ``typer._click``, older typer uses click."""
    try:
        from typer._click import exceptions
    except ImportError:  # pragma: no cover
        from click import exceptions
    return exceptions


def _abort_error() -> type[Exception]:
    """The exception typer raises to abort (EOF at a prompt): click's ``Abort`` where the click module has it,
    else ``typer.exceptions.Abort`` (typer 0.2x moved it there out of its vendored click)."""
    abort = getattr(_click_exceptions(), "Abort", None)
    if abort is None:
        from typer.exceptions import Abort as abort
    return abort


def version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("g1fall")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


class OneLineErrors(TyperGroup):
    """The ``g1fall`` group with click's usage errors (unknown option, a value of the wrong type) as one line on
    stderr, exit code 2, instead of typer's usage box; used by the console script and CliRunner alike. Every
    command takes ``--version`` (the group's option, shared) and ``-h``."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        shown = next((p for p in self.params if p.name == "show_version"), None)
        if shown is not None:
            shown.expose_value = False  # an eager flag that exits; no command function takes it
            for command in self.commands.values():
                if shown not in command.params:
                    command.params.append(shown)

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode: bool = True, **extra):
        from g1fall.sim.files import release_all

        try:
            return self._main(args, prog_name, complete_var, standalone_mode, **extra)
        finally:
            release_all()  # the folders a command locked (_lock) are free once it ends, in this process too

    def _main(self, args, prog_name, complete_var, standalone_mode: bool, **extra):
        from g1fall.bench.cluster import LOCAL

        args = optional_value(list(sys.argv[1:] if args is None else args), "--ray", LOCAL)
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        exceptions, abort = _click_exceptions(), _abort_error()
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except exceptions.NoArgsIsHelpError as exc:  # the help is printed already
            sys.exit(exc.exit_code)
        except exceptions.ClickException as exc:
            ctx = getattr(exc, "ctx", None)
            hint = f"; see {ctx.command_path} --help" if ctx is not None else ""
            message = " ".join(exc.format_message().split()).rstrip(".")
            err.print(f"[bold red]error:[/] {escape(message + hint)}", highlight=False, soft_wrap=True)
            sys.exit(exc.exit_code)
        except abort:
            err.print("aborted", highlight=False)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)


def optional_value(args: list[str], option: str, alone: str) -> list[str]:
    """``args`` with ``option`` given without a value (last, or followed by another option) as ``option=alone``:
    ``--ray`` alone is ``--ray local`` (click's options always take their value)."""
    out = list(args)
    for i, arg in enumerate(out):
        if arg == "--":
            break
        if arg == option and (i + 1 == len(out) or out[i + 1].startswith("-")):
            out[i] = f"{option}={alone}"
    return out


RAY_HELP = ("run on a Ray cluster (the extra: pip install 'g1fall\\[cluster]'): --ray alone starts a Ray instance "
            "on this machine; auto, ray://HOST:PORT or HOST:PORT join a running cluster (docs/cluster.md)")


def _connect(ctx: typer.Context, address: str | None):
    """Connected to the Ray cluster at ``address`` until the command ends (None: no cluster); one line, exit 2,
    for a cluster that cannot be used, before anything is written."""
    if address is None:
        return None
    from g1fall.bench import cluster

    try:
        return ctx.with_resource(cluster.connect(address))
    except cluster.ClusterError as exc:
        fail(str(exc))


# (command, option) -> the default its --help shows, computed when the help is drawn: read from the YAML file the
# value comes from (hyperparams/ppo.yml, tune.yml) or from the library, so that it is never a stale copy
LAZY_DEFAULTS: dict[tuple[str, str], Callable[[], str]] = {}


class HelpCommand(TyperCommand):
    """A command whose ``--help`` shows every option's effective default (:data:`LAZY_DEFAULTS`)."""

    def format_help(self, ctx, formatter) -> None:
        for param in self.params:
            lazy = LAZY_DEFAULTS.get((self.name, param.name))
            if lazy is not None:
                try:
                    param.show_default = lazy()
                except (OSError, ValueError, KeyError, TypeError, yaml.YAMLError) as exc:
                    param.show_default = f"unreadable here: {exc}"
        return super().format_help(ctx, formatter)


def _yaml_value(file: str, key: str):
    """``key`` (dotted) of a shipped YAML file: hyperparams/ppo.yml's G1Fall-v0 block, or tune.yml; the code's
    default where the file leaves it out."""
    from g1fall.sim.assets import HYPERPARAMS_DIR

    data = yaml.safe_load((HYPERPARAMS_DIR / file).read_text()) or {}
    node = data.get("G1Fall-v0", {}) if file == "ppo.yml" else data
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    if node is not None:
        return node
    if file == "ppo.yml":  # the YAML leaves it to the code's default
        from g1fall.learn import config as config_mod

        node = config_mod.TrainConfig()
        for part in key.split("."):
            node = getattr(node, part)
        return node
    from g1fall.learn import tune as tune_mod

    return getattr(tune_mod.Space(reward_weights={}), key)


def yaml_default(command: str, option: str, file: str, key: str, unit: str = "") -> None:
    """Register ``command --option``'s help default: ``key`` of ``hyperparams/FILE``."""
    def show() -> str:
        value = _yaml_value(file, key)
        text = f"{value:,}" if isinstance(value, int) and not isinstance(value, bool) else str(value)
        return f"{text}{unit}: {key} of hyperparams/{file}"

    LAZY_DEFAULTS[(command, option)] = show


app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, cls=OneLineErrors,
                  context_settings={"help_option_names": ["-h", "--help"]},
                  help="Train, tune and benchmark self-protective falling policies for the Unitree G1.")


def _show_version(value: bool) -> None:
    if value:
        print(f"g1fall {version()}")
        raise typer.Exit()


@app.callback()
def _root(
    show_version: Annotated[bool, typer.Option("--version", callback=_show_version, is_eager=True,
                                               help="Show g1fall's version and exit.")] = False,
) -> None:
    """g1fall: benchmark (evaluate), train and export fall-protection policies for the G1."""
    _check_mujoco_gl()  # every command imports mujoco, which raises on a MUJOCO_GL it does not know


def fail(message: str) -> None:
    """One line on stderr, exit code 2, no traceback."""
    err.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)


class LineProgress:
    """Where no terminal shows rich's bar (nohup logs, CI): a line when the first unit is done (the first measured
    estimate), then one a minute and one at the end, for each task; on ``file`` (default stdout). Takes the calls
    of :class:`rich.progress.Progress` that the commands make."""

    def __init__(self, every: float = 60.0, file=None):
        self.every, self.file = every, file
        self.tasks: list[dict] = []

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def add_task(self, description: str, total: int) -> int:
        now = time.monotonic()
        self.tasks.append({"what": description, "total": total, "done": 0, "t0": now, "last": now})
        return len(self.tasks) - 1

    def advance(self, task: int, advance: int = 1) -> None:
        t = self.tasks[task]
        first = t["done"] == 0
        t["done"] += advance
        now = time.monotonic()
        if first or now - t["last"] >= self.every or t["done"] >= t["total"]:
            t["last"] = now
            elapsed = now - t["t0"]
            left = elapsed / t["done"] * (t["total"] - t["done"])
            print(f"{t['what']}: {t['done']:,} / {t['total']:,} ({t['done'] / t['total']:.0%}), "
                  f"{elapsed / 60:.1f} min elapsed, ~{left / 60:.1f} min left", flush=True,
                  file=self.file or sys.stdout)


def note(message: str) -> None:
    """One line on stderr (never wrapped), e.g. what an interrupted command kept and how to go on."""
    err.print(escape(message), highlight=False, soft_wrap=True)


def _once(values: list, what: str) -> None:
    """Refuse a list value given twice (a config counted twice would weigh twice in every mean)."""
    seen = set()
    for v in values:
        if v in seen:
            fail(f"bad --{what} '{v:g}': given twice; accepted: each value once" if isinstance(v, float) else
                 f"bad --{what} '{v}': given twice; accepted: each value once")
        seen.add(v)


def _floats(values: list[str] | None, what: str) -> tuple[float, ...] | None:
    if not values:
        return None
    out = []
    for v in values:
        for part in v.split(","):
            try:
                out.append(float(part))
            except ValueError:
                fail(f"bad {what} '{part}'; accepted: numbers, e.g. --{what} 350 --{what} 550 or --{what} 350,550")
    _once(out, what)
    return tuple(out)


def _strings(values: list[str] | None, what: str) -> tuple[str, ...] | None:
    if not values:
        return None
    out = [p.strip() for v in values for p in v.split(",")]
    if not all(out):  # "", "," or "a,,b": an empty name would otherwise drop the option and run them all
        fail(f"bad --{what} {','.join(values)!r}: an empty name; accepted: names, e.g. --{what} A,B")
    _once(out, what)
    return tuple(out)


def _path(text: str | Path) -> Path:
    """An output path option's value: never empty (``--out ""`` would be the current folder)."""
    if isinstance(text, str) and not text.strip():
        raise typer.BadParameter("an empty path; accepted: a path, e.g. . for the current folder")
    return Path(text)


# upper bounds of the numeric options (each says so in its --help): far above any real run, low enough that a typo
# fails here in one line instead of running for ever
MAX_ROLLOUTS = 10_000  # per config (the paper: 98 to 112)
MAX_WORKERS = 256
MAX_SEED = 2**32 - 1  # numpy's seed range (g1fall.learn.tune.MAX_SEED, a space file's seeds)
MAX_TRIALS = 10_000
MAX_JOBS = 256
NAME_MAX = 255  # bytes of a file name (ext4, XFS, APFS, NTFS)
MAX_SECONDS, MAX_BEFORE = 30.0, 1.0  # render: seconds after the event, before it (stance-push's pre-event phase)
MIN_PIXELS, MAX_WIDTH, MAX_HEIGHT = 16, 1920, 1080  # render: per algorithm (the offscreen buffer is sized to it)
MAX_MINUTES = 24 * 60.0  # detector --minutes

# the scenarios each grid option changes; given for none of the chosen scenarios, it would be silently ignored
APPLIES = {"--forces": ("stance-push", "walk-push"), "--directions": ("stance-push", "walk-push"),
           "--bodies": ("stance-push", "walk-push"), "--push-duration": ("stance-push", "walk-push"),
           "--push-profile": ("stance-push", "walk-push"), "--speeds": ("walk-push", "walk-break"),
           "--broken": ("walk-break",)}


def _check_applies(scenarios: tuple[str, ...], given: dict[str, object]) -> None:
    """Refuse a grid option that none of ``scenarios`` uses (``--broken`` with stance-push, ...)."""
    for option, value in given.items():
        if value is not None and value != [] and not set(APPLIES[option]) & set(scenarios):
            fail(f"{option} does not apply to {', '.join(scenarios)}; accepted: {option} with --scenario "
                 f"{' or '.join(APPLIES[option])} (or all)")


def _check_seed(seed: int) -> None:
    if not 0 <= seed <= MAX_SEED:
        fail(f"bad --seed {seed}; accepted: an integer >= 0 and <= {MAX_SEED}")


def _check_rollouts(rollouts: int) -> None:
    if not 1 <= rollouts <= MAX_ROLLOUTS:
        fail(f"bad --rollouts {rollouts}; accepted: an integer >= 1 and <= {MAX_ROLLOUTS:,}")


def _check_mujoco_gl() -> None:
    """MUJOCO_GL as mujoco reads it when imported (which raises on any other value): one line instead."""
    value = os.environ.get("MUJOCO_GL", "").strip().lower()
    accepted = ("egl", "osmesa", "glx", "glfw", "disable", "disabled", "off", "false", "0", "enable", "enabled", "on",
                "true", "1", "")
    if value not in accepted:
        fail(f"bad MUJOCO_GL '{os.environ['MUJOCO_GL']}'; accepted: egl (the default for render), osmesa, glx, glfw, "
             "or unset")


def _check_policy_path(policy: str) -> None:
    """--policy: an existing .onnx file or a folder (a run folder is checked when it is loaded)."""
    if not policy:
        return
    path = Path(policy)
    if not path.exists():
        fail(f"policy '{policy}' not found; accepted: an exported .onnx file or a g1fall train run folder")
    if not path.is_dir() and path.suffix != ".onnx":
        fail(f"bad --policy '{policy}': neither an .onnx file nor a folder; accepted: an exported .onnx file or a "
             "g1fall train run folder")


TRUST_PICKLE_HELP = ("read the VecNormalize pickles (.pkl) of a run folder written before g1fall wrote .npz "
                     "statistics: a pickle runs whatever code it holds, so only for run folders you made yourself")


@dataclasses.dataclass
class Exported:
    """Learned policies given as run folders, exported to a staging folder outside the output (``specs`` name
    those files); :meth:`put` copies them to where they are kept, once every check has passed, so that a refused
    command has written nothing there."""

    specs: list
    moves: dict[str, tuple[str, Path]]  # staged file -> (run folder, where it is kept)

    def put(self, specs: list) -> list:
        """``specs`` (the staged ones, or specs made from them) with the kept files in place of the staged."""
        from g1fall.sim.files import write_atomic

        for staged, (run_dir, kept) in self.moves.items():
            try:
                kept.parent.mkdir(parents=True, exist_ok=True)
                write_atomic(kept, lambda tmp, src=staged: shutil.copyfile(src, tmp))
            except OSError as exc:
                fail(f"cannot write '{kept}': {exc.strerror or exc}")
            note(f"exported run folder {run_dir} → {kept}")
        return [dataclasses.replace(s, policy=str(self.moves[str(s.policy)][1])) if str(s.policy) in self.moves
                else s for s in specs]


def _exported(specs: list, folder: Path, trust_pickle: bool = False) -> Exported:
    """``specs`` with every learned policy given as a training run folder exported once (to
    ``folder/<name>.onnx`` by :meth:`Exported.put`): the benchmark always evaluates the file that would ship (its
    sha256 is what a ``--resume`` checks). A run folder with pickled statistics is one line without
    ``trust_pickle``."""
    from g1fall.bench.benchmark import A0_SUFFIX

    files: dict[str, Path] = {}
    for s in specs:
        if isinstance(s.policy, (str, Path)) and s.policy and Path(s.policy).is_dir():
            files.setdefault(str(s.policy), folder / f"{s.name.removesuffix(A0_SUFFIX)}.onnx")
    if not files:
        return Exported(list(specs), {})
    from g1fall.bench.controllers import PolicyError
    from g1fall.learn.export import export

    staging = Path(tempfile.mkdtemp(prefix="g1fall-export-"))
    atexit.register(shutil.rmtree, staging, True)
    moves: dict[str, tuple[str, Path]] = {}
    for run_dir, kept in files.items():
        staged = staging / f"{len(moves)}_{kept.name}"
        try:
            export(Path(run_dir), staged, trust_pickle=trust_pickle, warn=lambda line: note(f"warning: {line}"))
        except PolicyError as exc:
            fail(str(exc))
        moves[str(staged)] = (run_dir, kept)
    staged_of = {run_dir: staged for staged, (run_dir, _) in moves.items()}
    return Exported([dataclasses.replace(s, policy=staged_of[str(s.policy)]) if str(s.policy) in staged_of else s
                     for s in specs], moves)


def _lock(folder: Path, what: str = "output folder"):
    """Lock ``folder`` for this command's life (:func:`g1fall.sim.files.lock_folder`); one line, exit 2, where
    another g1fall process holds it or it cannot be made."""
    from g1fall.sim.files import FolderInUse, lock_folder

    try:
        return lock_folder(folder)
    except FolderInUse as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"cannot write to {what} '{folder}': {exc.strerror or exc}")


def _check_out_file(path: Path, option: str, suffixes: tuple[str, ...]) -> None:
    """An output file: the right suffix and a folder it can be written to, checked before any work."""
    if path.suffix.lower() not in suffixes:
        fail(f"bad {option} '{path}'; accepted: a path ending in {' or '.join(suffixes)}")
    if path.is_dir():
        fail(f"bad {option} '{path}': a folder; accepted: a file path ending in {' or '.join(suffixes)}")
    _check_out_dir(path.parent, option)


def _check_out_dir(out: Path, option: str = "output folder") -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        what = option if option == "output folder" else f"the folder of {option}"
        fail(f"cannot write to {what} '{out}': {exc.strerror or exc}")


@contextlib.contextmanager
def stdout_to_stderr():
    """Everything written to stdout goes to stderr meanwhile, this process's and its workers' (file descriptor 1
    too): stdout is kept for the tables a --format csv/markdown run prints at the end."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def require_walker() -> None:
    """The walking policies (holosoma-inference's ONNX files), which every simulated rollout starts from: a plain
    ``pip install`` of g1fall cannot bring them (the package's own dependency list pulls a robot-side tree g1fall
    never imports), so a command that needs them says how to install them, in one line, before any work."""
    from g1fall.bench.scenarios import WALKER
    from g1fall.sim.assets import AssetError, walker_onnx

    try:
        walker_onnx(WALKER)
    except AssetError as exc:
        fail(f"{exc} (its own dependencies are not needed: g1fall reads only its walking policies)")


@app.command(cls=HelpCommand)
def evaluate(
    ctx: typer.Context,
    scenario: Annotated[str, typer.Option(help="stance-push, walk-push, walk-break or all")] = "stance-push",
    algorithm: Annotated[list[str] | None, typer.Option("--algorithm", "-a",
                         help="baseline, ztc, dpc, crouch, paper (the paper's method), ours, NAME=PATH (a "
                              "learned policy: .onnx or run folder) or NAME-a0 (its a = 0 controller); repeat",
                         show_default="the built-ins (paper where g1fall has its file), and the a = 0 controllers "
                                      "of ours and paper")] = None,
    rollouts: Annotated[int, typer.Option(help="rollouts per config (the paper: 98, 98, 112; at most 10,000)")] = 4,
    seed: Annotated[int, typer.Option(help="base seed (0 to 2^32 - 1); same seed, same numbers")] = 0,
    workers: Annotated[int | None, typer.Option(help="processes (at most 256); 0: one per core")] = None,
    out: Annotated[Path, typer.Option(help="output folder", parser=_path)] = Path("eval/latest"),
    resume: Annotated[bool, typer.Option(help="keep finished configs in --out and run the rest")] = False,
    replace: Annotated[list[str] | None, typer.Option(help="with --resume: rerun this algorithm (and its a = 0 "
                                                      "controller) afresh, e.g. a new --policy for ours beside "
                                                      "the baselines' kept results")] = None,
    paper_size: Annotated[bool, typer.Option(help="the paper's rollouts per scenario (98 / 98 / 112)")] = False,
    forces: Annotated[list[str] | None, typer.Option(help="push forces in N (0 = unperturbed run)")] = None,
    directions: Annotated[list[str] | None, typer.Option(help="push directions in degrees")] = None,
    bodies: Annotated[list[str] | None, typer.Option(help="pushed bodies: head, torso, pelvis")] = None,
    speeds: Annotated[list[str] | None, typer.Option(help="walking speeds in m/s")] = None,
    broken: Annotated[list[str] | None, typer.Option(help="broken actuators, e.g. right_knee")] = None,
    push_duration: Annotated[float | None, typer.Option(help="push duration in s, at most 2 (the old default: 0.2 with "
                                                             "--push-profile constant)")] = None,
    push_profile: Annotated[str | None, typer.Option(help="push force over time: half-sine (peak = --forces) or constant")] = None,
    window: Annotated[float | None, typer.Option(help="seconds recorded from the event (longer records the same "
                                                      "rollouts for longer, 1 to 20)")] = None,
    policy: Annotated[str, typer.Option(help="ONNX file or run folder for --algorithm ours",
                                        show_default="the shipped policy")] = "",
    trigger: Annotated[str, typer.Option(help="oracle (take over at the event), detector (when the fall detector "
                                                 "fires, the walker holding until then), both, or hold (DPC "
                                                 "holding from the event until hyperparams/release.yml fires)")] = "oracle",
    friction: Annotated[list[str] | None, typer.Option(help="floor friction (nominal 0.8); a list is one more factor")] = None,
    torso_mass_offset: Annotated[list[str] | None, typer.Option(help="kg added to the torso link")] = None,
    gain_scale: Annotated[list[str] | None, typer.Option(help="every PD gain: Kp ×S, Kd ×√S (all algorithms)")] = None,
    latency_ms: Annotated[list[str] | None, typer.Option(help="each new PD target applied MS later (whole 5 ms steps)")] = None,
    motor_strength: Annotated[list[str] | None, typer.Option(help="effort limits ×S")] = None,
    robustness: Annotated[bool, typer.Option(help="the robustness preset: 10 physics shifts one at a time beside "
                                                  "the nominal robot, on a subset of the grid (README)")] = False,
    fmt: Annotated[str, typer.Option("--format", help="table, csv or markdown: the result tables so, alone on "
                                                      "stdout (the other lines go to stderr)")] = "table",
    trust_pickle: Annotated[bool, typer.Option(help=TRUST_PICKLE_HELP)] = False,
    ray: Annotated[str | None, typer.Option(metavar="[ADDRESS]", help=RAY_HELP + "; each config a task of one "
                                            "CPU, the same files and numbers as here")] = None,
) -> None:
    """Run the paper's benchmark grids and print contact force, motion energy and actuation impulse."""
    from g1fall.bench import benchmark, scenarios

    _check_format(fmt)
    _check_rollouts(rollouts)
    _check_seed(seed)
    if workers is not None and not 0 <= workers <= MAX_WORKERS:
        fail(f"bad --workers {workers}; accepted: an integer >= 1, or 0 for one per core (at most {MAX_WORKERS})")
    if workers is not None and ray is not None:
        fail("--workers does not apply to --ray (each config is a task of one CPU, as many at once as the cluster "
             "has CPUs); accepted: --workers or --ray, not both")
    if trigger not in ("oracle", "detector", "both", "hold"):
        fail(f"unknown trigger '{trigger}'; accepted: oracle, detector, both, hold")
    _check_policy_path(policy)
    shift_options = {"friction": friction, "torso_mass_offset": torso_mass_offset, "gain_scale": gain_scale,
                     "latency_ms": latency_ms, "motor_strength": motor_strength}
    if robustness and any(shift_options.values()):
        given = ", ".join(f"--{k.replace('_', '-')}" for k, v in shift_options.items() if v)
        fail(f"--robustness runs its own physics shifts; accepted: --robustness or {given}, not both")
    try:
        names = scenarios.expand(scenario)
        _check_applies(names, {"--forces": forces, "--directions": directions, "--bodies": bodies,
                               "--push-duration": push_duration, "--push-profile": push_profile, "--speeds": speeds,
                               "--broken": broken})
        shifts = scenarios.ROBUSTNESS_SHIFTS if robustness else scenarios.shift_product(
            **{k: _floats(v, k.replace("_", "-")) for k, v in shift_options.items()})
        overrides = {k: v for k, v in dict(
            forces=_floats(forces, "forces"), directions=_floats(directions, "directions"),
            bodies=_strings(bodies, "bodies"), speeds=_floats(speeds, "speeds"),
            broken=_strings(broken, "broken")).items() if v}
        push = dict(push_duration=scenarios.DEFAULT_PUSH_DURATION if push_duration is None else push_duration,
                    push_profile=scenarios.DEFAULT_PUSH_PROFILE if push_profile is None else push_profile)
        recorded = scenarios.WINDOW if window is None else window
        cfgs = [c for s in names for c in scenarios.configs(s, scenarios.Grid(
            **{**(scenarios.ROBUSTNESS_GRID[s] if robustness else {}), **overrides}, **push, shifts=shifts,
            window=recorded))]
    except ValueError as exc:
        fail(str(exc))
    require_walker()
    try:
        base_specs = benchmark.parse_algorithms(algorithm or benchmark.default_algorithms(), policy)
    except benchmark.BenchmarkError as exc:
        fail(str(exc))
    on = _connect(ctx, ray)  # before the first write: an unreachable cluster has written nothing
    _lock(out)  # before the first write into it, held to the end
    exported = _exported(base_specs, out / "policies", trust_pickle)
    base_specs = exported.specs
    triggers = ("oracle", "detector") if trigger == "both" else (trigger,)
    n_rollouts = dict(scenarios.PAPER_ROLLOUTS) if paper_size else rollouts
    try:
        if not algorithm:
            base_specs = benchmark.with_a0_controllers(base_specs)
        benchmark.check_policies(base_specs)
        # every refusal of a --resume before the exported files go into --out (the check evaluate makes again)
        benchmark.check_run(cfgs, [dataclasses.replace(a, trigger=t) for a in base_specs for t in triggers
                                   if t == "oracle" or not a.walks_through], n_rollouts, seed, out, resume,
                            replace or ())
    except benchmark.BenchmarkError as exc:
        fail(str(exc))
    _check_out_dir(out)
    base_specs = exported.put(base_specs)
    workers = workers or os.cpu_count() or 1
    specs = [dataclasses.replace(a, trigger=t) for a in base_specs for t in triggers
             if t == "oracle" or not a.walks_through]

    # with --format csv/markdown stdout holds the tables alone: what a script reads
    say = console if fmt == "table" else err
    per = n_rollouts if isinstance(n_rollouts, dict) else {s: n_rollouts for s in names}
    again = set(replace or ())
    todo = sum(per[c.scenario] for c in cfgs for a in specs if not resume or a.name in again
               or a.name.removesuffix(benchmark.A0_SUFFIX) in again
               or not benchmark.raw_path(out, c, a.label).is_file())
    setup = {"scenarios": list(names), "window": recorded, "algorithms": [a.label for a in specs], "workers": workers,
             **({"ray_cpus": on.cpus} if on is not None else {})}
    say.print(f"[bold]g1fall evaluate[/] {', '.join(names)}: {len(cfgs)} configs × {len(base_specs)} algorithms, "
              f"{'paper-size' if paper_size else rollouts} rollouts/config ({todo:,} rollouts of one algorithm to "
              f"run), seed {seed}, {on.describe() if on is not None else f'{workers} workers'} → {out}"
              + (f" ({recorded:g} s recorded from the event)" if recorded != scenarios.WINDOW else ""))
    rec = benchmark.recorded_rate("evaluate", setup)
    if not todo:
        say.print("nothing to run: every result is in --out already", highlight=False)
    elif rec and rec.get("s_per_rollout"):
        say.print(f"estimated {benchmark.duration(todo * rec['s_per_rollout'])} at {rec['s_per_rollout']:.3f} s per "
                  f"rollout (measured on this machine {rec['when']}); the progress lines refine it", highlight=False)
    else:
        say.print("no rate recorded on this machine for this setup yet: the first estimate follows the first config",
                  highlight=False)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TimeRemainingColumn())
    # a log file gets lines: rich draws its bar there only once, at the end
    bar = (Progress(*columns, console=say, transient=False) if say.is_terminal else
           LineProgress(file=sys.stderr if fmt != "table" else None))
    t0 = time.monotonic()
    try:
        with bar:
            task = bar.add_task("configs", total=len(cfgs))
            summary = benchmark.evaluate(cfgs, specs, n_rollouts, seed, out, workers=workers, resume=resume,
                                         progress=lambda _c: bar.advance(task), replace=replace or (), ray=ray)
    except benchmark.BenchmarkError as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        note(f"interrupted: finished configs are kept in {out}; rerun the same command with --resume")
        raise typer.Exit(interrupt_code()) from None
    took = time.monotonic() - t0
    if todo and took > 1.0:  # for the next run's first estimate
        benchmark.record_rate("evaluate", setup, s_per_rollout=round(took / todo, 5))
    show(summary_sheets(summary), fmt)
    warn_unstable(summary)
    say.print(f"results: {out}/summary.json, metrics.csv, raw/")


def _scenario_default(name: str, unit: str = "") -> Callable[[], str]:
    def show() -> str:
        from g1fall.bench import scenarios

        return f"{getattr(scenarios, name)}{unit}"

    return show


LAZY_DEFAULTS.update({("evaluate", "workers"): lambda: f"one per core: {os.cpu_count()} here",
                      ("evaluate", "push_duration"): _scenario_default("DEFAULT_PUSH_DURATION", " s"),
                      ("evaluate", "push_profile"): _scenario_default("DEFAULT_PUSH_PROFILE"),
                      ("evaluate", "window"): _scenario_default("WINDOW", " s")})


PARAM_HELP = ("KEY=VALUE: a hyperparameter, KEY a dotted path into the hyperparams block (e.g. -p "
              "ppo.learning_rate=3e-4 -p n_envs=8; rl-zoo3's KEY:VALUE too); repeat; typed and checked as the YAML "
              "file is")


@app.command(cls=HelpCommand)
def train(
    hyperparams: Annotated[Path | None, typer.Option(
        help="YAML file (with --resume another file fine-tunes the run: its env, reward and curriculum settings "
             "apply from the checkpoint on)",
        show_default="hyperparams/ppo.yml; with --resume the run's config.yml")] = None,
    param: Annotated[list[str] | None, typer.Option("--param", "-p", help=PARAM_HELP + "; recorded in the run's "
                                                    "config.yml")] = None,
    timesteps: Annotated[int | None, typer.Option(help="env steps (whole rollouts of n_envs × ppo.n_steps: a "
                                                       "rest is rounded up, and said so; with --resume the total "
                                                       "to reach; at most 10,000,000,000)")] = None,
    n_envs: Annotated[int | None, typer.Option(help="parallel envs (1 to 1,024)")] = None,
    eval_freq: Annotated[int | None, typer.Option(help="env steps between selection evaluations, the first at "
                                                       "step 0 (0: none)")] = None,
    save_freq: Annotated[int | None, typer.Option(help="env steps between checkpoints (and one at the last "
                                                       "step)")] = None,
    device: Annotated[str, typer.Option(help="cpu, or cuda / cuda:N where torch sees a GPU: the policy and its "
                                             "update there, the envs stepping on the CPU")] = "cpu",
    seed: Annotated[int | None, typer.Option(help="seed of envs, networks and sampling (0 to 2^32 - 1)",
                                             show_default="0; with --resume the run's own")] = None,
    log_dir: Annotated[Path, typer.Option(help="runs go to LOG_DIR/ppo/G1Fall-v0_<n>/, the next free n "
                                               "(rl-zoo3's layout)", parser=_path)] = Path("logs"),
    resume: Annotated[Path | None, typer.Option(help="continue RUN_DIR from its last checkpoint")] = None,
    trust_pickle: Annotated[bool, typer.Option(help=TRUST_PICKLE_HELP + " (--resume)")] = False,
) -> None:
    """Train the fall-protection policy: PPO + ROA history encoder + LCP penalty, curriculum over p. Says the
    work and its estimated time before it starts, and the time left as it goes."""
    from g1fall.learn.config import MAX_ENVS, MAX_TIMESTEPS

    if timesteps is not None and not 1 <= timesteps <= MAX_TIMESTEPS:
        fail(f"bad --timesteps {timesteps}; accepted: an integer >= 1 and <= {MAX_TIMESTEPS:,}")
    if n_envs is not None and not 1 <= n_envs <= MAX_ENVS:
        fail(f"bad --n-envs {n_envs}; accepted: an integer 1..{MAX_ENVS}")
    if seed is not None:
        _check_seed(seed)
    if resume and not (resume / "config.yml").is_file():
        fail(f"cannot resume '{resume}': no config.yml there (expected a g1fall train run folder)")
    if resume:
        _lock(resume, "run folder")  # before the plan is printed: a run another process trains is one line
    require_walker()
    from g1fall.learn import config as config_mod

    try:
        cfg = config_mod.load(hyperparams or (resume / "config.yml" if resume else None))
    except config_mod.ConfigError as exc:
        fail(str(exc))
    from g1fall.learn import train as train_mod
    from g1fall.learn.vec_env import WorkerDied

    given = list(param or [])
    cfg = _overridden(cfg, given, config_mod, train_mod)
    for flag, key, value in (("--eval-freq", "train.eval_every", eval_freq),
                             ("--save-freq", "train.checkpoint_every", save_freq)):
        if value is not None:
            given.append(f"{key}={value}")
            try:
                cfg = train_mod.apply_overrides(cfg, [f"{key}={value}"], label=f"{flag} {value}")
            except config_mod.ConfigError as exc:
                fail(str(exc))
    try:
        device = train_mod.check_device(device)
        seed = train_mod.run_seed(resume, seed)
        total = timesteps or cfg.n_timesteps
        train_mod.check_schedule(cfg, total)
        if n_envs is not None:
            config_mod.check_rollout(n_envs, cfg.ppo.n_steps, "--n-envs x ppo.n_steps")
        if resume:
            train_mod.check_resume(resume, cfg, trust_pickle)
    except (train_mod.TrainError, config_mod.ConfigError) as exc:
        fail(str(exc))
    if resume is None:
        _check_out_dir(log_dir, "--log-dir")
    work = train_mod.plan(cfg, timesteps, n_envs, resume, device)
    if resume and work.steps <= work.start:  # PPO would stop before its first rollout
        fail(f"nothing to train: '{resume}' holds {work.start:,} env steps already and "
             f"{'--timesteps' if timesteps else 'its n_timesteps'} is {total:,}; accepted: --timesteps above "
             f"{work.start:,} (the total to reach)")
    console.print(f"[bold]g1fall train[/] {work.work()}; seed {seed}, device {device}", highlight=False)
    if given:
        console.print(f"overrides: {', '.join(given)} (recorded in the run's config.yml)", highlight=False)
    if timesteps is not None and (line := train_mod.rounding_note("--timesteps", timesteps, work.n_envs,
                                                                   work.n_steps, work.start)):
        console.print(line, highlight=False)
    console.print(work.estimate(), highlight=False)
    try:
        run = train_mod.train(cfg, log_dir, seed=seed, timesteps=timesteps, n_envs=n_envs, resume=resume,
                              warn=lambda line: note(f"warning: {line}"), device=device, trust_pickle=trust_pickle,
                              started=lambda folder: console.print(f"run folder: {folder}", highlight=False))
    except train_mod.TrainError as exc:
        fail(str(exc))
    except KeyboardInterrupt as exc:
        run_dir = getattr(exc, "run_dir", None)
        note(f"interrupted: a checkpoint was saved; continue with --resume {run_dir}" if run_dir else
             "interrupted before training started; nothing was kept")
        raise typer.Exit(interrupt_code()) from None
    except WorkerDied as exc:
        fail(f"{exc}; a checkpoint was saved: continue with --resume {getattr(exc, 'run_dir', None)}")
    console.print(f"run folder: {run}")


def _overridden(cfg, overrides: list[str], config_mod, train_mod):
    """``cfg`` with the ``-p`` overrides; a bad one is one line, exit 2."""
    try:
        return train_mod.apply_overrides(cfg, overrides)
    except config_mod.ConfigError as exc:
        fail(str(exc))


yaml_default("train", "timesteps", "ppo.yml", "n_timesteps")
yaml_default("train", "n_envs", "ppo.yml", "n_envs")
yaml_default("train", "eval_freq", "ppo.yml", "train.eval_every")
yaml_default("train", "save_freq", "ppo.yml", "train.checkpoint_every")


@app.command(cls=HelpCommand)
def export(
    run_dir: Annotated[Path, typer.Argument(help="a g1fall train run folder")],
    onnx: Annotated[Path, typer.Option(help="output .onnx file")] = Path("policy.onnx"),
    steps: Annotated[int | None, typer.Option(help="the checkpoint at STEPS env steps", show_default="the best model")] = None,
    average: Annotated[str, typer.Option(help="A,B,...: the weight average of the checkpoints at these env steps")] = "",
    hold_gate: Annotated[Path | None, typer.Option(help="a fault gate file (hyperparams/hold_gate.yml, the shipped "
                                                   "policy's): faults of its walker_faults leave the walker in control "
                                                   "until the fall detector fires, other faults at a slow walk meet "
                                                   "DPC's stiff hold until its release rule fires")] = None,
    fault_run: Annotated[Path | None, typer.Option(help="a second run folder: its network acts instead once an "
                                                   "actuator has failed (the fault network; the same action mapping "
                                                   "as RUN_DIR's)")] = None,
    fault_steps: Annotated[int | None, typer.Option(help="the fault run's checkpoint at these env steps",
                                                    show_default="its best model")] = None,
    trust_pickle: Annotated[bool, typer.Option(help=TRUST_PICKLE_HELP)] = False,
) -> None:
    """Export the deployment policy (history → action, normalisation folded in) as ONNX."""
    from g1fall.bench.controllers import PolicyError
    from g1fall.bench.detector import load_gate
    from g1fall.learn.export import export as export_run

    if not run_dir.is_dir():
        fail(f"run folder '{run_dir}' not found" if not run_dir.exists() else
             f"bad run folder '{run_dir}': a file; accepted: a g1fall train run folder")
    if onnx.suffix != ".onnx" or onnx.is_dir():
        fail(f"bad --onnx '{onnx}'; accepted: a file path ending in .onnx")
    if steps is not None and steps < 0:
        fail(f"bad --steps {steps}; accepted: an integer >= 0, the env steps of a checkpoint")
    averaged = None
    if average:
        if steps is not None:
            fail("--steps and --average exclude each other; accepted: one of them")
        try:
            averaged = [int(part) for part in average.split(",")]
        except ValueError:
            averaged = None
        if averaged is None or any(n < 0 for n in averaged):  # two distinct ones: load_average checks
            fail(f"bad --average '{average}'; accepted: two or more distinct checkpoint steps, e.g. 1000000,1500000")
    fault = None
    if fault_run is not None:
        if not fault_run.is_dir():
            fail(f"--fault-run '{fault_run}' not found" if not fault_run.exists() else
                 f"bad --fault-run '{fault_run}': a file; accepted: a g1fall train run folder")
        if fault_steps is not None and fault_steps < 0:
            fail(f"bad --fault-steps {fault_steps}; accepted: an integer >= 0, the env steps of a checkpoint")
        fault = (fault_run, fault_steps)
    elif fault_steps is not None:
        fail("--fault-steps without --fault-run; accepted: --fault-run RUN_DIR [--fault-steps N]")
    gate = None
    if hold_gate is not None:
        try:
            gate = load_gate(hold_gate)
        except ValueError as exc:
            fail(str(exc))
    try:
        path = export_run(run_dir, onnx, steps, averaged, hold_gate=gate, fault=fault, trust_pickle=trust_pickle,
                          warn=lambda line: note(f"warning: {line}"))
    except PolicyError as exc:
        fail(str(exc))
    console.print(f"wrote {path}")


@app.command(cls=HelpCommand)
def report(
    eval_dir: Annotated[Path, typer.Argument(help="a g1fall evaluate output folder")],
    out: Annotated[Path | None, typer.Option(help="figure folder", show_default="EVAL_DIR/report", parser=_path)] = None,
    compare: Annotated[str, typer.Option(help="A:B for the distribution difference", show_default="ours:dpc")] = "",
) -> None:
    """Draw the paper's figures (PNG) and one self-contained HTML report from an evaluation."""
    from g1fall.bench.report import ReportError
    from g1fall.bench.report import report as make_report

    pair = None
    if compare:
        parts = compare.split(":")
        if len(parts) != 2 or not all(parts):
            fail(f"bad --compare '{compare}'; accepted: two algorithms as A:B, e.g. ours:dpc")
        pair = (parts[0], parts[1])
    if eval_dir.is_dir():  # a missing one is refused by the report, with no folder made for it
        _lock(out or eval_dir / "report", "the report folder")
    try:
        path = make_report(eval_dir, out, pair)
    except ReportError as exc:
        fail(str(exc))
    console.print(f"wrote {path} and the PNG figures beside it")


@app.command(cls=HelpCommand)
def render(
    scenario: Annotated[str, typer.Option(help="stance-push, walk-push or walk-break")] = "stance-push",
    config: Annotated[str, typer.Option(help="config index in the scenario's grid or its id, e.g. 550N_90deg_head")] = "0",
    algorithm: Annotated[list[str] | None, typer.Option("--algorithm", "-a", help="repeat for side by side")] = None,
    policy: Annotated[str, typer.Option(help="ONNX file or run folder for --algorithm ours", show_default="the shipped policy")] = "",
    seed: Annotated[int, typer.Option(help="seed, as in g1fall evaluate (0 to 2^32 - 1)")] = 0,
    rollout: Annotated[int, typer.Option(help="rollout index within the config (below 10,000)")] = 0,
    seconds: Annotated[float, typer.Option(help="seconds after the event (at most 30)")] = 3.0,
    before: Annotated[float, typer.Option(help="seconds before the event (at most 1)")] = 0.5,
    fps: Annotated[int, typer.Option(help="frames per second (1 to 50)")] = 25,
    width: Annotated[int, typer.Option(help="pixels per algorithm (16 to 1920)")] = 480,
    height: Annotated[int, typer.Option(help="pixels (16 to 1080)")] = 360,
    out: Annotated[Path, typer.Option(help=".mp4 or .gif; a _strip.png of 6 snapshots is written beside it")] = Path(
        "fall.mp4"),
    trust_pickle: Annotated[bool, typer.Option(help=TRUST_PICKLE_HELP)] = False,
) -> None:
    """Render rollouts offscreen to a video, several algorithms side by side, plus a snapshot strip."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported; Mesa's software EGL needs no GPU
    from g1fall.bench import benchmark, scenarios

    algs = algorithm or ["ztc", "dpc"]
    _check_seed(seed)
    if not 0 <= rollout < MAX_ROLLOUTS:
        fail(f"bad --rollout {rollout}; accepted: an integer >= 0 and < {MAX_ROLLOUTS:,} (the rollout index within "
             "the config)")
    longest = max(len(name.encode()) for name in (out.name, f"{out.stem}_strip.png", f"{out.stem}_policies"))
    if longest > NAME_MAX:
        fail(f"bad --out '{out}': a file name of {longest} bytes with its _strip.png beside it; accepted: a file name "
             f"of at most {NAME_MAX - len('_strip.png')} bytes")
    if not 0 < seconds <= MAX_SECONDS:  # NaN included
        fail(f"bad --seconds {seconds:g}; accepted: 0 < seconds <= {MAX_SECONDS:g}")
    if not 0 <= before <= MAX_BEFORE:
        fail(f"bad --before {before:g}; accepted: 0 <= before <= {MAX_BEFORE:g} (the shortest pre-event phase)")
    if not 0 < fps <= 50:
        fail(f"bad --fps {fps}; accepted: 1..50 (the policy rate)")
    for name, value, most in (("--width", width, MAX_WIDTH), ("--height", height, MAX_HEIGHT)):
        if not MIN_PIXELS <= value <= most:
            fail(f"bad {name} {value}; accepted: {MIN_PIXELS}..{most} pixels")
    _check_policy_path(policy)
    require_walker()
    try:
        specs = benchmark.parse_algorithms(algs, policy)
        cfg = scenarios.find_config(scenario, config)
    except ValueError as exc:  # BenchmarkError included
        fail(str(exc))
    exported = _exported(specs, out.with_name(f"{out.stem}_policies"), trust_pickle)
    specs = exported.specs
    try:
        benchmark.check_policies(specs)
    except benchmark.BenchmarkError as exc:
        fail(str(exc))
    _check_out_file(out, "--out", (".mp4", ".gif"))
    specs = exported.put(specs)
    from g1fall.bench.render import RenderError
    from g1fall.bench.render import render as render_video

    console.print(f"[bold]g1fall render[/] {scenario} {cfg.id}: {', '.join(algs)} → {out}")
    try:
        video, strip = render_video(cfg, specs, out, seed=seed,
                                    rollout=rollout, seconds=seconds, before=before, fps=fps, width=width,
                                    height=height, progress=lambda name: console.print(f"  rendered {name}"))
    except (RenderError, benchmark.BenchmarkError) as exc:
        fail(str(exc))
    console.print(f"wrote {video} and {strip}")


@app.command(cls=HelpCommand)
def tune(
    ctx: typer.Context,
    trials: Annotated[int, typer.Option(help="run until the study holds this many finished trials (at most "
                                             "10,000)")] = 50,
    objective: Annotated[str, typer.Option(help="scalar (one score; rescores its best trials once finished) or "
                                                "multi (CF, E, AI Pareto front)")] = "scalar",
    study_name: Annotated[str, typer.Option(help="study name; rerun the same command to continue it")] = "reward-weights",
    storage: Annotated[str | None, typer.Option(help="postgresql://… or journal:FILE",
                                                show_default="SQLite: study.db in the study folder")] = None,
    n_jobs: Annotated[int, typer.Option(help="workers: processes on this machine, or with --ray tasks on the "
                                             "cluster (at most 256)")] = 1,
    timesteps_per_trial: Annotated[int | None, typer.Option(help="training budget of each trial (whole rollouts "
                                                                 "of n_envs × ppo.n_steps: a rest is rounded up, "
                                                                 "and said so; at most 10,000,000,000)")] = None,
    space: Annotated[Path | None, typer.Option(help="search space YAML",
                                               show_default="hyperparams/tune.yml")] = None,
    hyperparams: Annotated[Path | None, typer.Option(help="base hyperparams", show_default="hyperparams/ppo.yml")] = None,
    param: Annotated[list[str] | None, typer.Option("--param", "-p", help=PARAM_HELP + ", on the base "
                                                    "hyperparams")] = None,
    tune_ppo: Annotated[bool, typer.Option(help="also search the PPO parameters of the space file")] = False,
    seed: Annotated[int, typer.Option(help="sampler and training seed (0 to 2^32 - 1)")] = 0,
    log_dir: Annotated[Path | None, typer.Option(help="the study folder: study.db, trials.csv, best.yml, the "
                                                      "figures and the trials' runs/",
                                                 show_default="logs/tune/STUDY_NAME", parser=_path)] = None,
    fmt: Annotated[str, typer.Option("--format", help="table, csv or markdown: the best-trials table so, alone on "
                                                      "stdout (the other lines go to stderr)")] = "table",
    ray: Annotated[str | None, typer.Option(metavar="[ADDRESS]", help=RAY_HELP + "; each of the --n-jobs workers "
                                            "runs its trials as tasks there, on --storage")] = None,
    cpus_per_trial: Annotated[int | None, typer.Option(help="with --ray: the CPUs each trial gets (its training's "
                                                            "env processes use them)", show_default="1")] = None,
) -> None:
    """Search the reward weights with Optuna against the benchmark's damage metrics (relative to the best scripted
    controller on a selection subset off the README's grids). Says the work and its estimated time before it
    starts, and a line with the study's ETA after each trial."""
    _check_format(fmt)
    if not 1 <= trials <= MAX_TRIALS:
        fail(f"bad --trials {trials}; accepted: an integer >= 1 and <= {MAX_TRIALS:,}")
    if not 1 <= n_jobs <= MAX_JOBS:
        fail(f"bad --n-jobs {n_jobs}; accepted: an integer >= 1 and <= {MAX_JOBS}")
    _check_seed(seed)
    if cpus_per_trial is not None and ray is None:
        fail("--cpus-per-trial applies to --ray only (a local trial uses the cores of its hyperparams' n_workers); "
             "accepted: --ray [ADDRESS] --cpus-per-trial N, or no --cpus-per-trial")
    require_walker()
    from g1fall.learn import config as config_mod
    from g1fall.learn import train as train_mod
    from g1fall.learn import tune as tune_mod

    if timesteps_per_trial is not None and not 1 <= timesteps_per_trial <= config_mod.MAX_TIMESTEPS:
        fail(f"bad --timesteps-per-trial {timesteps_per_trial}; accepted: an integer >= 1 and <= "
             f"{config_mod.MAX_TIMESTEPS:,}")

    if objective not in tune_mod.OBJECTIVES:
        fail(f"unknown objective '{objective}'; accepted: {', '.join(tune_mod.OBJECTIVES)}")
    say = console if fmt == "table" else err
    try:
        tune_mod.check_base_overrides([train_mod.parse_override(p)[0] for p in param or []])
        base = _overridden(config_mod.load(hyperparams), list(param or []), config_mod, train_mod)
        settings = tune_mod.TuneSettings(
            study_name=study_name, log_dir=Path("logs"), base_cfg=base, space=tune_mod.load_space(space),
            objective=objective, trials=trials, storage=storage, n_jobs=n_jobs, seed=seed, tune_ppo=tune_ppo,
            timesteps_per_trial=timesteps_per_trial, folder=log_dir, ray=ray, cpus_per_trial=cpus_per_trial or 1,
        )
        tune_mod.check_storage(settings.storage_url)
        tune_mod.check_folder(settings)
        on = _connect(ctx, ray)  # before the first write: an unreachable cluster has written nothing
        if not settings.storage_url.startswith(tune_mod.SHARED_STORAGES):
            _lock(settings.study_dir)  # one g1fall tune per study folder (--n-jobs for more workers on this machine)
        # else: a database or journal is made for several processes joining one study (as on several machines);
        # each writes the study folder's files whole from the storage, through temporary files, so they agree
        if storage is None:
            _check_out_dir(settings.study_dir)
        work = tune_mod.plan(settings)
        say.print(f"[bold]g1fall tune[/] study '{study_name}' ({objective}) in {settings.study_dir}: {trials} trials, "
                  f"storage {tune_mod.mask_url(settings.storage_url)}"
                  + (f", {n_jobs} worker{'s' * (n_jobs != 1)} on {on.describe()}, {settings.cpus_per_trial} "
                     f"CPU{'s' * (settings.cpus_per_trial != 1)} a trial" if on else ""),
                  highlight=False)
        if timesteps_per_trial is not None and (line := train_mod.rounding_note(
                "--timesteps-per-trial", timesteps_per_trial, settings.space.n_envs, base.ppo.n_steps)):
            say.print(line, highlight=False)
        if param:
            say.print(f"base overrides: {', '.join(param)} (part of the study's settings)", highlight=False)
        say.print(work.work(settings), highlight=False)
        say.print(work.estimate(settings), highlight=False)
        with stdout_to_stderr() if fmt != "table" else contextlib.nullcontext():
            study = tune_mod.run(settings)
    except (config_mod.ConfigError, tune_mod.TuneError) as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        note("interrupted: finished trials are stored; rerun the same command to continue the study")
        raise typer.Exit(interrupt_code()) from None
    say.print(study_line(study, trials, tune_mod), highlight=False)
    show([tune_sheet(study, tune_mod, settings.space)], fmt)
    say.print(f"best hyperparams: {settings.study_dir / 'best.yml'}; all trials: {settings.study_dir / 'trials.csv'}",
              highlight=False)


yaml_default("tune", "timesteps_per_trial", "tune.yml", "timesteps_per_trial")


def study_line(study, trials: int, tune_mod) -> str:
    """How far the study is: finished trials of the budget, by state (failed ones do not count)."""
    n = {state.name: k for state, k in tune_mod.state_counts(study.get_trials(deepcopy=False)).items()}
    done = sum(n[state.name] for state in tune_mod.FINISHED)
    failed = f"; {n['FAIL']} failed, which do not count" if n["FAIL"] else ""
    verdict = "finished: rerunning the command starts no trial" if done >= trials else "rerun the command to go on"
    return (f"study '{study.study_name}': {done} of {trials} trials finished ({n['COMPLETE']} complete, "
            f"{n['PRUNED']} pruned{failed}); {verdict}")


def tune_sheet(study, tune_mod, space) -> Sheet:
    """The best trial(s); for a finished scalar study, the rescored trials by their mean over the subset seeds
    (the first row is best.yml's)."""
    rescored = tune_mod.confirmed(study, space)
    means = {t.number: m for t, m in rescored}
    trials = [t for t, _ in rescored] or tune_mod.best_trials(study)
    seeds = ", ".join(str(x) for x in (space.seed, *space.confirm_seeds))
    sheet = Sheet(f"best trial(s) of '{study.study_name}' (1.0 = as good as the best scripted controller, DPC or the "
                  "crouch, per metric)" + (f"; rescored at subset seeds {seeds}" if means else ""),
                  [(col, "right") for col in ("trial", "score", *(("mean score",) if means else ()), "CF/ref",
                                              "E/ref", "AI/ref")])
    for t in trials:
        a = t.user_attrs
        sheet.rows.append([str(t.number), f"{a.get('score', float('nan')):.3f}",
                           *((f"{means[t.number]:.3f}",) if means else ()),
                           *(f"{a.get(k, float('nan')):.3f}" for k in
                             ("contact_force_vs_scripted", "motion_energy_vs_scripted", "actuation_impulse_vs_scripted"))])
    return sheet


@app.command("detector", cls=HelpCommand)
def detector_cmd(
    config: Annotated[Path | None, typer.Option(help="detector thresholds", show_default="hyperparams/detector.yml")] = None,
    rollouts: Annotated[int, typer.Option(help="rollouts per benchmark config (at most 10,000)")] = 2,
    minutes: Annotated[float, typer.Option(help="minutes of unperturbed standing and walking per speed (at "
                                               "most 1440)")] = 10.0,
    seed: Annotated[int, typer.Option(help="seed (0 to 2^32 - 1)")] = 0,
    out: Annotated[Path, typer.Option(help="JSON file for the figures")] = Path("eval/detector.json"),
) -> None:
    """Measure the fall detector: detection rate and latency on the grids, false alarms when unperturbed."""
    import json

    from g1fall.bench import deploy, detector

    _check_rollouts(rollouts)
    if not 0 < minutes <= MAX_MINUTES:  # NaN included
        fail(f"bad --minutes {minutes:g}; accepted: 0 < minutes <= {MAX_MINUTES:g}")
    _check_seed(seed)
    require_walker()
    try:
        cfg = detector.load_config(config)
    except ValueError as exc:
        fail(str(exc))
    _check_out_file(out, "--out", (".json",))
    res = deploy.measure_detector(cfg, rollouts, seed, minutes, progress=lambda s: console.print(f"  done: {s}"))
    out.write_text(json.dumps(res, indent=1))
    from rich.table import Table

    table = Table(title="fall detector (pelvis IMU, 50 Hz)", title_justify="left")
    for col in ("set", "falls", "detected", "median latency (s)", "p90 (s)", "false alarms"):
        table.add_column(col, justify="right")
    for scenario, g in res["grids"].items():
        table.add_row(scenario, str(g["falls"]), f"{g['detection_rate']:.1%}" if g["falls"] else "-",
                      f"{g['median_latency_s']:.3f}" if g["median_latency_s"] is not None else "-",
                      f"{g['p90_latency_s']:.3f}" if g["p90_latency_s"] is not None else "-",
                      f"{g['alarms_without_fall'] + g['pre_event_alarms']} (of {g['rollouts_without_fall']} not falling)")
    for speed, u in res["unperturbed"].items():
        table.add_row(f"unperturbed {speed} m/s, {u['seconds'] / 60:g} min", "-", "-", "-", "-", str(u["alarms"]))
    m = res["mild_pushes"]
    table.add_row("mild pushes (150 N, 0.1 s)", "-", "-", "-", "-", f"{m['false_alarms']} (of {m['not_toppled']} not toppled)")
    console.print(table)
    console.print(f"figures: {out}")


@app.command("deploy-sim", cls=HelpCommand)
def deploy_sim(
    scenario: Annotated[str, typer.Option(help="stance-push, walk-push or walk-break")] = "walk-push",
    config: Annotated[str, typer.Option(help="config index or id in the scenario's grid")] = "0",
    algorithm: Annotated[str, typer.Option("--algorithm", "-a",
                         help="fall controller the detector switches to: ours, dpc, crouch, ztc")] = "dpc",
    policy: Annotated[str, typer.Option(help="ONNX file or run folder for --algorithm ours", show_default="the shipped policy")] = "",
    rollouts: Annotated[int, typer.Option(help="rollouts (at most 10,000)")] = 4,
    seed: Annotated[int, typer.Option(help="seed (0 to 2^32 - 1)")] = 0,
    out: Annotated[Path, typer.Option(help="output folder (the same files as g1fall evaluate)",
                                      parser=_path)] = Path("eval/deploy"),
    trust_pickle: Annotated[bool, typer.Option(help=TRUST_PICKLE_HELP)] = False,
) -> None:
    """Walker runs, the perturbation comes, the detector switches to the fall controller; oracle beside it."""
    from g1fall.bench import benchmark, scenarios

    if algorithm not in ("ours", "dpc", "crouch", "ztc"):
        fail(f"unknown fall controller '{algorithm}'; accepted: ours, dpc, crouch, ztc")
    _check_rollouts(rollouts)
    _check_seed(seed)
    if policy and algorithm != "ours":
        fail(f"--policy does not apply to --algorithm {algorithm}; accepted: --policy with --algorithm ours")
    _check_policy_path(policy)
    require_walker()
    specs = [benchmark.AlgorithmSpec(algorithm, policy, "oracle"), benchmark.AlgorithmSpec(algorithm, policy, "detector"),
             benchmark.AlgorithmSpec("baseline")]
    try:
        cfg = scenarios.find_config(scenario, config)
    except ValueError as exc:
        fail(str(exc))
    _lock(out)
    exported = _exported(specs, out / "policies", trust_pickle)
    specs = exported.specs
    try:
        benchmark.check_policies(specs)
    except benchmark.BenchmarkError as exc:
        fail(str(exc))
    _check_out_dir(out)
    specs = exported.put(specs)
    try:
        summary = benchmark.evaluate([cfg], specs, rollouts, seed, out, workers=1)
    except benchmark.BenchmarkError as exc:
        fail(str(exc))
    show([summary_sheet(summary)], "table")
    warn_unstable(summary)
    det = summary[scenario][f"{algorithm}@det"]
    console.print(f"detector: fired in {det.get('detected_rate', 0):.0%} of rollouts, median "
                  f"{det.get('median_trigger_latency') or float('nan'):.3f} s after the event")


def _robot_link_checks(network_interface: str, domain_id: int) -> None:
    """The extra ``robot`` installed, a network interface of this machine and a DDS domain id: one line each."""
    from g1fall.robot import dds

    try:
        dds.require_sdk()
        dds.check_link(network_interface, domain_id)
    except dds.RobotError as exc:
        fail(str(exc))


@app.command("deploy", cls=HelpCommand)
def deploy_cmd(
    network_interface: Annotated[str, typer.Option(help="the network interface wired to the robot (lo: a sim-bridge "
                                                        "on this machine)")],
    domain_id: Annotated[int, typer.Option(help="DDS domain id, 0..232 (the robot's is 0)")] = 0,
    policy: Annotated[str, typer.Option(help="the fall policy: an exported .onnx file",
                                        show_default="the shipped policy")] = "",
    speed: Annotated[float, typer.Option(help="the walker's commanded walking speed in m/s, 0..1 (0: it stands)")] = 0.0,
    arm: Annotated[bool, typer.Option(help="arm at once; without it the runtime stays in damping until Enter is "
                                           "pressed in its terminal")] = False,
    seconds: Annotated[float, typer.Option(help="end (in damping) after this many seconds; 0: at Ctrl-C or "
                                                "SIGTERM")] = 0.0,
    stale_ms: Annotated[float, typer.Option(help="damp for good when no LowState_ came for this long (ms)")] = 50.0,
    stand_seconds: Annotated[float, typer.Option(help="seconds from the armed pose to the default pose")] = 2.0,
    log: Annotated[Path, typer.Option(help="folder of the tick logs (one subfolder per run)", parser=_path)]
    = Path("logs/deploy"),
) -> None:
    """On the robot: walker → fall detector → fall policy at 50 Hz over Unitree's DDS (rt/lowstate in, rt/lowcmd
    out), from damping through an explicit arm step. Nothing here is random (no --seed)."""
    _robot_link_checks(network_interface, domain_id)
    from g1fall.robot import dds, runtime
    from g1fall.sim.assets import AssetError, shipped_policy

    require_walker()
    try:
        fall_policy = runtime.check_policy(policy or shipped_policy())
    except (runtime.RobotError, AssetError) as exc:
        fail(str(exc))
    if not 0.0 <= speed <= 1.0:  # NaN included
        fail(f"bad --speed {speed:g}; accepted: 0 <= speed <= 1 m/s (0: the walker stands)")
    if not 1.0 <= stale_ms <= 1000.0:
        fail(f"bad --stale-ms {stale_ms:g}; accepted: 1 <= ms <= 1000 (two LowState_ periods or more)")
    if not 0.5 <= stand_seconds <= 30.0:
        fail(f"bad --stand-seconds {stand_seconds:g}; accepted: 0.5 <= seconds <= 30")
    if not 0.0 <= seconds <= 86_400.0:
        fail(f"bad --seconds {seconds:g}; accepted: 0 (until Ctrl-C) or up to 86400")
    _check_out_dir(log, "--log")
    folder = log / time.strftime("%Y%m%d-%H%M%S")
    n = 1
    while folder.exists():
        folder, n = log / f"{time.strftime('%Y%m%d-%H%M%S')}-{n}", n + 1
    try:
        link = dds.Link(network_interface, domain_id)
    except dds.RobotError as exc:
        fail(str(exc))
    stack = runtime.FallStack(fall_policy, speed=speed, stand_seconds=stand_seconds)
    tick_log = runtime.TickLog(folder, {"policy": str(policy or shipped_policy()), "speed": speed,
                                        "network_interface": network_interface, "domain_id": domain_id,
                                        "stale_ms": stale_ms})
    codec = runtime.Messages(dds.reading_of, dds.low_cmd, dds.LOWSTATE_TOPIC)
    rt = runtime.Runtime(stack, link, codec, tick_log, stale_after=stale_ms / 1000.0,
                         say=lambda line: console.print(line, highlight=False, soft_wrap=True))
    console.print(f"g1fall deploy on {network_interface}, domain {domain_id}: damping; tick log {folder}",
                  highlight=False, soft_wrap=True)
    pressed = _arm_key(arm)
    try:
        rt.run(seconds or math.inf, arm=pressed, stop=lambda: False)
        rt.damp_out()
    except KeyboardInterrupt:
        rt.damp_out()
        tick_log.close()
        console.print(f"stopped in damping; tick log {folder} (g1fall deploy-log {folder})", highlight=False,
                      soft_wrap=True)
        raise typer.Exit(interrupt_code()) from None
    tick_log.close()
    console.print(f"done in damping; tick log {folder} (g1fall deploy-log {folder})", highlight=False, soft_wrap=True)


def _arm_key(armed: bool) -> Callable[[], bool]:
    """What says "arm": ``--arm`` (at once), else Enter pressed in the terminal (a thread waits for it)."""
    import threading

    if armed:
        return lambda: True
    if not sys.stdin.isatty():
        note("not armed: stdin is no terminal; pass --arm to arm without a key press")
        return lambda: False
    pressed = threading.Event()

    def wait() -> None:
        with contextlib.suppress(EOFError, OSError):
            sys.stdin.readline()
            pressed.set()

    threading.Thread(target=wait, daemon=True).start()
    note("press Enter to arm (stand up slowly, then walk); Ctrl-C: damping and exit")
    return pressed.is_set


@app.command("sim-bridge", cls=HelpCommand)
def sim_bridge_cmd(
    scenario: Annotated[str, typer.Option(help="stance-push, walk-push or walk-break")] = "walk-push",
    config: Annotated[str, typer.Option(help="config index or id in the scenario's grid")] = "0",
    rollout: Annotated[int, typer.Option(help="which of the benchmark's seeded rollouts of the config to play")] = 0,
    seed: Annotated[int, typer.Option(help="seed (0 to 2^32 - 1), the benchmark's")] = 0,
    network_interface: Annotated[str, typer.Option(help="the interface g1fall deploy uses")] = "lo",
    domain_id: Annotated[int, typer.Option(help="DDS domain id, 0..232")] = 0,
    wait: Annotated[float, typer.Option(help="seconds to wait for the runtime's walker")] = 120.0,
    lockstep: Annotated[bool, typer.Option(help="four physics steps per LowCmd_ received, then the state (the "
                                                "benchmark's tick, whatever this machine's load); default: real time, "
                                                "a LowState_ every physics step")] = False,
    out: Annotated[Path, typer.Option(help="output folder: the rollouts and the benchmark's result files",
                                      parser=_path)] = Path("eval/sim-bridge"),
) -> None:
    """A simulated G1 on the robot's DDS topics: the benchmark's world, its motor PD at 200 Hz in real time, the
    scenario's push or actuator failure, the benchmark's metrics (label 'deploy')."""
    _robot_link_checks(network_interface, domain_id)
    import numpy as np

    from g1fall.bench import scenarios
    from g1fall.bench.metrics import METRICS
    from g1fall.robot import bridge, dds

    try:
        cfg = scenarios.find_config(scenario, config)
    except ValueError as exc:
        fail(str(exc))
    if not 0 <= rollout < MAX_ROLLOUTS:
        fail(f"bad --rollout {rollout}; accepted: 0 <= rollout < {MAX_ROLLOUTS:,}")
    _check_seed(seed)
    if not 1.0 <= wait <= 3600.0:
        fail(f"bad --wait {wait:g}; accepted: 1 <= seconds <= 3600")
    _lock(out)
    _check_out_dir(out)
    try:
        link = dds.Link(network_interface, domain_id, robot=True)
    except dds.RobotError as exc:
        fail(str(exc))
    sim = bridge.SimBridge(cfg, seed, rollout, link, say=lambda line: console.print(line, highlight=False))
    console.print(f"sim-bridge on {network_interface}, domain {domain_id}: {scenario} {cfg.id}, rollout {rollout}; "
                  f"on the gantry until g1fall deploy arms", highlight=False, soft_wrap=True)
    try:
        played = sim.run(wait, lockstep=lockstep)
    except dds.RobotError as exc:
        fail(str(exc))
    result = bridge.save_rollout(out, cfg, rollout, played, sim.world.dt)
    a, stats = played["arrays"], played["stats"]
    trig = float(a["trigger_time"])
    console.print(f"fell {bool(a['fell'])}; takeover {trig:.3f} s after the event" if np.isfinite(trig) else
                  f"fell {bool(a['fell'])}; no takeover in the window", highlight=False)
    console.print(f"{len(result['fell'])} rollout(s) in {out}: " + ", ".join(
        f"{m} {float(result[m].mean()):.4g}" for m in METRICS) + f", fall rate {float(result['fell'].mean()):.2f}; "
                  f"real-time factor {stats['realtime_factor']:.3f}, {stats['late_steps']} late steps, "
                  f"{stats['bad_crc']} commands with a bad CRC", highlight=False, soft_wrap=True)


@app.command("deploy-log", cls=HelpCommand)
def deploy_log_cmd(
    log: Annotated[Path, typer.Argument(help="a tick log folder of g1fall deploy", parser=_path)],
    plot: Annotated[Path | None, typer.Option(help="a .png of tilt, route and tick times", parser=_path)] = None,
) -> None:
    """The runtime's figures from a tick log: tick times, loop jitter, routes, takeover; optionally a plot."""
    import json

    from g1fall.robot import runtime

    try:
        info, rows = runtime.read_log(log)
    except runtime.RobotError as exc:
        fail(str(exc))
    if plot is not None:
        _check_out_file(plot, "--plot", (".png",))
    figures = runtime.log_metrics(rows)
    console.print_json(json.dumps(figures))
    if plot is not None:
        runtime.plot_log(rows, plot)
        console.print(f"plot: {plot}", highlight=False)


# ---------------------------------------------------------------------------- tables
FORMATS = ("table", "csv", "markdown")
GOOD, BAD = "bold green", "red"


@dataclasses.dataclass
class Sheet:
    """A result table before it is drawn: a title, columns (name, justify) and rows of cells (text, or (text,
    style)); drawn as a rich table, CSV or Markdown (:func:`show`) with the same cell texts."""

    title: str
    columns: list[tuple[str, str]]
    rows: list[list[str | tuple[str, str]]] = dataclasses.field(default_factory=list)

    def texts(self) -> list[list[str]]:
        return [[c if isinstance(c, str) else c[0] for c in row] for row in self.rows]


def rich_table(sheet: Sheet):
    from rich.table import Table

    table = Table(title=sheet.title, title_justify="left")
    for name, justify in sheet.columns:
        # a cell too narrow for its number folds onto the next line rather than ending in "…": every digit stays
        table.add_column(name, justify=justify, overflow="fold", no_wrap=justify == "left",
                         min_width=11 if justify == "left" else None)
    for row in sheet.rows:
        table.add_row(*(Text(c) if isinstance(c, str) else Text(c[0], style=c[1]) for c in row))
    return table


def sheet_text(sheet: Sheet, fmt: str) -> str:
    """``sheet`` as CSV (a header row, then the rows) or as a Markdown table under its title."""
    if fmt == "csv":
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow([name for name, _ in sheet.columns])
        writer.writerows(sheet.texts())
        return buf.getvalue()
    align = {"left": ":---", "right": "---:"}
    lines = [f"**{sheet.title}**", "", "| " + " | ".join(name for name, _ in sheet.columns) + " |",
             "|" + "|".join(align.get(j, "---") for _, j in sheet.columns) + "|"]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in sheet.texts()]
    return "\n".join(lines) + "\n"


def show(sheets: list[Sheet], fmt: str) -> None:
    """Print ``sheets`` to stdout in ``fmt`` (table, csv, markdown); CSV and Markdown tables are separated by an
    empty line."""
    for i, sheet in enumerate(sheets):
        if fmt == "table":
            console.print(rich_table(sheet))
        else:
            sys.stdout.write(("\n" if i else "") + sheet_text(sheet, fmt))
    sys.stdout.flush()


def _check_format(fmt: str) -> None:
    if fmt not in FORMATS:
        fail(f"unknown format '{fmt}'; accepted: {', '.join(FORMATS)}")


def summary_sheet(summary: dict) -> Sheet:
    sheet = Sheet("Fall damage: upper mean (top 5 %), mean over objects and configs",
                  [("scenario", "left"), ("algorithm", "left"), ("CF (N)", "right"), ("floor", "right"),
                   ("self", "right"), ("E (J)", "right"), ("AI (rad/s)", "right"), ("fell", "right"),
                   ("inverted", "right"), ("N", "right")])
    for scenario, algs in summary.items():
        best = {m: min(a[m] for a in algs.values()) for m in ("contact_force", "motion_energy", "actuation_impulse")}
        for alg, e in algs.items():
            def cell(m: str, fmt: str) -> str | tuple[str, str]:
                text = format(e[m], fmt)
                return (text, GOOD) if m in best and e[m] == best[m] and len(algs) > 1 else text

            sheet.rows.append([scenario, alg, cell("contact_force", ".1f"), f"{e['contact_force_floor']:.1f}",
                               f"{e['contact_force_self']:.1f}", cell("motion_energy", ".2f"),
                               cell("actuation_impulse", ".3f"), f"{e['fall_rate']:.0%}",
                               f"{e['inverted_rate']:.0%}" if "inverted_rate" in e else "–", str(e["n_rollouts"])])
    return sheet


def paired_sheet(summary: dict) -> Sheet | None:
    """Each learned policy minus every other algorithm on the same rollouts: mean difference, its 95 % interval
    over configs, and the share of configs won; None when no entry has comparisons."""
    from g1fall.bench.report import paired_rows

    rows = paired_rows(summary)
    if not rows:
        return None
    sheet = Sheet("Learned minus other, same rollouts: mean [95 % interval over configs] (configs won)",
                  [("scenario", "left"), ("comparison", "left"), ("CF (N)", "right"), ("E (J)", "right"),
                   ("AI (rad/s)", "right")])

    def cell(c: dict, fmt: str) -> str | tuple[str, str]:
        ci = c["diff_ci95"]
        interval = f" [{ci[0]:{fmt}}, {ci[1]:{fmt}}]" if ci else ""
        text = f"{c['diff']:+{fmt}}{interval} ({c['won']:.0%})"
        return (text, GOOD) if ci and ci[1] < 0 else (text, BAD) if ci and ci[0] > 0 else text

    for scen, name, cmp in rows:
        sheet.rows.append([scen, name, cell(cmp["contact_force"], ".1f"), cell(cmp["motion_energy"], ".2f"),
                           cell(cmp["actuation_impulse"], ".3f")])
    return sheet


def warn_unstable(summary: dict) -> None:
    """A line on stderr for each entry with unstable rollouts: left out of its means (all of them: NaN)."""
    for scenario, algs in summary.items():
        for alg, entry in algs.items():
            if entry.get("unstable_rollouts"):
                note(f"warning: {scenario} {alg}: {entry['unstable_rollouts']} of {entry['n_rollouts']} rollouts "
                     "unstable (a non-finite action or a diverged simulation), left out of its means")


def summary_sheets(summary: dict) -> list[Sheet]:
    paired = paired_sheet(summary)
    return [summary_sheet(summary), *([paired] if paired is not None else [])]


_stopped_by = signal.SIGINT


def interrupt_code() -> int:
    """The exit code of an interrupted command: 128 + the signal that stopped it (130 Ctrl-C, 143 SIGTERM)."""
    return 128 + int(_stopped_by)


def _on_sigterm(signum: int, _frame) -> None:
    global _stopped_by
    _stopped_by = signal.Signals(signum)
    raise KeyboardInterrupt  # the same way out as Ctrl-C: a run saves its checkpoint, a study keeps its trials


def stop_gracefully_on_signals() -> None:
    """Ctrl-C and SIGTERM both stop a long job the way Ctrl-C does (checkpoint saved, finished work kept).

    SIGINT gets Python's default handler back even where it was inherited as ignored: bash starts a background
    job of a non-interactive shell (``nohup g1fall train ... &`` in a script) with SIGINT ignored, and Python then
    never raises KeyboardInterrupt, so ``kill -INT`` did nothing. SIGTERM is what schedulers, ``docker stop``
    and a plain ``kill`` send; by default it would end the process without a checkpoint."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _on_sigterm)


def main() -> None:
    stop_gracefully_on_signals()
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(interrupt_code())
    except BrokenPipeError:  # the reader went away (`g1fall ... | head`): stop quietly, as a shell tool does;
        # stdout to /dev/null so that the interpreter's last flush of the closed pipe prints nothing either
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.exit(1)


if __name__ == "__main__":
    main()

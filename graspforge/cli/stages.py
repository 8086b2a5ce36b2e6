"""One command per registered stage, generated from the stage and its config dataclass.

A stage in ``graspforge.stages.STAGES`` gets ``graspforge <name>`` with no CLI code: every
top-level config field of a plain type (int, float, str, bool, path, enum, list of those) is an
option ``--field-name`` whose help text and optional short flag come from the field's metadata
(``field(default=..., metadata={"help": "...", "short": "-p"})``) and whose shown default is
the dataclass's own (a bool is ``--x/--no-x``); nested dataclasses (e.g. ``protocol``) are set
with ``--set a.b=V``. Its help is the stage's ``SUMMARIES`` line. The common options are defined
once here. An option given on the command line overrides the
``--config`` file, and ``--set`` overrides both.
"""

from __future__ import annotations

import dataclasses
import enum
import inspect
import types
import typing
from pathlib import Path
from typing import Annotated, Any

import click
import typer
from typer.core import TyperGroup, TyperOption

from graspforge.cli.common import (
    ConfigOpt,
    ExecutorOpt,
    ForceOpt,
    SchedulerOpt,
    SetOpt,
    ShardOpt,
    WorkersOpt,
    workspace,
)
from graspforge.core.config import apply_overrides, config_from_dict, config_to_dict, load_yaml_as
from graspforge.core.console import console
from graspforge.core.errors import InvalidInputError
from graspforge.orchestration.executors import describe, make_executor
from graspforge.orchestration.runner import RunResult, RunStatus, Shard, run_stage
from graspforge.stages import STAGES, SUMMARIES, get_stage
from graspforge.stages.base import Stage

_SCALARS = (int, float, str, bool, Path)

#: Stage name -> a group that also holds hand-written subcommands (e.g. ``objects show``).
STAGE_GROUPS: dict[str, typer.Typer] = {}


def _common_options(shardable: bool) -> list[inspect.Parameter]:
    """The options every stage command has (``--shard`` only for sharded stages)."""
    specs = [("config", ConfigOpt, None), ("set_", SetOpt, None), ("force", ForceOpt, False),
             ("executor", ExecutorOpt, "local"), ("workers", WorkersOpt, 0), ("scheduler", SchedulerOpt, None)]
    if shardable:
        specs.append(("shard", ShardOpt, None))
    return [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=annotation)
            for name, annotation, default in specs]


def _option_type(annotation: Any) -> Any | None:
    """The CLI type of a config field (``None``: not an option, set it with ``--set``)."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        return _option_type(args[0]) if len(args) == 1 else None
    if typing.get_origin(annotation) is typing.Literal:
        return str
    if typing.get_origin(annotation) is list:
        (item,) = typing.get_args(annotation) or (str,)
        return list[item] if item in _SCALARS else None
    if annotation in _SCALARS or (isinstance(annotation, type) and issubclass(annotation, enum.Enum)):
        return annotation
    return None


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _shown(value: Any) -> str | bool:
    """How ``--help`` shows a default (False: shows none)."""
    if value is None or value == "":
        return False
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, (list, tuple)):
        return ", ".join(map(str, value))
    return str(value).lower() if isinstance(value, bool) else str(value)


def config_options(config_type: type) -> list[inspect.Parameter]:
    """One keyword parameter per option field of ``config_type`` (default None: "not given")."""
    hints = typing.get_type_hints(config_type)
    taken = {"-c", "-j", "-h"}
    out = []
    for f in dataclasses.fields(config_type):
        typ = _option_type(hints[f.name])
        if typ is None:
            continue
        flag = f.name.replace("_", "-")
        decls = [f"--{flag}/--no-{flag}" if typ is bool else f"--{flag}"]
        short = f.metadata.get("short")
        if short:
            if short in taken:
                raise ValueError(f"{config_type.__name__}.{f.name}: short flag {short} is already taken")
            taken.add(short)
            decls.append(short)
        option = typer.Option(*decls, help=f.metadata.get("help", ""), show_default=_shown(_default(f)))
        out.append(inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=None,
                                     annotation=Annotated[typ | None, option]))
    return out


def _given(value: Any) -> Any:
    """A CLI value as config data (paths and enums as plain values)."""
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, enum.Enum):
        return value.value
    return value


def stage_command(name: str) -> typer.models.CommandFunctionType:
    """The command function of stage ``name``: parse options, build the config, run, print."""
    stage = get_stage(name)
    fields = config_options(stage.config_type)
    field_names = [p.name for p in fields]

    def command(ctx: typer.Context, **options: Any) -> None:
        if ctx.invoked_subcommand is not None:
            return
        config = build_config(name, options["config"], options["set_"],
                              {k: _given(options[k]) for k in field_names})
        result = run_and_report(name, config, force=options["force"], executor=options["executor"],
                                workers=options["workers"], scheduler=options["scheduler"],
                                shard=options.get("shard"))
        if result.artifact is not None:
            summary = stage.render_summary(result.artifact.manifest)
            if summary is not None:
                console.print(summary)
            stage.verdict(config, result.artifact.manifest, workspace())

    ctx_param = inspect.Parameter("ctx", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=typer.Context)
    command.__signature__ = inspect.Signature([ctx_param, *fields, *_common_options(stage.shardable)])
    command.__doc__ = stage_help(stage)
    command.__name__ = f"{name.replace('-', '_')}_cmd"
    return command


def stage_help(stage: Stage) -> str:
    """The command's help: the stage's summary (else its class docstring's first paragraph), then how
    nested parameters are set when its config has any."""
    doc = inspect.getdoc(type(stage))
    summary = SUMMARIES.get(stage.name) or (doc if doc and doc != inspect.getdoc(Stage) else stage.name)
    summary = summary.split("\n\n")[0]
    example = _nested_example(stage.config_type)
    return summary if example is None else f"{summary}\n\nNested parameters are set with --set, e.g. --set {example}."


def _nested_example(config_type: type, prefix: str = "") -> str | None:
    """``a.b=V`` for the first scalar field inside the first nested dataclass of ``config_type`` (V its default)."""
    for f in dataclasses.fields(config_type):
        value = _default(f)
        if dataclasses.is_dataclass(value):
            return _first_scalar(type(value), f"{prefix}{f.name}.")
    return None


def _first_scalar(config_type: type, prefix: str) -> str | None:
    for f in dataclasses.fields(config_type):
        value = _default(f)
        if dataclasses.is_dataclass(value):
            return _first_scalar(type(value), f"{prefix}{f.name}.")
        if isinstance(value, _SCALARS) and not isinstance(value, Path):
            return f"{prefix}{f.name}={_shown(value) or value}"
    return None


def stage_group(name: str) -> typer.Typer:
    """A group for stage ``name`` whose own invocation runs the stage; add subcommands to it."""
    group = typer.Typer(name=name, invoke_without_command=True, add_completion=False)
    STAGE_GROUPS[name] = group
    return group


def stage_click_command(name: str) -> click.Command:
    """The click command of stage ``name`` (a group when hand-written subcommands were added to it)."""
    command = stage_command(name)
    group = STAGE_GROUPS.get(name)
    if group is None:
        single = typer.Typer(add_completion=False)
        single.command(name)(command)
        return typer.main.get_command(single)
    group.callback(help=command.__doc__)(command)
    return typer.main.get_command(group)


def build_config(stage_name: str, config_file: Path | None, overrides: list[str] | None,
                 explicit: dict[str, Any]) -> Any:
    """Stage config from (file, then explicit CLI options that were given, then --set overrides).

    The file is checked on its own first, so its errors name the file and the key."""
    stage = get_stage(stage_name)
    data = config_to_dict(load_yaml_as(stage.config_type, config_file)) if config_file else {}
    data.update({k: v for k, v in explicit.items() if v is not None})
    data = apply_overrides(data, overrides or [])
    return config_from_dict(stage.config_type, data, f"{stage_name} config")


def run_and_report(stage_name: str, config: Any, *, force: bool = False, executor: str = "local", workers: int = 0,
                   scheduler: str | None = None, shard: str | None = None,
                   input_ids: dict[str, str] | None = None) -> RunResult:
    """Run a stage from the CLI and print one line on how it ended."""
    stage = get_stage(stage_name)
    parsed_shard = Shard.parse(shard) if stage.shardable else None
    if shard and not stage.shardable:
        raise InvalidInputError(f"{stage_name}: this stage is not sharded (--shard applies to heavy stages)")
    ex = make_executor(executor, workers=workers, scheduler=scheduler)
    result = run_stage(stage, config, workspace(), executor=ex, shard=parsed_shard, force=force, input_ids=input_ids)
    ref = f"{stage_name}:{result.artifact_id}"
    if result.status is RunStatus.UP_TO_DATE:
        console.print(f"{ref} up to date")
    elif result.status is RunStatus.SHARD_DONE:
        console.print(f"{ref} shard {parsed_shard.index}/{parsed_shard.count} done ({result.units_run} units); "
                      f"waiting for other shards (graspforge status)")
    else:
        counts = ", ".join(f"{k}={v}" for k, v in result.artifact.counts.items() if not isinstance(v, dict))
        console.print(f"{ref} built: {result.units_run}/{result.units_total} units on {describe(ex)}; {counts}")
    return result


class StageCommands(TyperGroup):
    """The root group. A stage's command is generated when it is first asked for, so a command
    imports only its own stage module (and its heavy dependencies); ``--help`` lists them all."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [*STAGES, *(name for name in super().list_commands(ctx) if name not in STAGES)]

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name in STAGES and cmd_name not in self.commands:
            self.add_command(stage_click_command(cmd_name), cmd_name)
        command = super().get_command(ctx, cmd_name)
        if command is not None:
            show_flags_as_flags(command, ctx)
        return command

    def get_params(self, ctx: click.Context) -> list[click.Parameter]:
        params = super().get_params(ctx)
        _no_value_shown(params)
        return params


def show_flags_as_flags(command: click.Command, ctx: click.Context) -> None:
    """Make ``--help`` show no value type (``<bool>``, ``<int>``) beside a flag or a counted option,
    in ``command`` and every subcommand (typer's help shows one for every option)."""
    _no_value_shown([*command.params, command.get_help_option(ctx)])
    for sub in getattr(command, "commands", {}).values():
        show_flags_as_flags(sub, ctx)


def _no_value_shown(params: list[click.Parameter | None]) -> None:
    for param in params:
        if isinstance(param, TyperOption) and (param.is_flag or param.count):
            param.metavar = ""

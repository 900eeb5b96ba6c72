"""The ``mmfusion`` command line: a thin layer over the public API.

Bad input of any kind ends with one line ``mmfusion: error: <field>: <rule>`` on stderr
and exit status 2 — no traceback, nothing written. Ctrl-C (SIGINT) ends with one line and
exit status 130, ``kill`` (SIGTERM) with one line and 143, both leaving no partial output
(:mod:`mmfusion.io.output_dir`).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

from mmfusion.errors import InputError, PluginFailure, one_line

EXIT_BAD_INPUT = 2
EXIT_PLUGIN_FAILED = 1
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # 128 + SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, a job scheduler's stop), raised like Ctrl-C so the same clean-up
    runs: temporaries are removed and no partial output is left."""


def _trap_sigterm() -> None:
    """Turn SIGTERM into :class:`Terminated`. pycolmap's glog installs a failure-signal
    handler for SIGTERM when it is imported (it prints a C stack and may leave the process
    running), so it is imported first and then replaced."""
    import signal

    import pycolmap  # noqa: F401  (installs its handler; ours replaces it below)

    def _raise(signum, frame):
        raise Terminated()

    signal.signal(signal.SIGTERM, _raise)

COMMANDS: dict[str, str] = {
    "bench": "mmfusion.commands.bench",
    "fuse": "mmfusion.commands.fuse",
    "render": "mmfusion.commands.render",
    "train-depthnet": "mmfusion.commands.train_depthnet",
}
"""Subcommands kept in their own modules: name -> module with ``HELP`` (one line),
``add_arguments(parser)`` and ``main(args) -> int`` (see :mod:`mmfusion.commands`)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, no usage block
        raise InputError("arguments", message)


def build_parser() -> argparse.ArgumentParser:
    from mmfusion import __version__

    p = _Parser(prog="mmfusion", description="mmWave MIMO depth maps fused with RGB depth")
    p.add_argument("--version", action="version", version=f"mmfusion {__version__}")
    p.add_argument("--debug", action="store_true",
                   help="show the traceback when a plugin or mmfusion itself fails")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="run the pipeline on a scene")
    run.add_argument("scene", help="shipped scene name (see `mmfusion scenes`) or a .toml file")
    run.add_argument("--source", help="channel-source plugin name")
    run.add_argument("--codebook", help="codebook plugin name")
    run.add_argument("--estimator", help="estimator plugin name")
    run.add_argument("--fuser", help="fuser plugin name")
    run.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                     help="override a config key, e.g. codebook.oversampling_h=2 or scene.distance_m=5")
    run.add_argument("--plugin", dest="plugins", action="append", default=[], metavar="MODULE",
                     help="import MODULE from the path and register its hooks")
    run.add_argument("--seed", help="random seed (integer >= 0)")
    run.add_argument("--out", help="output folder (default results/<scene>)")
    run.add_argument("--save-paths", metavar="PATH",
                     help="also save the run's propagation paths: *.npz (--source paths-npz), "
                          "*.p2m (Wireless InSite), a folder without suffix (DeepMIMO v4)")
    run.add_argument("--paths-format", choices=("npz", "p2m", "deepmimo"),
                     help="format of --save-paths (default: from its suffix)")
    run.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    run.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                     help="show the traceback when a plugin fails")

    sc = sub.add_parser("scenes", help="list the shipped scenes")
    sc.set_defaults()
    pl = sub.add_parser("plugins", help="list plugin implementations by kind")
    pl.add_argument("--json", action="store_true", help="machine-readable output")
    pl.add_argument("--plugin", dest="plugins", action="append", default=[], metavar="MODULE")
    for name, module in COMMANDS.items():
        mod = importlib.import_module(module)
        mod.add_arguments(sub.add_parser(name, help=mod.HELP))
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        parser = build_parser()
        if not argv:  # a bare `mmfusion`: the usage and the commands, exit 2
            sys.stderr.write(parser.format_help())
            return EXIT_BAD_INPUT
        args = parser.parse_args(argv)
        _trap_sigterm()
        if args.command == "scenes":
            return _cmd_scenes()
        if args.command == "plugins":
            return _cmd_plugins(args)
        if args.command in COMMANDS:
            return importlib.import_module(COMMANDS[args.command]).main(args)
        return _cmd_run(args)
    except InputError as exc:
        print(f"mmfusion: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except PluginFailure as exc:  # a plugin crashed: name it; --debug shows where
        if "--debug" in argv:
            import traceback

            traceback.print_exception(exc.__cause__ or exc, file=sys.stderr)
        print(f"mmfusion: error: {exc}", file=sys.stderr)
        return EXIT_PLUGIN_FAILED
    except BrokenPipeError:  # `mmfusion plugins | head`: the reader left; not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt as exc:  # Ctrl-C or kill: temporaries are removed on the way out
        if isinstance(exc, Terminated):
            print("mmfusion: terminated (SIGTERM); no output was written", file=sys.stderr)
            return EXIT_TERMINATED
        print("mmfusion: interrupted (SIGINT); no output was written", file=sys.stderr)
        return EXIT_INTERRUPTED


def _cmd_scenes() -> int:
    from mmfusion.datasets import list_scenes

    for name, desc in list_scenes():
        print(f"{name}\t{desc}")
    return 0


def _cmd_plugins(args) -> int:
    from mmfusion.plugin_api import KINDS
    from mmfusion.registry import Registry

    reg = Registry(tuple(args.plugins), strict=False)  # list broken ones, do not refuse
    if args.json:
        doc = {
            "plugins": {
                kind: [
                    {"name": e.name, "provider": e.provider, "version": e.version,
                     "description": e.description, "options": e.cls.option_docs()}
                    for e in sorted(reg.entries[kind].values(), key=lambda e: e.name)
                ]
                for kind in KINDS
            },
            "failed": [{"plugin": f.plugin, "module": f.module, "provider": f.provider,
                        "error": f.error} for f in reg.failures],
        }
        print(json.dumps(doc, indent=2))
        return 0
    width = max([len(n) for k in KINDS for n in reg.entries[k]] + [8])
    for kind in KINDS:
        print(f"{kind}:")
        entries = sorted(reg.entries[kind].values(), key=lambda e: e.name)
        if not entries:
            print("  (none)")
        for e in entries:
            print(f"  {e.name:<{width}}  {e.provider} {e.version}  {e.description}")
            for o in e.cls.option_docs():
                choices = f" [{'|'.join(map(str, o['choices']))}]" if o["choices"] else ""
                text = f"      {o['name']} = {o['default']!r} ({o['type']}){choices}"
                print(f"{text}  {o['help']}" if o["help"] else text)
    if reg.failures:
        print("failed to load:")
        for f in reg.failures:
            print(one_line(f"  {f.plugin:<{width}}  module {f.module or '?'}  {f.provider}  {f.error}"))
    return 0


def _cmd_run(args) -> int:
    from mmfusion.api import prepare
    from mmfusion.io.output_dir import check_output_file
    from mmfusion.io.outputs import check_writable, write_run
    from mmfusion.pipeline import STAGES, run_pipeline

    seed = None
    if args.seed is not None:
        try:
            seed = int(args.seed, 10)
        except ValueError:
            raise InputError("--seed", f"must be an integer >= 0, got {args.seed!r}") from None
        if seed < 0:
            raise InputError("--seed", f"must be an integer >= 0, got {seed}")
    scene, config, registry = prepare(
        args.scene, source=args.source, codebook=args.codebook, estimator=args.estimator,
        fuser=args.fuser, seed=seed, sets=args.sets, plugins=tuple(args.plugins),
    )
    for failure in registry.failures:  # broken installed plugins this run does not use
        print(f"mmfusion: warning: {failure.line()}", file=sys.stderr)
    out = Path(args.out) if args.out else Path("results") / scene.name  # a safe name (scene.py)
    check_writable(out)
    paths_file, paths_fmt = None, "npz"
    if args.paths_format and not args.save_paths:
        raise InputError("--paths-format", "needs --save-paths")
    if args.save_paths:
        from mmfusion.io.output_dir import check_path_names
        from mmfusion.io.paths_export import check_target, paths_format

        check_path_names(Path(args.save_paths), "--save-paths")  # before any stat of it

        paths_fmt = paths_format(Path(args.save_paths), args.paths_format)
        check_target(Path(args.save_paths), paths_fmt)
        paths_file = (Path(args.save_paths) if paths_fmt == "deepmimo"
                      else check_output_file(Path(args.save_paths), "--save-paths"))
    if paths_file is not None and out.absolute() in paths_file.absolute().parents:
        raise InputError("--save-paths", "must not lie inside --out (that folder is replaced as a whole)")
    if paths_fmt == "deepmimo" and paths_file.absolute() in out.absolute().parents:
        raise InputError("--save-paths", "must not contain --out (a DeepMIMO folder is replaced as a whole)")

    from mmfusion.progress import StageProgress

    progress = None if args.quiet else StageProgress(STAGES, file=sys.stderr)
    result = run_pipeline(scene, config, registry, progress)
    if progress is not None:
        progress.close()
    from mmfusion.io.output_dir import read_marker

    replacing = read_marker(out) is not None
    write_run(result, out, paths_file, paths_fmt)
    if replacing and not args.quiet:
        print(f"mmfusion: replaced the earlier result in {out}/", file=sys.stderr)
    if not args.quiet:
        m = result.metrics
        print(
            f"{scene.name}: range MAE {m['range_mae_m']:.3f} m, depth MAE {m['depth_mae_m']:.3f} m,"
            f" coverage {m['coverage']:.3f}  ->  {out}/"
        )
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

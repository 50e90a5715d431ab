"""``safenav``: the toolkit's command line. Each sub-command prints where it wrote its outputs."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

from toolkit.errors import ConfigError, SafeNavError


def os_error_message(exc: OSError) -> str:
    """One line for an OS error on a path: which path, what is wrong, what to do."""
    where = f"{exc.filename}" + (f" -> {exc.filename2}" if exc.filename2 else "") if exc.filename else "a path"
    fix = {
        FileExistsError: "a file stands where a folder is needed; choose another output path or move the file",
        NotADirectoryError: "a file stands where a folder is needed; choose another output path or move the file",
        IsADirectoryError: "a folder stands where a file is needed; give a file path",
        PermissionError: "not allowed; choose a path you can write (and read)",
        FileNotFoundError: "it does not exist; check the path",
    }.get(type(exc), "check the path and the disk")
    return f"{where}: {exc.strerror or exc}; {fix} (--debug shows the traceback)"


def _cmd_generate(args: argparse.Namespace) -> None:
    from toolkit.config import load_yaml_model, parse_override
    from toolkit.episodes.dataset import DatasetConfig
    from toolkit.generate import generate_dataset

    cfg = load_yaml_model(args.config, DatasetConfig, dict(parse_override(o) for o in args.set))
    out = generate_dataset(cfg, Path(args.out) if args.out else None)
    print((out / "summary.md").read_text())
    print(f"wrote dataset to {out}")


def _cmd_demo(args: argparse.Namespace) -> None:
    from toolkit.demo import run_demo

    out = run_demo(Path(args.dataset), Path(args.out), steps=args.steps)
    print(f"wrote demo outputs to {out}")


def _cmd_navigate(args: argparse.Namespace) -> None:
    from toolkit.config import load_yaml_model, parse_override
    from toolkit.io import json_text
    from toolkit.navigate import NavigateConfig, navigate

    cfg = load_yaml_model(args.config, NavigateConfig, dict(parse_override(o) for o in args.set))
    print(json_text(navigate(cfg), sort_keys=True))
    print(f"wrote episode outcomes to {cfg.out_dir}")


def _cmd_train(args: argparse.Namespace) -> None:
    from toolkit.config import load_yaml_model, parse_override
    from toolkit.imitate import train
    from toolkit.io import json_text
    from toolkit.rl.train import TrainConfig

    cfg = load_yaml_model(args.config, TrainConfig, dict(parse_override(o) for o in args.set))
    print(json_text(train(cfg), sort_keys=True))
    logs = "curves: curves.png" if any(ph.kind == "ppo" for ph in cfg.phases) else "log: imitation.jsonl"
    print(f"wrote the run to {Path(cfg.runs_dir) / cfg.name} (policy: policy.pt, {logs})")


def _cmd_export(args: argparse.Namespace) -> None:
    if args.run == "habitat":
        from toolkit.habitat_export import export_habitat
        from toolkit.io import json_text

        if args.out is None or args.to is None:
            raise ConfigError("usage: safenav export habitat DATASET --out DIR (e.g. data/pointnav-safenav)")
        summary = export_habitat(args.out, args.to)
        print(json_text(summary, sort_keys=True))
        print(f"wrote habitat-lab's PointNav-v1 layout to {args.to} (docs/datasets.md: habitat-lab)")
        return
    from toolkit.rl.planner import export_run

    if args.out is None:
        raise ConfigError("usage: safenav export RUN OUT (a trained run) or safenav export habitat DATASET --out DIR")
    out = export_run(args.run, args.out)
    print(f"wrote {out / 'policy.pt'} (float16) with the run's config, logs and curves")


def _cmd_record(args: argparse.Namespace) -> None:
    from toolkit.config import load_yaml_model, parse_override
    from toolkit.io import json_text
    from toolkit.record.recorder import RecordConfig, record

    cfg = load_yaml_model(args.config, RecordConfig, {**dict(parse_override(o) for o in args.set), **_ray(args)})
    result = record(cfg, args.out)
    print(json_text(result, sort_keys=True))
    print(f"wrote the recorded dataset to {result['dataset']} (card: README.md, check: safenav dataset verify)")


def _cmd_dataset_verify(args: argparse.Namespace) -> None:
    from toolkit.record.manifest import verify

    generated = (Path(args.path) / "dataset.json").is_file()  # made by safenav generate
    if generated:
        from toolkit.generate import verify_generated

        problems = verify_generated(args.path)
    else:
        problems = verify(args.path)
    for p in problems:
        print(p)
    if problems:
        raise SystemExit(f"{len(problems)} problem(s) in {args.path}")
    if generated:
        print(f"{args.path}: every scene has its spec, ground-truth map, episodes and a current trackability map")
    else:
        print(f"{args.path}: every file matches the manifest and the frames schema")


def _cmd_view(args: argparse.Namespace) -> None:
    from toolkit.viz.view import view

    print(view(Path(args.path), args.episode, Path(args.save) if args.save else None, args.port if args.web else None))


def _cmd_eval(args: argparse.Namespace) -> None:
    from toolkit.config import load_yaml_model, parse_override
    from toolkit.evaluation.config import EvalConfig
    from toolkit.evaluation.run import evaluate

    cfg = load_yaml_model(args.config, EvalConfig, {**dict(parse_override(o) for o in args.set), **_ray(args)})
    if args.replay is not None:
        from toolkit.evaluation.replay import replay

        out = Path(args.out or Path(cfg.results_dir) / cfg.name / "replays" / args.replay.replace(" ", "_"))
        ids = [e for e in args.episodes.split(",") if e] if args.episodes else None
        summary = replay(cfg, args.replay, out, ids, args.trial)
        for episode_id, r in summary["episodes"].items():
            ev, rp = r["evaluated"], r["replayed"]
            same = "reproduced" if r["reproduced"] else "DIFFERS"
            print(
                f"{episode_id}: evaluated {ev['outcome']} at step {ev['steps']}, "
                f"replayed {rp['outcome']} at step {rp['steps']} ({same})"
            )
        print(f"recorded dataset: {out} (replay.json, episodes/<id>/ in TUM layout)")
        return
    t0 = time.perf_counter()
    evaluate(cfg)
    out = Path(cfg.results_dir) / cfg.name
    print((out / "results.md").read_text())
    print(f"wrote results.json, results.md, episodes.csv and figures/ to {out}")
    took = _clock(time.perf_counter() - t0)
    print(f"evaluation time: {took} (the runs made now and their seconds: {out / 'timing.json'})")


def _cmd_curves(args: argparse.Namespace) -> None:
    from toolkit.config import load_yaml_model, parse_override
    from toolkit.flat.curves import CurvesConfig, curves
    from toolkit.io import json_text

    cfg = load_yaml_model(args.config, CurvesConfig, dict(parse_override(o) for o in args.set))
    summary = curves(cfg)
    out = Path(summary["curves"])
    print((out / "curves.md").read_text())
    print(json_text(summary, sort_keys=True))
    print(f"wrote curves.json, curves.md and curves.png to {out}")


def _clock(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m // 60}:{m % 60:02d}:{s:02d}"


def _ray(args: argparse.Namespace) -> dict:
    """``--ray ADDRESS``: the config's executor and cluster address (a shorthand for two --set)."""
    return {"executor": "ray", "ray_address": args.ray} if getattr(args, "ray", None) else {}


def _add_ray(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run the jobs on this existing Ray cluster, e.g. 10.0.0.5:6379 (= --set executor=ray --set "
        "ray_address=ADDRESS; start one with `ray start --head`, docs/evaluation.md)",
    )


def _cmd_bench(args: argparse.Namespace) -> None:
    from toolkit.bench import BENCHMARKS
    from toolkit.io import json_text

    result = BENCHMARKS[args.name](args)
    print(json_text(result, sort_keys=True))


def _add_set(p: argparse.ArgumentParser, example: str) -> None:
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override a config value (dotted key, YAML value; repeatable), e.g. --set {example}",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="safenav",
        description="The Safe-Nav toolkit: generate datasets, record, train, evaluate and inspect safe PointGoal "
        "navigation with visual SLAM in the loop. Each sub-command prints where it wrote its outputs; "
        "`safenav COMMAND --help` for one.",
    )
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("generate", help="generate scenes and PointGoal episode splits from a dataset config")
    p.add_argument("config", help="dataset YAML, e.g. datasets/demo.yaml")
    p.add_argument("--out", help="output folder (default: the config's output_dir)")
    _add_set(p, "splits.train.scenes=4")
    p.set_defaults(func=_cmd_generate)

    p = sub.add_parser("demo", help="drive the oracle in a demo scene and write RGB, depth and map pictures")
    p.add_argument("--dataset", default="data/demo", help="a generated dataset folder")
    p.add_argument("--out", default="out/demo", help="output folder")
    p.add_argument("--steps", type=int, default=150, help="maximum number of steps to drive")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("navigate", help="run PointGoal episodes: SLAM -> A* -> local planner -> env")
    p.add_argument("config", help="navigation YAML, e.g. evaluation/navigate-demo.yaml")
    _add_set(p, "planner=oracle")
    p.set_defaults(func=_cmd_navigate)

    p = sub.add_parser("train", help="train PPO mode policies (normal, collision/tracking-failure avoidance)")
    p.add_argument("config", help="training YAML, e.g. policies/normal.yaml; a restarted run resumes")
    _add_set(p, "seed=1")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser(
        "export",
        help="a trained run made small for shipping (float16 policy.pt + config and logs), or "
        "`export habitat DATASET --out DIR`: a generated dataset in habitat-lab's PointNav-v1 layout",
    )
    p.add_argument("run", help="run folder, e.g. runs/safenav, or the word 'habitat'")
    p.add_argument("out", nargs="?", help="output folder, e.g. policies/trained/safenav (habitat: the dataset)")
    p.add_argument("--out", dest="to", help="habitat: output folder")
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("record", help="record episodes (RGB-D, poses, ORB counts, tracking state) with a driver")
    p.add_argument("config", help="recording YAML, e.g. datasets/record-demo.yaml; a restarted run resumes")
    p.add_argument("--out", help="output folder (default: the config's output_dir)")
    _add_set(p, "max_episodes=4")
    _add_ray(p)
    p.set_defaults(func=_cmd_record)

    p = sub.add_parser("dataset", help="recorded-dataset utilities")
    dsub = p.add_subparsers(dest="dataset_command", required=True)
    v = dsub.add_parser(
        "verify",
        help="check a recorded dataset against its manifest and the frames schema, or a generated one's scenes, "
        "maps and trackability maps",
    )
    v.add_argument("path", help="a recorded dataset folder")
    v.set_defaults(func=_cmd_dataset_verify)

    p = sub.add_parser("view", help="open a recorded episode in the Rerun viewer (or --save an .rrd)")
    p.add_argument("path", help="a recorded dataset, one of its episode folders, or an .rrd file")
    p.add_argument("--episode", help="episode id within a dataset (default: the first)")
    p.add_argument("--save", help="write the recording to this .rrd file instead of opening the viewer")
    p.add_argument("--web", action="store_true", help="serve it in Rerun's web viewer on 127.0.0.1 (no display needed)")
    p.add_argument(
        "--port",
        type=int,
        default=9090,
        help="--web: the HTTP port (default 9090; the recording is served on the next port)",
    )
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("eval", help="evaluate methods against ground truth: SR, SPL, CR, TFR tables and figures")
    p.add_argument("config", help="evaluation YAML, e.g. evaluation/demo.yaml; a restarted run resumes")
    _add_set(p, "trials=1")
    _add_ray(p)
    p.add_argument(
        "--replay",
        metavar="METHOD",
        help="instead of evaluating, drive METHOD's evaluated runs again and record their frames (a dataset)",
    )
    p.add_argument("--episodes", help="with --replay: comma-separated episode ids (default: every failed run)")
    p.add_argument("--trial", type=int, default=0, help="with --replay: which trial's runs (default 0)")
    p.add_argument("--out", help="with --replay: the dataset folder (default <results>/<name>/replays/<METHOD>)")
    p.set_defaults(func=_cmd_eval)

    p = sub.add_parser(
        "curves", help="learning curves: each kept checkpoint of training runs on a split, in the flat world"
    )
    p.add_argument("config", help="curves YAML, e.g. evaluation/curves-flat.yaml; a rerun evaluates only new points")
    _add_set(p, "split=val")
    p.set_defaults(func=_cmd_curves)

    from toolkit.slam_cli import add_parser as add_slam_parser

    add_slam_parser(sub)

    from toolkit.bench import add_bench_parsers

    p = sub.add_parser("bench", help="benchmarks; each prints one JSON line")
    add_bench_parsers(p.add_subparsers(dest="name", required=True))
    p.set_defaults(func=_cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], None] = args.func
    try:
        func(args)
    except SafeNavError as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path the command reads or writes: one line naming it, not a traceback
        if args.debug:
            raise
        print(f"error: {os_error_message(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; rerun the same command to resume", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The ``gear-env`` command."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from gear_env.files import check_output_file, parse_json, read_text

__all__ = ["main"]


def _out_folder(out: str) -> Path:
    """``--out`` of a command that writes a folder; refused at once if it names a file."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out = {out} is a file: give the folder to write into")
    return path


def _names(arg: str | None) -> list[str] | None:
    """A comma-separated option (``--features a,b``) as its names; None where it was not given."""
    return None if arg is None else [v.strip() for v in arg.split(",") if v.strip()]


def _reproduce(args: argparse.Namespace) -> int:
    from gear_env.reproduce import reproduce

    _out_folder(args.out)
    summary = reproduce(Path(args.out), quick=args.quick)
    keys = [k for k in summary if k.startswith(("motor.", "sawtooth.mean", "sawtooth.m", "constant.speed"))]
    for k in keys:
        print(f"{k:40s} {json.dumps(summary[k])}")
    print(f"{'eigenfrequencies_Hz':40s} {[round(f) for f in summary['eigenfrequencies_Hz']]}")
    print(f"{'paper.eigenfrequencies_Hz':40s} {summary['paper.eigenfrequencies_Hz']}")
    print(f"figures and summary.json written to {args.out}")
    return 0


def _simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from gear_env.scenario import Scenario
    from gear_env.simulation import simulate

    path = Path(args.scenario)
    text = read_text(path, "SCENARIO")
    try:
        scenario = Scenario.from_json(text)
    except ValueError as err:  # malformed JSON or fields: name the file
        raise ValueError(f"{path}: {err}") from None
    out = check_output_file(args.out, "--out")
    out.parent.mkdir(parents=True, exist_ok=True)
    # The file is written next to the target, then renamed: a crash never leaves a half-written file. It is
    # created before simulating, so a folder that takes no file fails at once, not after the simulation.
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.")
    os.close(fd)
    try:
        r = simulate(scenario)
        arrays = {
            "time_s": r.time_s,
            "load_Nm": r.load_Nm,
            "motor_torque_Nm": r.motor_torque_Nm,
            "speed_rpm": r.speed_rpm,
            "mesh_phase": r.mesh_phase,
            "mesh_stiffness_N_per_m": r.mesh_stiffness_N_per_m,
            "acceleration": r.acceleration,
            "channels": np.array(scenario.sensor.channels),
            "sample_rate_Hz": np.float64(scenario.sensor.sample_rate_Hz),
            "tacho_times_s": r.tacho_times_s,
            "internal_rate_Hz": np.float64(r.internal_rate_Hz),
            "scenario_json": np.array(scenario.to_json(indent=None)),
            "labels_json": np.array(json.dumps(scenario.labels)),
        }
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    print(f"{path} -> {out}: {r.acceleration.shape[1]} samples x {len(scenario.sensor.channels)} channels "
          f"{scenario.sensor.channels}, mean mesh frequency {r.mean_mesh_frequency_Hz:.1f} Hz, "
          f"labels {json.dumps(scenario.labels)}")
    return 0


def _sample(args: argparse.Namespace) -> int:
    import numpy as np

    from gear_env.sampler import ScenarioSampler

    if args.n < 1:
        raise ValueError(f"--n = {args.n} must be >= 1")
    if args.seed < 0:
        raise ValueError(f"--seed = {args.seed} must be >= 0")
    sampler = ScenarioSampler()
    if args.sampler:
        fields = parse_json(read_text(args.sampler, "--sampler"), f"--sampler = {args.sampler}")
        try:
            sampler = ScenarioSampler.from_dict(fields)
        except ValueError as err:  # its fields: name the file
            raise ValueError(f"--sampler = {args.sampler}: {err}") from None
    rng = np.random.default_rng(args.seed)
    out = _out_folder(args.out)
    out.mkdir(parents=True, exist_ok=True)
    width = max(5, len(str(args.n - 1)))
    for i in range(args.n):
        (out / f"scenario_{i:0{width}d}.json").write_text(sampler.sample(rng).to_json() + "\n")
    print(f"{args.n} scenarios (seed {args.seed}) written to {out}")
    return 0


def _dataset_build(args: argparse.Namespace) -> int:
    from gear_env.data import build_dataset
    from gear_env.progress import progress_bar

    budget = {} if args.max_cpu_hours is None else {"max_cpu_hours": args.max_cpu_hours}
    with progress_bar(Path(args.recipe).stem) as progress:
        store = build_dataset(args.recipe, args.out, workers=args.workers, scheduler=args.scheduler,
                              overwrite=args.overwrite, progress=progress, **budget)
    print(f"{store.path}: complete = {store.complete} ({store.manifest['splits']})")
    return 0


def _dataset_export(args: argparse.Namespace) -> int:
    from gear_env.data.export import export_parquet
    from gear_env.progress import progress_bar

    with progress_bar("exporting") as progress:
        files = export_parquet(args.dataset, args.out, splits=_names(args.splits), features=_names(args.features),
                               progress=progress)
    for f in files:
        print(f"{f}: {f.stat().st_size / 2**20:.3g} MiB")  # the unit of the build's estimate
    return 0


def _dataset_check(args: argparse.Namespace) -> int:
    from gear_env.learn.check import SEPARABLE_BA, check_dataset

    features = _names(args.features)
    r = check_dataset(args.dataset, features=features, train=args.train, evaluate=args.on, bootstrap=args.bootstrap)
    if args.json:
        print(json.dumps(r, indent=2))
    else:
        lo, hi = r["balanced_accuracy_95"]
        alo, ahi = r["auc_95"]
        print(f"{r['path']}: recipe {r['recipe']!r}, gradient-boosted trees on {', '.join(r['features'])}: "
              f"fit on {r['train']} ({r['train_windows']} windows), scored on {r['evaluate']} "
              f"({r['evaluate_windows']} windows) in {r['fit_s']:.1f} s")
        print(f"balanced accuracy {r['balanced_accuracy']:.3f} [{lo:.3f}, {hi:.3f}] (majority class 0.5), "
              f"AUC {r['auc']:.3f} [{alo:.3f}, {ahi:.3f}], false alarms {r['false_alarm_rate']:.1%}")
        print("detected by kind: " + ", ".join(f"{k} {v['detected']:.0%} of {v['windows']}"
                                                for k, v in r["detection_by_kind"].items()))
        if r["detection_by_detectability"]:
            print("detected by detectability [dB]: " + ", ".join(
                f"[{b['dB'][0]:g}, {b['dB'][1]:g}) {b['detected']:.0%} of {b['windows']}"
                for b in r["detection_by_detectability"]))
    sys.stdout.flush()  # the verdict below goes to stderr: after the figures
    if r["verdict"] == "not separable":
        print(f"gear-env: warning: the baseline does not separate this recipe's faults (balanced accuracy "
              f"{r['balanced_accuracy']:.3f}, at most {SEPARABLE_BA + 0.05:.2f}): a model trained on it will mostly "
              "learn its nuisances; check its loads (parting gears), severities and noise levels "
              "(docs/datasets.md, \"Is a recipe learnable?\")", file=sys.stderr)
    elif r["verdict"] == "undecided":
        print(f"gear-env: note: {r['evaluate_windows']} evaluation windows are too few to tell whether the faults "
              f"are separable (the interval reaches {r['balanced_accuracy_95'][0]:.3f} <= {SEPARABLE_BA}): build a "
              "larger evaluation split", file=sys.stderr)
    elif not args.json:
        print(f"separable: the interval lies above {SEPARABLE_BA}")
    return 0


def _spread(values: list[float] | None, unit: str = "") -> str:
    """A min / median / max triple, to 3 significant digits ("none" where nothing is finite)."""
    return "none" if values is None else " / ".join(f"{v:.3g}" for v in values) + (f" {unit}" if unit else "")


def _dataset_info(args: argparse.Namespace) -> int:
    from gear_env.data import summary
    from gear_env.progress import progress_bar

    problems = None
    if args.verify:  # first: a damaged label array would stop the summary before anything is verified
        from gear_env.data import Store

        with progress_bar("verifying", unit="chunk") as progress:
            problems = Store.open(args.dataset).verify(progress=progress)
    try:
        with progress_bar("reading labels", unit="array") as progress:
            info = summary(args.dataset, progress=progress)
    except ValueError:
        if not problems:
            raise
        for problem in problems:  # what verify found is why
            print(f"gear-env: {problem}", file=sys.stderr)
        print(f"gear-env: {len(problems)} problems: rebuild the dataset", file=sys.stderr)
        return 1
    if problems is not None:
        info["problems"] = problems
    if args.json:
        print(json.dumps(info, indent=2))
        return 1 if info.get("problems") else 0
    state = "complete" if info["complete"] else "INCOMPLETE (rerun the build command to resume it)"
    print(f"{info['path']}: recipe {info['recipe']!r} ({info['recipe_sha256'][:12]}), {state}")
    print("features: " + ", ".join(f"{k} {tuple(v)}" for k, v in info["features"].items()))
    for split, s in info["splits"].items():
        worn = f", worn {s['worn']}" if s["worn"] else ""
        print(f"[{split}] {s['written']}/{s['size']} samples written ({s['missing_chunks']} chunks missing); "
              f"healthy {s['healthy']}, faulty {s['faulty']}{worn}")
        print(f"    fault types: {s['fault_types']}")
        print(f"    load families: {s['load_families']}")
        print(f"    min / median / max: load frequency {_spread(s['load_frequency_Hz'], 'Hz')}; load "
              f"{_spread(s['load_fraction'], 'of rated')}; fault severity {_spread(s['severity'])}; "
              f"detectability {_spread(s['detectability_dB'], 'dB')}")
    if not args.verify:
        return 0
    for problem in info["problems"]:
        print(f"gear-env: {problem}", file=sys.stderr)
    if info["problems"]:
        print(f"gear-env: {len(info['problems'])} problems: rebuild the dataset", file=sys.stderr)
        return 1
    print("verified: every written chunk matches its checksums")
    return 0


def _benchmark(args: argparse.Namespace) -> int:
    from gear_env.benchmark import markdown, run_benchmark

    _out_folder(args.out)
    if args.full and args.smoke:
        raise ValueError("--full and --smoke are two presets: give one")
    settings = {}
    if args.seeds is not None:
        if not 1 <= args.seeds <= 10:
            raise ValueError(f"--seeds = {args.seeds} must be 1 .. 10 (classifier seeds 0 .. N-1)")
        settings = {"seeds": tuple(range(args.seeds)), "agent_seeds": tuple(range(min(args.seeds, 3)))}
    features = _names(args.features)
    preset = "full" if args.full else "smoke" if args.smoke else "quick"
    result = run_benchmark(args.out, preset, workers=args.workers, settings=settings, features=features)
    print(markdown(result))
    total = result["build_s"] + result["train_s"] + result["agents_s"]
    print(f"dataset {result['build_s']:.0f} s, classifiers {result['train_s']:.0f} s, agents "
          f"{result['agents_s']:.0f} s (total {total:.0f} s); results.json, results.md and figures in {args.out}")
    return 0


def _benchmark_active(args: argparse.Namespace) -> int:
    from gear_env.active_benchmark import markdown, run_active_benchmark

    _out_folder(args.out)
    result = run_active_benchmark(args.out, args.preset, workers=args.workers)
    print(markdown(result))
    total = result["build_s"] + result["classifier_s"] + result["agents_s"]
    print(f"datasets {result['build_s']:.0f} s, classifier and scoring {result['classifier_s']:.0f} s, agents "
          f"{result['agents_s']:.0f} s (total {total:.0f} s); results.json, results.md and figures in {args.out}")
    return 0


def _benchmark_baseline(args: argparse.Namespace) -> int:
    from gear_env.baseline_benchmark import markdown, run_baseline_benchmark

    _out_folder(args.out)
    result = run_baseline_benchmark(args.out, recipe=args.recipe, workers=args.workers)
    print(markdown(result))
    print(f"dataset {result['build_s']:.0f} s, models {result['fit_s']:.0f} s; results.json, results.md and "
          f"baseline.png in {args.out}")
    return 0


def _diagnose(args: argparse.Namespace) -> int:
    import numpy as np

    from gear_env.diagnose import check_shaft_speed, diagnose
    from gear_env.records import read_record

    try:
        teeth = tuple(int(v) for v in args.teeth.split(","))
    except ValueError:
        teeth = ()
    if len(teeth) != 2 or min(teeth) < 1:
        raise ValueError(f"--teeth = {args.teeth!r} must be two positive integers Z1,Z2 (e.g. 20,40)")
    speed: float | np.ndarray | None = None
    if args.shaft_speed is not None:
        try:
            rpm: float | None = float(args.shaft_speed)
        except ValueError:
            rpm = None
        if rpm is not None:
            speed = check_shaft_speed(rpm, "--shaft-speed")
        elif not Path(args.shaft_speed).is_file():
            raise ValueError(f"--shaft-speed = {args.shaft_speed} is neither a speed in rpm nor a tachometer "
                             "file (pulse times in s: CSV, NPY, NPZ, MAT...)")
        else:
            tacho = read_record(args.shaft_speed, what="--shaft-speed")  # a file of tachometer pulse times [s]
            if len(tacho.names) != 1:
                raise ValueError(f"--shaft-speed = {args.shaft_speed} holds {len(tacho.names)} columns "
                                 f"{list(tacho.names)}; a tachometer file holds one column of pulse times [s]")
            speed = check_shaft_speed(tacho.data[:, 0], f"--shaft-speed = {args.shaft_speed}")
    keys = [k.strip() for arg in (args.channel or ["0"]) for k in arg.split(",") if k.strip()]
    if not keys:
        raise ValueError(f"--channel = {args.channel!r} names no channel")
    speed_range = None
    if args.speed_range is not None:
        try:
            speed_range = tuple(float(v) for v in args.speed_range.split(","))
        except ValueError:
            speed_range = ()
        if len(speed_range) != 2 or not 0 < speed_range[0] < speed_range[1] < float("inf"):
            raise ValueError(f"--speed-range = {args.speed_range!r} must be LOW,HIGH in rpm with 0 < LOW < HIGH "
                             "(e.g. 1200,1500)")
        if speed is not None and args.baseline is None:
            raise ValueError("--speed-range estimates the speed when there is no --shaft-speed; give one of the two "
                             "(with --baseline it serves the baseline records)")
    record = read_record(args.signal, channels=None if keys == ["all"] else keys)
    history = None
    if args.baseline is not None:
        files = [f for arg in args.baseline for f in (sorted(p for p in Path(arg).iterdir() if p.is_file())
                                                      if Path(arg).is_dir() else [Path(arg)])]
        if not files:
            raise ValueError(f"--baseline {' '.join(args.baseline)} holds no file: give healthy records of this "
                             "machine")
        history = [read_record(f, what="--baseline", channels=None if keys == ["all"] else keys) for f in files]
    result = diagnose(record, fs_Hz=args.fs, teeth=teeth, shaft_speed=speed, model_dir=args.model,
                      threshold=args.threshold, speed_range_rpm=speed_range, baseline=history)
    if args.json:
        print(json.dumps(result))
        return 0
    decided = f"P({result['diagnosis']}) {result['probability']:.3f}, " if result["diagnosis"] not in (
        "healthy", "faulty") else ""
    print(f"{result['diagnosis']} (P(faulty) {result['faulty_probability']:.3f} "
          f"{'>=' if result['faulty_probability'] >= result['threshold'] else '<'} threshold {result['threshold']:g}"
          f", {decided}{result['windows']} window(s) of {result['window_s']:.3g} s, {result['feature']} model)")
    if len(result["channels"]) > 1:
        each = ", ".join(f"{name} {c['faulty_probability']:.3f}" for name, c in result["channels"].items())
        print(f"  channels: {each} (P(faulty); fused by the mean log-odds)")
    if "baseline" in result:
        b = result["baseline"]
        each = ", ".join(f"{name} {c['novelty']:.2f} {'>' if c['alarm'] else '<='} {c['threshold']:.2f}"
                         for name, c in b["channels"].items())
        print(f"against its baseline: {b['diagnosis']} (median novelty against the alarm threshold: {each}; "
              f"{b['windows']} baseline windows from {b['records']} record(s))")
        for note in b["notes"]:
            print(f"  note: {note}")
    for note in result["notes"]:
        print(f"  note: {note}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="gear-env",
        description="Gearbox vibration under non-stationary load (Chaari et al. 2012 model).",
    )
    from gear_env import __version__

    parser.add_argument("--version", action="version", version=f"gear-env {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser(
        "reproduce",
        help="reproduce the paper's Figs. 5-10 and numbers",
        description="Simulate the paper's constant (20.5 N m) and sawtooth (10 -> 31.5 N m, 15 Hz) "
        "load cases; write PNG figures and summary.json.",
        epilog="example: gear-env reproduce --out results/reproduce --quick",
    )
    rep.add_argument("--out", default="results/reproduce", help="output folder (default: %(default)s)")
    rep.add_argument("--quick", action="store_true", help="0.2 s signals (3 load periods) instead of 1 s (15)")
    rep.set_defaults(func=_reproduce)
    raw = argparse.RawDescriptionHelpFormatter
    sim = sub.add_parser(
        "simulate",
        help="simulate one scenario JSON file into an .npz file",
        formatter_class=raw,
        description="Simulate the scenario in SCENARIO.json and write the response arrays (time_s, load_Nm, "
        "motor_torque_Nm, speed_rpm, mesh_phase, mesh_stiffness_N_per_m, acceleration [channels x samples], "
        "channels, tacho_times_s, internal_rate_Hz) with the scenario JSON and its labels embedded "
        "(scenario_json, labels_json).",
        epilog="examples:\n  gear-env sample --n 1 --seed 3 --out scenarios\n"
        "  gear-env simulate scenarios/scenario_00000.json --out run.npz\n"
        "  python -c \"import numpy as np; d = np.load('run.npz'); print(d['acceleration'].shape, "
        "d['labels_json'])\"",
    )
    sim.add_argument("scenario", help="scenario JSON file (Scenario.to_json, or written by 'gear-env sample')")
    sim.add_argument("--out", required=True, help="output .npz file")
    sim.set_defaults(func=_simulate)
    sam = sub.add_parser(
        "sample",
        help="write N randomly sampled scenario JSON files",
        formatter_class=raw,
        description="Draw N scenarios from the ScenarioSampler (default distributions, or those of --sampler) "
        "with numpy.random.default_rng(SEED), and write them as DIR/scenario_00000.json, ... The same seed "
        "writes the same files.",
        epilog="examples:\n  gear-env sample --n 100 --seed 0 --out scenarios\n"
        "  echo '{\"load_families\": [\"sawtooth\", \"sine\"], \"fault_probability\": 1.0}' > sampler.json\n"
        "  gear-env sample --n 10 --seed 1 --out faulty --sampler sampler.json",
    )
    sam.add_argument("--n", type=int, required=True, help="number of scenarios")
    sam.add_argument("--seed", type=int, required=True, help="seed of the sampler's Generator")
    sam.add_argument("--out", required=True, help="output folder")
    sam.add_argument("--sampler", help="JSON file of ScenarioSampler fields to change from the defaults")
    sam.set_defaults(func=_sample)
    diag = sub.add_parser(
        "diagnose", help="diagnose a measured vibration record with a trained classifier", formatter_class=raw,
        description="Cut the record into windows of the model's length, compute the model's feature for each "
        "window of each channel, and print the decision: faulty when P(faulty) >= --threshold. Several channels "
        "are fused by the mean of their log-odds. Any sampling rate: order-domain models take it as it is, "
        "frequency-domain models accept their training rate within a fraction of a bin, else the record is "
        "resampled (refused only where its Nyquist lies below the feature's band). Another gearbox: order-domain "
        "models are read on the mesh-normalized angle (see gear_env/diagnose.py). Records: CSV (.csv.gz too), "
        "NPY, NPZ, WAV, MAT (v4-v7). Exit status 2 on bad input or a probability that is not finite.",
        epilog="examples:\n  gear-env diagnose record.csv --fs 20000 --teeth 20,40 --model results/models/swvd\n"
        "  gear-env diagnose record.csv.gz --channel x1,y1 --fs 12797.7 --teeth 32,80 --shaft-speed 1780 "
        "--model results/models/order --json\n"
        "  gear-env diagnose record.wav --channel all --teeth 20,40 --shaft-speed tacho.csv "
        "--model results/models/order --threshold 0.8")
    diag.add_argument("signal", help="record: CSV/TXT (columns, optional header; .gz too), NPY ((n,) or "
                      "(n, channels)), NPZ, WAV or MAT file")
    diag.add_argument("--model", required=True, help="folder written by agents/train_classifier.py")
    diag.add_argument("--teeth", required=True, help="pinion and wheel teeth of the recorded gearbox, Z1,Z2")
    diag.add_argument("--fs", type=float, default=None,
                      help="sampling rate [Hz]; needed unless the file carries one (WAV, a CSV time column, fs in "
                      "NPZ or MAT), which it then replaces")
    diag.add_argument("--shaft-speed", default=None,
                      help="pinion shaft speed [rpm], or a file of tacho pulse times [s]; needed by order-domain "
                      "models only, checked whenever given")
    diag.add_argument("--speed-range", default=None,
                      help="LOW,HIGH [rpm]: no tachometer: estimate the pinion speed from the vibration within these "
                      "bounds (order-domain models; gear_env.features.estimate_speed)")
    diag.add_argument("--channel", action="append", default=None,
                      help="channel name or index; several as y1,y2 or by repeating; 'all' for every channel "
                      "(default: the first)")
    diag.add_argument("--threshold", type=float, default=0.5,
                      help="decide faulty when P(faulty) >= this (default: %(default)s)")
    diag.add_argument("--baseline", nargs="+", default=None, metavar="HEALTHY",
                      help="healthy records of the same machine (files, or folders of them): the record is also "
                      "scored against them (novelty on the model's feature, alarm at their own 95th percentile); "
                      "read at --fs where a file carries no rate; an angle-domain model has their speed estimated "
                      "within --speed-range")
    diag.add_argument("--json", action="store_true",
                      help="print JSON: the decision, per-channel results and per-window probabilities")
    diag.set_defaults(func=_diagnose)
    bench = sub.add_parser(
        "benchmark", help="the feature benchmark: accuracy per feature on held-out loads, gearboxes, severities, noise",
        formatter_class=raw,
        description="Build (or reuse) the benchmark's dataset of the realistic task, train the same classifier on "
        "every stored feature over 5 seeds (models saved in OUT/models/FEATURE/seedK), and report balanced accuracy, "
        "AUC and false-alarm rate in distribution and on each held-out set (unseen loads, unseen gearboxes, "
        "severity 0.05-0.3, SNR 0-10 dB, the load/fault confound), with the detection rate against severity.",
        epilog="examples:\n  gear-env benchmark --out results/benchmark\n"
        "  gear-env benchmark --full --out results/benchmark-full --workers 2")
    bench.add_argument("--out", default="results/benchmark", help="output folder (default: %(default)s)")
    bench.add_argument("--full", action="store_true", help="the full preset (ood-load) instead of quick (ood-quick)")
    bench.add_argument("--smoke", action="store_true",
                       help="the smoke preset (ood-smoke: a quarter of ood-quick, 1 seed, 1 agent): a first look in "
                       "minutes, too small to rank the features")
    bench.add_argument("--features", default=None,
                       help="comma-separated stored features to train classifiers on (default: all the recipe's)")
    bench.add_argument("--seeds", type=int, default=None,
                       help="classifier seeds (default: the preset's; agent seeds: at most 3)")
    bench.add_argument("--workers", type=int, default=None, help="dataset build workers (default: all cores)")
    bench.set_defaults(func=_benchmark)
    active = sub.add_parser(
        "benchmark-active", help="the active-diagnosis benchmark: an RL agent that chooses how many windows to "
        "look at, against fixed-k classifiers", formatter_class=raw,
        description="Build (or reuse) single windows and 8-window episodes of the realistic task, train a "
        "per-window classifier (condition indicators), then compare fixed-k decisions (k = 1..8, mean log-odds "
        "of the first k windows) with RecurrentPPO agents on GearActiveDiagnosis-v0 (observation 'posterior') at "
        "three window costs over 3 seeds: balanced accuracy against mean windows used, in distribution and on "
        "unseen loads, with the agents' learning curves. Preset 'levels': each episode one machine at 4 load "
        "levels, the agent choosing the level of each window, the rules also reading windows spread over them.",
        epilog="examples:\n  gear-env benchmark-active --out results/active\n"
        "  gear-env benchmark-active --preset levels --out results/active-levels")
    active.add_argument("--preset", choices=("quick", "levels"), default="quick",
                        help="quick (one load per episode) or levels (4 load levels) (default: %(default)s)")
    active.add_argument("--out", default="results/active", help="output folder (default: %(default)s)")
    active.add_argument("--workers", type=int, default=None, help="dataset build workers (default: all cores)")
    active.set_defaults(func=_benchmark_active)
    baseline = sub.add_parser(
        "benchmark-baseline", help="the baseline benchmark: diagnosis against each machine's own healthy history, "
        "beside diagnosis without it", formatter_class=raw,
        description="Build (or reuse) a dataset of machines with a history (recipe machines-quick: 8 healthy "
        "baseline windows and 8 later windows per machine), then score on unseen machines: trees on the window "
        "alone, trees on the window with its machine's baseline, the machine's own novelty score (fitted on its "
        "baseline only) and a population novelty score; in distribution, on unseen loads, unseen gearboxes and "
        "the confound, for wear, and on loads outside the baseline's range.",
        epilog="example:\n  gear-env benchmark-baseline --out results/baseline")
    baseline.add_argument("--out", default="results/baseline", help="output folder (default: %(default)s)")
    baseline.add_argument("--recipe", default=None, help="a recipe of machines (default: machines-quick)")
    baseline.add_argument("--workers", type=int, default=None, help="dataset build workers (default: all cores)")
    baseline.set_defaults(func=_benchmark_baseline)
    data = sub.add_parser("dataset", help="build datasets from recipes and inspect them",
                          description="Datasets: build a recipe into a Zarr store, or describe a built one.")
    dsub = data.add_subparsers(dest="dataset_command", required=True)
    build = dsub.add_parser(
        "build",
        help="build (or resume) a dataset from a TOML recipe",
        formatter_class=raw,
        description="Simulate the recipe's scenarios and store their features in a Zarr v3 store at DIR. "
        "Chunks run in parallel (all cores by default, or on a Dask cluster with --scheduler); the "
        "result is identical whatever the workers. Rerunning an interrupted build resumes it.",
        epilog="examples:\n  gear-env dataset build quick --out results/data/quick\n"
        "  gear-env dataset build datasets/ood-load.toml --out /data/ood --workers 8\n"
        "  gear-env dataset build datasets/ood-load.toml --out /shared/ood --scheduler tcp://10.0.0.5:8786",
    )
    build.add_argument("recipe", help="recipe TOML file, or the name of a shipped one (quick, ood-smoke, ood-quick, "
                       "ood-load, paper, rig-32-80, severity: datasets/*.toml)")
    build.add_argument("--out", required=True, help="dataset folder")
    build.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    build.add_argument("--scheduler", default=None, help="dask.distributed scheduler address")
    build.add_argument("--overwrite", action="store_true",
                       help="replace the dataset DIR holds (of another recipe, or damaged) once the new one is "
                       "complete; until then it stays as it is; a folder of other files is never replaced")
    build.add_argument("--max-cpu-hours", type=float, default=None,
                       help="refuse a recipe estimated to take more CPU-hours than this (default: 1000)")
    build.set_defaults(func=_dataset_build)
    info = dsub.add_parser("info", help="describe a dataset: sizes, balance, loads, severities, completeness",
                           formatter_class=raw, epilog="examples:\n  gear-env dataset info results/data/quick --json\n"
                           "  gear-env dataset info results/data/quick --verify")
    info.add_argument("dataset", help="dataset folder")
    info.add_argument("--json", action="store_true", help="print JSON")
    info.add_argument("--verify", action="store_true",
                      help="read every chunk back against its checksums and name each damaged or missing one "
                      "(exit status 1 if any)")
    info.set_defaults(func=_dataset_info)
    export = dsub.add_parser(
        "export", help="write a dataset's splits as Parquet files (labels and features), for pandas, polars, Spark "
        "or Hugging Face datasets", formatter_class=raw,
        description="One Parquet file per split, OUT/<split>.parquet: a row per sample, a column per label and per "
        "feature (each sample's values flattened into a fixed-size float32 list; shapes and axes in the schema's "
        "metadata, read back by gear_env.data.export.read_feature). Needs pyarrow (pip install 'gear-env[export]').",
        epilog="examples:\n  gear-env dataset export results/data/quick --out results/parquet\n"
        "  gear-env dataset export results/data/quick --out results/parquet --splits train,test --features spectrum")
    export.add_argument("dataset", help="dataset folder")
    export.add_argument("--out", required=True, help="folder for the Parquet files")
    export.add_argument("--splits", default=None, help="comma-separated splits (default: all)")
    export.add_argument("--features", default=None,
                        help="comma-separated stored features, 'signals' too where stored (default: every feature)")
    export.set_defaults(func=_dataset_export)
    check = dsub.add_parser(
        "check", help="is the recipe learnable? a fast baseline's balanced accuracy and AUC, with intervals",
        formatter_class=raw,
        description="Train gradient-boosted trees on the stored condition indicators and order spectrum (else the "
        "spectrum) of the training split and score the validation split (else test): balanced accuracy and AUC "
        "with 95 % window-bootstrap intervals, detection per fault kind and per detectability. Warns when the "
        "faults are not separable (a balanced accuracy of 0.65 or less), notes when too few windows tell (the "
        "interval reaching 0.6): check that before trusting any model trained on the recipe.",
        epilog="examples:\n  gear-env dataset check results/data/quick\n"
        "  gear-env dataset check /data/myrig --features indicators,order --on test --json")
    check.add_argument("dataset", help="dataset folder")
    check.add_argument("--features", default=None,
                       help="comma-separated stored features to read (default: indicators and order ones, else "
                       "spectrum ones)")
    check.add_argument("--train", default="train", help="split to fit (default: train)")
    check.add_argument("--on", default=None, help="split to score (default: validation, else test)")
    check.add_argument("--bootstrap", type=int, default=1000, help="bootstrap resamples (default: 1000)")
    check.add_argument("--json", action="store_true", help="print JSON")
    check.set_defaults(func=_dataset_check)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as err:  # bad input or path: one clear line, no traceback
        # An OSError reads as "PATH: reason" rather than "[Errno 2] ...: 'PATH'".
        named = isinstance(err, OSError) and err.filename is not None and err.strerror
        print(f"gear-env: error: {err.filename}: {err.strerror}" if named else f"gear-env: error: {err}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("gear-env: interrupted (a dataset build keeps the chunks it wrote: rerun it to resume)", file=sys.stderr)
        return 130
    except MemoryError:
        print("gear-env: error: out of memory: the run needs more than this machine has (shorten the duration, "
              "lower the sample rate or use fewer scenarios at once)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""Speed and memory of the co-simulation, measured side by side in one run (issue: speed and scale).

    .venv/bin/python bench/bench_master.py                 # everything (full run ~1 min)
    .venv/bin/python bench/bench_master.py --full-stop 2000  # a shorter "full" run

Prints, and writes to ``results/bench/bench.json``:
  1. wall time and peak memory of the full pole-crossing run (1.4e4 s, 0.01 s step, the paper's
     real sensor errors, 1 s output interval) through the SSP with our master (``sins-fmu run``
     in a fresh process), with the resident memory sampled during the run (growth = last sample
     minus the sample at 10 % of the run);
  2. the FMI-call floor: three FMUs with the same ports whose ``do_step`` does nothing (the real
     slave scripts with ``do_step`` replaced; the floor Ins logs the real one's first event in
     the same step, so that the master reads the event outputs in the same steps), stepped by
     the same loop, against the real ones:
     per step in the master's profile (the first 200 s; ``--rounds`` alternating rounds, the
     quickest of each counts, all are printed) and over the whole run (the floor FMUs through
     the same ``navigation.run``, same length, same recording);
  3. fmpy's own ``simulate_ssp`` and our master on the same SSP over shortened runs (100, 300 and
     1000 s: simulate_ssp's cost per step grows with the length of the run, and both share a
     start-up of about a second -- numba's initialisation, unpacking and loading three FMUs --
     that dominates the short runs), and the ratio of the two masters' cost per added step
     (the difference between the shortest and the longest run), which takes that start-up out;
  4. the same navigation computation called directly, without FMI (sins_core.simulate).
Each measurement runs in its own process, so none inherits another's compiled code or memory.
Each process first keeps its CPU busy for ``--warm`` seconds (2 s) before anything is timed: on
the 2-core VMs this runs on, a core that was idle runs at about half speed for the first 0.3-1.5 s
of load (a pure-Python loop: 19.5 ms per chunk, then 10 ms; the real FMUs in the first 120 s
of a run: 100-136 us per step, then 45), which would otherwise inflate the short measurements
-- the profiles, the 100 s runs -- far more than the long ones. Later, episodes of half speed
lasting seconds come and go at random (the same loop: 10-11 ms, in such an episode 15-21 ms), so
the full run and its floor run ``--full-rounds`` times (2), alternating, and the quickest of each
counts, like the profiles and short runs: noise on a shared machine only ever adds time.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
sys.path.insert(0, str(SRC))  # the checkout's sources, also without an install

import sins_core.ins  # noqa: E402, F401 - what `sins-fmu run` imports before loading the FMUs
from fmpy_ssp import run_simulate_ssp  # noqa: E402
from profile_master import profile  # noqa: E402
from sins_core import scenarios, simulate, trajectory  # noqa: E402
from sins_fmu import navigation  # noqa: E402
from sins_fmu.cosim import fmulog, master  # noqa: E402
from sins_fmu.cosim.setup import prepare  # noqa: E402
from sins_fmu.fmubuild import build  # noqa: E402
from sins_fmu.fmubuild.project import build_all  # noqa: E402
from sins_fmu.studies import direct  # noqa: E402

POLE = ROOT / "ssp" / "pole_crossing.ssp"


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


# ------------------------------------------------------------------ child-process measurements
def child_full(stop: float, out: str, ssp: str = str(POLE)) -> dict:
    """One ``navigation.run`` of the pole crossing (of ``ssp``) with RSS sampled every 0.5 s."""
    samples, done = [], threading.Event()

    def sampler(t0=time.perf_counter()):
        while not done.wait(0.5):
            samples.append((time.perf_counter() - t0, _rss_mb()))

    th = threading.Thread(target=sampler, daemon=True)
    th.start()
    t = time.perf_counter()
    s = navigation.run(ssp, stop_time=stop, out_dir=out, output_interval_s=1.0, progress=False, plots=False)
    wall = time.perf_counter() - t
    done.set()
    th.join()
    n = len(samples)
    base = samples[n // 10][1] if n >= 10 else (samples[0][1] if samples else _rss_mb())
    return {"wall_s": wall, "steps": s["steps"], "us_per_step": wall / s["steps"] * 1e6,
            "peak_rss_mb": _peak_mb(), "rss_at_10pct_mb": base,
            "rss_end_mb": samples[-1][1] if samples else _rss_mb(),
            "rss_growth_mb": (samples[-1][1] - base) if samples else 0.0,
            "final": s.get("final"), "status": s.get("status")}


def child_profile(ssp: str, steps: int) -> dict:
    profile(ssp, n_steps=200)            # warm: compiled-kernel cache, first blocks
    return profile(ssp, n_steps=steps)


def child_simulate_ssp(stop: float) -> dict:
    t = time.perf_counter()
    res = run_simulate_ssp(POLE, stop_time=stop, step=0.01)
    return {"wall_s": time.perf_counter() - t, "rows": int(len(res))}


def child_ours_short(stop: float, out: str) -> dict:
    t = time.perf_counter()
    s = navigation.run(POLE, stop_time=stop, out_dir=out, output_interval_s=1.0, progress=False, plots=False)
    return {"wall_s": time.perf_counter() - t, "steps": s["steps"]}


def child_direct(stop: float) -> dict:

    tp, ip, errs, seed = direct.direct_inputs(direct.scenario_values("pole_crossing"))
    simulate.run_direct(trajectory.Track(tp), ip, 1.0, imu_errors=errs, seed=seed)    # warm
    t = time.perf_counter()
    simulate.run_direct(trajectory.Track(tp), ip, stop, imu_errors=errs, seed=seed, record_every=100)
    wall = time.perf_counter() - t
    return {"wall_s": wall, "us_per_step": wall / round(stop / scenarios.STEP_S) * 1e6}


def child_calls(ssp: str, n: int = 20000) -> dict:
    """Cost of single FMI calls as the master's stepping loop makes them (bare ctypes calls; the
    floor FMUs' Trajectory: fmi2DoStep, the fmi2GetReal of its connections, and the fmi2SetReal
    of the Imu's inputs), best of 5 rounds of n calls [us]."""
    setup = prepare(ssp, output_interval_s=1.0)
    instances = {}
    try:
        with fmulog.collecting():
            plan = master.initialize(setup, instances)
            do_step, c = plan[0].do_step, plan[0].component        # locals: time the calls only
            tr = plan[0].transfers[0]
            get, c1, vrs, m, buf = tr.fn, tr.component, tr.vrs, tr.n, tr.buf
            st = tr.sets[0]
            set_, c2, vrs2, m2, view = st.fn, st.component, st.vrs, st.n, st.buf
            calls = {"fmi2DoStep": lambda k: do_step(c, k * 0.01, 0.01, 1),
                     f"fmi2GetReal ({m} values)": lambda k: get(c1, vrs, m, buf),
                     f"fmi2SetReal ({m2} values)": lambda k: set_(c2, vrs2, m2, view)}
            out = {}
            for name, f in calls.items():
                best = float("inf")
                for _ in range(5):
                    t = time.perf_counter()
                    for k in range(n):
                        f(k)
                    best = min(best, (time.perf_counter() - t) / n * 1e6)
                out[name] = best
            return out
    finally:
        for inst in instances.values():
            inst.free()
        setup.cleanup()


WARM_S = 2.0


def warm_cpu(seconds: float) -> None:
    """Keep this process's core busy for ``seconds`` (see the module docstring)."""
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def _in_child(func: str, *args) -> dict:
    code = (f"import json, sys; sys.path[:0] = [{str(SRC)!r}, {str(Path(__file__).parent)!r}]; "
            f"import bench_master as b; b.warm_cpu({WARM_S!r}); "
            f"print('@@' + json.dumps(b.{func}(*{args!r})))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    line = next((ln for ln in p.stdout.splitlines() if ln.startswith("@@")), None)
    if p.returncode != 0 and line is None:
        raise RuntimeError(f"{func} failed (exit {p.returncode}):\n{p.stderr[-3000:]}")
    out = json.loads(line[2:])
    out["exit_code"] = p.returncode            # a crash at exit after the result is still reported
    return out


# ------------------------------------------------------------------ floor FMUs
#: The floor Ins logs the real one's first event (the start of gyrocompassing, at align_level_s)
#: in the same step, so that the master steps both the same way: it reads the Ins's event
#: outputs every step until the Ins has logged an event, then only in steps with new messages.
_FLOOR_INS_STEP = """
def _floor_ins_step(self, current_time, step_size):
    if self._floor_pending:                 # one attribute look-up per step once logged
        t_event = self.__dict__.get("_floor_t_event")
        if t_event is None:
            t_event = self._floor_t_event = self.value("align_level_s")
        if current_time < t_event <= current_time + step_size:
            self._floor_pending = False
            self.log(f"t = {t_event!r} s: alignment: gyrocompassing")
    return True


Ins._floor_pending = True
Ins.do_step = _floor_ins_step
"""


def build_floor_ssp(tmp: Path) -> Path:
    """The pole-crossing SSP built from FMUs whose do_step does nothing (same ports, same
    array-backed get/set, same parameters)."""
    fmus = {}
    for name in ("Trajectory", "Imu", "Ins"):
        real = build.SLAVES[name]
        script = tmp / "slaves" / real.name           # same module name, like the real FMU
        script.parent.mkdir(parents=True, exist_ok=True)
        script.write_text(real.read_text() + "\n\n# FMI-call floor (bench): same ports, nothing done per step\n"
                          + (_FLOOR_INS_STEP if name == "Ins" else
                             f"{name}.do_step = lambda self, current_time, step_size: True\n"))
        fmus[name] = build.build_fmu(script, name, tmp / "fmus", build.PACKAGES, force=True)
    build_all(root=tmp, fmus=fmus)
    return tmp / "ssp" / "pole_crossing.ssp"


def main(argv=None) -> int:
    global WARM_S
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--full-stop", type=float, default=14000.0, help="stop time of the full run [s]")
    ap.add_argument("--short-stop", type=float, nargs="+", default=[100.0, 300.0, 1000.0],
                    help="stop time(s) of the simulate_ssp comparison [s] (its cost per step grows with the run)")
    ap.add_argument("--profile-steps", type=int, default=20000)
    ap.add_argument("--full-rounds", type=int, default=2,
                    help="alternating repetitions of the full run and its floor (the quickest of each counts)")
    ap.add_argument("--rounds", type=int, default=3,
                    help="alternating repetitions of the profiles and short runs (the quickest counts)")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "bench")
    ap.add_argument("--warm", type=float, default=WARM_S,
                    help="seconds each measuring process keeps its CPU busy before it starts timing")
    args = ap.parse_args(argv)
    WARM_S = args.warm
    args.out.mkdir(parents=True, exist_ok=True)
    res = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]}, "warm_s": WARM_S}
    with tempfile.TemporaryDirectory(prefix="sins_bench_") as tmp:
        tmp = Path(tmp)
        print("building the floor FMUs ...", flush=True)
        floor_ssp = build_floor_ssp(tmp)
        print(f"profiling the real and the floor FMUs, {args.rounds} alternating rounds ...", flush=True)
        rounds = [(_in_child("child_profile", str(POLE), args.profile_steps),
                   _in_child("child_profile", str(floor_ssp), args.profile_steps)) for _ in range(args.rounds)]
        res["profile_rounds"] = rounds
        # the quickest round of each: timing noise on a shared machine only ever adds time
        res["profile_real"] = min((r for r, _ in rounds), key=lambda x: x["total_us"])
        res["profile_floor"] = min((f for _, f in rounds), key=lambda x: x["total_us"])
        res["calls_floor"] = _in_child("child_calls", str(floor_ssp))
        res["short"] = []
        for stop in args.short_stop:
            print(f"simulate_ssp and our master over {stop:g} s, {args.rounds} alternating rounds ...", flush=True)
            sim, ours = [], []
            for _ in range(args.rounds):
                sim.append(_in_child("child_simulate_ssp", stop))
                ours.append(_in_child("child_ours_short", stop, str(tmp / f"short{stop:g}")))
            res["short"].append({"stop_s": stop, "simulate_ssp": min(sim, key=lambda x: x["wall_s"]),
                                 "ours": min(ours, key=lambda x: x["wall_s"]),
                                 "rounds_wall_s": {"simulate_ssp": [x["wall_s"] for x in sim],
                                                   "ours": [x["wall_s"] for x in ours]}})
        print("the direct computation ...", flush=True)
        res["direct"] = _in_child("child_direct", min(args.full_stop, 2000.0))
        full, full_floor = [], []
        for i in range(args.full_rounds):
            print(f"the full pole crossing ({args.full_stop:g} s) and the floor FMUs over the same run, "
                  f"round {i + 1} of {args.full_rounds} ...", flush=True)
            full.append(_in_child("child_full", args.full_stop, str(tmp / f"full{i}")))
            full_floor.append(_in_child("child_full", args.full_stop, str(tmp / f"full_floor{i}"), str(floor_ssp)))
        res["full_rounds_wall_s"] = {"real": [r["wall_s"] for r in full], "floor": [r["wall_s"] for r in full_floor]}
        res["full"] = min(full, key=lambda x: x["wall_s"])
        res["full_floor"] = min(full_floor, key=lambda x: x["wall_s"])
        finals = {json.dumps(r.get("final"), sort_keys=True) for r in full}
        res["full"]["same_final_in_every_round"] = len(finals) == 1
    real, floor = res["profile_real"]["total_us"], res["profile_floor"]["total_us"]
    for c in res["short"]:
        c["ratio"] = c["simulate_ssp"]["wall_s"] / c["ours"]["wall_s"]
    res["ratios"] = {
        "per_step_over_floor": real / floor,
        "full_run_over_floor": res["full"]["us_per_step"] / res["full_floor"]["us_per_step"],
        "simulate_ssp_over_ours": {f"{c['stop_s']:g} s": c["ratio"] for c in res["short"]},
        "fmu_over_direct": real / res["direct"]["us_per_step"],
    }
    if len(res["short"]) >= 2:      # cost per added step: the shared start-up cancels
        a, b = res["short"][0], res["short"][-1]
        d_sim = b["simulate_ssp"]["wall_s"] - a["simulate_ssp"]["wall_s"]
        d_ours = b["ours"]["wall_s"] - a["ours"]["wall_s"]
        res["ratios"]["simulate_ssp_over_ours_per_added_step"] = d_sim / d_ours
    (args.out / "bench.json").write_text(json.dumps(res, indent=1))
    f, r = res["full"], res["ratios"]
    print("\n| measurement | value | target |\n|---|---|---|")
    rounds = ", ".join(f"{a:.1f}/{b:.1f}" for a, b in zip(res["full_rounds_wall_s"]["real"],
                                                          res["full_rounds_wall_s"]["floor"]))
    print(f"| full pole crossing, {f['steps']} steps (quickest round) | {f['wall_s']:.1f} s wall "
          f"({f['us_per_step']:.1f} us/step) | <= 60 s |")
    print(f"| full-run rounds, real/floor wall s | {rounds} | |")
    print(f"| peak memory of that run | {f['peak_rss_mb']:.0f} MB; growth after 10 %: "
          f"{f['rss_growth_mb']:+.1f} MB | < 500 MB, no growth |")
    pr = ", ".join(f"{r['total_us']:.1f}/{f['total_us']:.1f}" for r, f in res["profile_rounds"])
    print(f"| profile rounds, real/floor us per step | {pr} | |")
    print(f"| per step, real FMUs (profile, quickest round) | {real:.1f} us | |")
    print(f"| per step, FMI-call floor (do_step does nothing, quickest round) | {floor:.1f} us | |")
    print(f"| real / floor | {r['per_step_over_floor']:.2f} | <= 2 |")
    for name, us in res["calls_floor"].items():
        if name != "exit_code":
            print(f"| one {name} call, floor Trajectory | {us:.2f} us | |")
    ff = res["full_floor"]
    print(f"| full run, floor FMUs | {ff['wall_s']:.1f} s wall ({ff['us_per_step']:.1f} us/step) | |")
    print(f"| full run, real / floor | {r['full_run_over_floor']:.2f} | <= 2 |")
    for c in res["short"]:
        print(f"| fmpy simulate_ssp, {c['stop_s']:g} s ({c['ours']['steps']} steps) | "
              f"{c['simulate_ssp']['wall_s']:.2f} s | |")
        print(f"| our master, same run | {c['ours']['wall_s']:.2f} s | |")
        print(f"| simulate_ssp / ours, {c['stop_s']:g} s | {c['ratio']:.1f} | >= 5 |")
    if "simulate_ssp_over_ours_per_added_step" in r:
        a, b = res["short"][0]["stop_s"], res["short"][-1]["stop_s"]
        print(f"| simulate_ssp / ours, per step added from {a:g} to {b:g} s | "
              f"{r['simulate_ssp_over_ours_per_added_step']:.1f} | >= 5 |")
    print(f"| direct computation, no FMI | {res['direct']['us_per_step']:.1f} us/step | |")
    print(f"| FMUs / direct | {r['fmu_over_direct']:.2f} | |")
    bad = [k for k in ("full", "full_floor", "calls_floor", "direct") if res[k].get("exit_code")]
    bad += [f"profile round {i + 1}" for i, (r, f) in enumerate(res["profile_rounds"])
            if r.get("exit_code") or f.get("exit_code")]
    bad += [f"short {c['stop_s']:g} s" for c in res["short"]
            if c["simulate_ssp"].get("exit_code") or c["ours"].get("exit_code")]
    if bad:
        print(f"\nwarning: non-zero exit (after the result) in {', '.join(bad)}")
    print(f"\nwritten {args.out / 'bench.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

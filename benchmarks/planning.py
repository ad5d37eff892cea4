"""Planning benchmarks (issue #3): pipeline success over seeded forests, replan time, flocking step time.

1. Success rate and minimum clearance over `--forests` (50) seeded forests (the shipped
   `forest` world re-seeded): 10 agents at 2 m/s with `pipeline`, starts west, goals east in
   reversed order (paths cross). Target: >= 98 % of the runs with every agent at its goal,
   zero collisions. Dynamics: the full simulator with RPT by default (`--dynamics point_mass`
   for an ideal tracker, about 5x faster).
2. Wall time per single-agent replan of `pipeline` for N = 10, 50, 100 agents in a
   40 x 40 m forest of the same density, over the first planning round and 10 s of flight
   (point mass, so the replans include the in-flight ones), each scenario run `--repeats`
   (3) times and pooled. Target: p95 <= 20 ms. The thread CPU time of each replan and the
   load average are printed beside it: on a shared machine the wall time includes waiting
   for a core, which the CPU time does not.
3. One `olfati_saber` update for 1000 agents in the 40 x 40 m forest. Target: <= 5 ms.
4. Replan time per agent of `pipeline` with `map: sensed` (each agent plans on its own log-odds
   map of what its lidar saw, `SENSED_MAP`) for N = 10 in the same scenario as 2, and the
   sensing + map update of all agents per planning tick (not part of the replan figure).

Both 1 and 2 run `pipeline` with weighted A* (`heuristic_weight` 1.2, `BENCH_HEURISTIC_WEIGHT`,
the shipped default; set here explicitly so the figures stay comparable); optimal A* (1.0)
misses the target of 2 (docs/architecture.md).

Before 2, the JIT cost of the compiled planning kernels (A*, corridor) is printed: a cold
compile (a fresh numba cache, in a subprocess) and the warm-up a planner does at
construction (loading numba's disk cache). Neither is inside the timed replans.

Run: `.venv/bin/python benchmarks/planning.py [--forests 50] [--dynamics quadrotor]`.
Prints progress and a summary; exits 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from gcs.config_files import load_yaml_model, resolve_config
from gcs.headless.scenario import run_scenario
from gcs.headless.scenario_file import Placement, ScenarioFile
from gcs.headless.scenario_report import compute_metrics
from gcs.planning import PlanningInput, make_planner
from gcs.virtual_world.generators import generate_forest
from gcs.virtual_world.geofence import AxisAlignedBox
from gcs.virtual_world.world import World
from gcs.virtual_world.world_file import WorldFile, build_world

FOREST_AGENTS = 10
FOREST_SPEED_M_S = 2.0
SUCCESS_TARGET = 0.98
REPLAN_P95_TARGET_MS = 20.0
BENCH_HEURISTIC_WEIGHT = 1.2
"""A* heuristic weight of the pipeline runs here (weighted A*, the shipped default; see docs/architecture.md)."""
FLOCK_AGENTS = 1000
FLOCK_TARGET_MS = 5.0
BIG_FOREST_SIDE_M = 40.0
PILLAR_DENSITY_PER_M2 = 32 / 400.0
"""Pillars per square metre of the shipped forest (32 in 20 x 20 m)."""


def reseeded_forest(seed: int) -> World:
    """The shipped `forest` world with its generator re-seeded."""
    path = resolve_config("worlds", "forest")
    spec = load_yaml_model(WorldFile, path)
    generators = [g.model_copy(update={"seed": seed}) for g in spec.generators]
    return build_world(spec.model_copy(update={"generators": generators}), f"{path} (seed {seed})")


def forest_success(forests: int, dynamics: str) -> bool:
    spec = ScenarioFile(
        name="bench_forest",
        world="forest",
        count=FOREST_AGENTS,
        starts=Placement(line_m=((-9.0, -7.0, 1.5), (-9.0, 7.0, 1.5))),
        goals=Placement(line_m=((9.0, 7.0, 1.5), (9.0, -7.0, 1.5))),
        planner="pipeline",
        planner_config={"max_speed_m_s": FOREST_SPEED_M_S, "max_acceleration_m_s2": 3.0,
                        "heuristic_weight": BENCH_HEURISTIC_WEIGHT},
        dynamics=dynamics,  # type: ignore[arg-type]
        duration_s=60.0,
    )
    successes, clearances, collisions, replans, replans_cpu = 0, [], 0, [], []
    began = time.perf_counter()
    for seed in range(forests):
        metrics = compute_metrics(run := run_scenario(spec, world=reseeded_forest(1000 + seed)))
        ok = metrics["all_reached"] and metrics["total_collisions"] == 0
        successes += ok
        collisions += metrics["total_collisions"]
        clearances.append(metrics["min_obstacle_clearance_m"])
        replans.extend(run.replan_s.tolist())
        replans_cpu.extend(run.replan_cpu_s.tolist())
        reached = sum(a["reached_goal"] for a in metrics["per_agent"])
        print(f"  forest seed {1000 + seed:4d}: {'ok ' if ok else 'FAIL'} reached {reached}/{FOREST_AGENTS} "
              f"collisions {metrics['total_collisions']} clearance {metrics['min_obstacle_clearance_m']:.2f} m "
              f"min gap {metrics['min_inter_agent_distance_m']:.2f} m  ({time.perf_counter() - began:.0f} s)",
              flush=True)  # fmt: skip
    rate = successes / forests
    print(f"forests: success {successes}/{forests} = {100 * rate:.1f} % (target >= {100 * SUCCESS_TARGET:.0f} %), "
          f"collisions {collisions}, min clearance {min(clearances):.3f} m, replan wall "
          f"{_percentiles(1000.0 * np.array(replans))}, thread CPU {_percentiles(1000.0 * np.array(replans_cpu))}; "
          f"{_load()}")  # fmt: skip
    return rate >= SUCCESS_TARGET and collisions == 0


def big_forest(seed: int = 5) -> World:
    side = BIG_FOREST_SIDE_M
    bounds = AxisAlignedBox(np.array([-side / 2, -side / 2, 0.0]), np.array([side / 2, side / 2, 4.0]))
    pillars = generate_forest(
        np.random.default_rng(seed),
        area_min_xy_m=(-side / 2 + 3.0, -side / 2),
        area_max_xy_m=(side / 2 - 3.0, side / 2),
        count=round(PILLAR_DENSITY_PER_M2 * (side - 6.0) * side),
        radius_range_m=(0.15, 0.3),
        height_range_m=(4.0, 4.0),
        min_gap_m=1.2,
    )
    return World(bounds=bounds, cylinders=pillars, name="bench_big_forest")


def _load() -> str:
    return "load average " + " / ".join(f"{v:.2f}" for v in os.getloadavg()) + " (1 / 5 / 15 min)"


def _percentiles(ms: np.ndarray) -> str:
    return f"p50 {np.percentile(ms, 50):.1f}, p95 {np.percentile(ms, 95):.1f}, max {ms.max():.1f} ms"


def crossing_scenario(name: str, count: int, planner_config: dict, duration_s: float) -> ScenarioFile:
    """`count` agents in two columns at the west edge of the big forest, goals mirrored at the east edge."""
    rows = int(np.ceil(count / 2))
    y = np.linspace(-BIG_FOREST_SIDE_M / 2 + 1.5, BIG_FOREST_SIDE_M / 2 - 1.5, rows)
    starts = np.array([[x, yy, 1.5] for x in (-19.0, -17.5) for yy in y])[:count]
    goals = np.array([[x, yy, 1.5] for x in (19.0, 17.5) for yy in y[::-1]])[:count]
    config = {"max_speed_m_s": FOREST_SPEED_M_S, "heuristic_weight": BENCH_HEURISTIC_WEIGHT, **planner_config}
    return ScenarioFile(
        name=name,
        world="forest",
        count=count,
        starts=Placement(points_m=[tuple(p) for p in starts]),  # type: ignore[misc]
        goals=Placement(points_m=[tuple(p) for p in goals]),  # type: ignore[misc]
        planner="pipeline",
        planner_config=config,
        dynamics="point_mass",
        duration_s=duration_s,
        stop_when_all_reached=False,
    )


def replan_times(world: World, count: int, repeats: int) -> bool:
    spec = crossing_scenario(f"bench_replan_{count}", count, {}, duration_s=10.0)
    wall, cpu = [], []
    for repeat in range(repeats):  # the scenario is deterministic: the same replans, timed again
        run = run_scenario(spec, world=world)
        wall.append(1000.0 * run.replan_s)
        cpu.append(1000.0 * run.replan_cpu_s)
        print(f"  N = {count:3d} run {repeat + 1}/{repeats}: wall {_percentiles(wall[-1])}; "
              f"thread CPU {_percentiles(cpu[-1])}; {_load()}", flush=True)  # fmt: skip
    all_wall, all_cpu = np.concatenate(wall), np.concatenate(cpu)
    p95 = float(np.percentile(all_wall, 95))
    print(f"replan N = {count:3d}: {wall[0].size} agent-replans x {repeats} runs, wall {_percentiles(all_wall)} "
          f"(target p95 <= {REPLAN_P95_TARGET_MS:.0f} ms); thread CPU {_percentiles(all_cpu)}", flush=True)  # fmt: skip
    return p95 <= REPLAN_P95_TARGET_MS


SENSED_MAP = {"map": "sensed", "sensing": {"horizontal_rays": 90, "vertical_rays": 12, "max_range_m": 5.0}}
"""Sensor of the sensed-map figure (as configs/scenarios/forest_6_agents_1p5_sensed.yaml)."""
SENSED_AGENTS = 10


def sensed_replan_times(world: World, count: int, repeats: int) -> bool:
    """Replan time per agent on sensed maps (target as for the known world) and the sensing cost per tick."""
    spec = crossing_scenario(f"bench_sensed_replan_{count}", count, SENSED_MAP, duration_s=20.0)
    wall, cpu, sensing = [], [], []
    for repeat in range(repeats):
        run = run_scenario(spec, world=world)
        wall.append(1000.0 * run.replan_s)
        cpu.append(1000.0 * run.replan_cpu_s)
        sensing.append(1000.0 * run.sensing_s)
        print(f"  sensed N = {count:3d} run {repeat + 1}/{repeats}: replan wall {_percentiles(wall[-1])}; "
              f"sensing + map update per tick {_percentiles(sensing[-1])}; {_load()}", flush=True)  # fmt: skip
    all_wall, all_cpu, all_sensing = np.concatenate(wall), np.concatenate(cpu), np.concatenate(sensing)
    p95 = float(np.percentile(all_wall, 95))
    print(f"sensed-map replan N = {count:3d}: {wall[0].size} agent-replans x {repeats} runs, "
          f"wall {_percentiles(all_wall)} (target p95 <= {REPLAN_P95_TARGET_MS:.0f} ms); "
          f"thread CPU {_percentiles(all_cpu)}; sensing + map update of all {count} agents per tick "
          f"{_percentiles(all_sensing)} ({all_sensing.size} ticks)", flush=True)  # fmt: skip
    return p95 <= REPLAN_P95_TARGET_MS


def flock_step(world: World) -> bool:
    rng = np.random.default_rng(0)
    n = FLOCK_AGENTS
    planner = make_planner("olfati_saber", world, count=n)
    position = np.column_stack([rng.uniform(-19, 19, n), rng.uniform(-19, 19, n), rng.uniform(1.0, 3.0, n)])
    goal = np.tile([19.0, 0.0, 2.0], (n, 1))
    times = []
    for k in range(30):
        inputs = PlanningInput(0.1 * k, position, rng.normal(0, 0.5, (n, 3)), np.zeros(n), goal, np.ones(n, bool),
                               np.full(n, 0.1))  # fmt: skip
        began = time.perf_counter()
        planner.update(inputs)
        times.append(time.perf_counter() - began)
    ms = 1000.0 * np.array(times[3:])
    print(f"olfati_saber step, {n} agents, {world.obstacle_count} pillars: median {np.median(ms):.2f} ms, "
          f"p95 {np.percentile(ms, 95):.2f} ms (target <= {FLOCK_TARGET_MS:.0f} ms)")  # fmt: skip
    return float(np.median(ms)) <= FLOCK_TARGET_MS


def compile_times() -> None:
    """Print the cold JIT compile time and the cached warm-up time of the planning kernels (fresh processes)."""
    code = "from gcs.planning.astar_compiled import warm_up; print(warm_up())"

    def run(env: dict[str, str]) -> float:
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        return float(done.stdout.split()[-1])

    with tempfile.TemporaryDirectory() as cache:
        cold = run({**os.environ, "NUMBA_CACHE_DIR": cache})
    run(dict(os.environ))  # fills the default cache if it is empty
    cached = run(dict(os.environ))
    print(f"compiled kernels (A*, corridor): cold JIT compile {cold:.1f} s, warm-up at planner construction "
          f"{cached * 1e3:.0f} ms (numba disk cache); neither is in the timed replans")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--forests", type=int, default=50)
    parser.add_argument("--dynamics", choices=("quadrotor", "point_mass"), default="quadrotor")
    parser.add_argument("--skip-forests", action="store_true")
    parser.add_argument("--only-sensed", action="store_true", help="only the sensed-map replan timing (4)")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each replan-timing scenario (pooled)")
    args = parser.parse_args()
    ok = True
    world = big_forest()
    if args.only_sensed:
        ok = sensed_replan_times(world, SENSED_AGENTS, args.repeats)
        print("all targets met" if ok else "some targets missed")
        return 0 if ok else 1
    ok &= flock_step(world)
    compile_times()
    print(f"replan timing (heuristic_weight {BENCH_HEURISTIC_WEIGHT}): wall time is the target's figure; "
          f"thread CPU time (time.thread_time) is printed "
          f"beside it because wall time includes waiting for a core on a busy machine; {_load()}")  # fmt: skip
    for count in (10, 50, 100):
        ok &= replan_times(world, count, args.repeats)
    ok &= sensed_replan_times(world, SENSED_AGENTS, args.repeats)
    if not args.skip_forests:
        print(f"{args.forests} seeded forests, {FOREST_AGENTS} agents at {FOREST_SPEED_M_S} m/s, {args.dynamics}:")
        ok &= forest_success(args.forests, args.dynamics)
    print("all targets met" if ok else "some targets missed")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
